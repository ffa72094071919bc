#include "imulab/analysis/reference_delay.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include <Eigen/Dense>

#include "imulab/core/earth.hpp"
#include "imulab/core/quaternion.hpp"
#include "imulab/core/rotation.hpp"
#include "imulab/io/recording.hpp"

namespace imulab::host {
namespace {

bool valid(const Quatd& q) {
  return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z);
}

// A signal sampled at the recording's times, read at t_i + τ by linear interpolation. The reader
// walks forward, so a pass over i in increasing order costs O(N).
class Shifted {
 public:
  Shifted(const std::vector<double>& t, const std::vector<Vec3d>& x, double tau) : t_(t), x_(x), tau_(tau) {}
  // false when t_i + τ falls outside the samples or next to a sample that is not finite
  bool at(std::size_t i, Vec3d& out) {
    const double ti = t_[i] + tau_;
    if (!(ti >= t_.front() && ti <= t_.back())) return false;
    while (j_ + 1 < t_.size() && t_[j_ + 1] < ti) ++j_;
    while (j_ > 0 && t_[j_] > ti) --j_;
    if (j_ + 1 >= t_.size()) return false;
    const double span = t_[j_ + 1] - t_[j_];
    const double f = span > 0.0 ? (ti - t_[j_]) / span : 0.0;
    out = (1.0 - f) * x_[j_] + f * x_[j_ + 1];
    return out.allFinite();
  }

 private:
  const std::vector<double>& t_;
  const std::vector<Vec3d>& x_;
  double tau_;
  std::size_t j_ = 0;
};

struct Fit {
  double cost = 0.0;  // mean squared residual after the nuisance parameters
  std::size_t samples = 0;
  Vec3d lever = Vec3d::Zero();
};

// The delay minimising cost(τ): a coarse grid over ±max (quarter-sample steps), a fine one around
// its best point, then the vertex of the parabola through the best and its two neighbours. nullopt
// when the best point is at the edge of the range, the cost has no curvature or nothing was fitted.
std::optional<std::pair<double, Fit>> search(const std::function<Fit(double)>& cost, double max_s,
                                             double coarse_s, double fine_s) {
  const int half = static_cast<int>(std::floor(max_s / coarse_s));
  double best_tau = 0.0;
  Fit best{};
  bool any = false;
  for (int i = -half; i <= half; ++i) {
    const double tau = i * coarse_s;
    const Fit f = cost(tau);
    if (f.samples > 0 && (!any || f.cost < best.cost)) {
      best_tau = tau;
      best = f;
      any = true;
    }
  }
  if (!any || std::fabs(best_tau) > (half - 0.5) * coarse_s) return std::nullopt;  // at the edge
  const int per_coarse = std::max(1, static_cast<int>(std::lround(coarse_s / fine_s)));
  const double step = coarse_s / per_coarse;
  std::vector<std::pair<double, Fit>> fine;
  for (int i = -per_coarse; i <= per_coarse; ++i) {
    const double tau = best_tau + i * step;
    fine.emplace_back(tau, i == 0 ? best : cost(tau));
  }
  std::size_t k = static_cast<std::size_t>(per_coarse);  // the coarse best
  for (std::size_t i = 0; i < fine.size(); ++i)
    if (fine[i].second.samples > 0 && fine[i].second.cost < fine[k].second.cost) k = i;
  if (k == 0 || k + 1 >= fine.size() || fine[k - 1].second.samples == 0 || fine[k + 1].second.samples == 0)
    return std::make_pair(fine[k].first, fine[k].second);
  const double c0 = fine[k - 1].second.cost, c1 = fine[k].second.cost, c2 = fine[k + 1].second.cost;
  const double curvature = c0 - 2.0 * c1 + c2;
  if (!(curvature > 0.0)) return std::nullopt;
  const double offset = 0.5 * (c0 - c2) / curvature;  // in fine steps, within ±½
  return std::make_pair(fine[k].first + offset * step, fine[k].second);
}

}  // namespace

std::optional<double> ReferenceDelay::latency_s() const {
  if (!gyr_delay_s) return std::nullopt;
  return *gyr_delay_s - 0.5 * step_s;
}

std::optional<ReferenceDelay> reference_delay(const Recording& rec, const ReferenceDelayOptions& options) {
  if (!rec.has_truth() || rec.truth_q_earth_sensor.size() != rec.size()) return std::nullopt;
  const std::size_t n = std::min(rec.size(), options.max_samples);  // the first ones of a long log
  if (std::count_if(rec.truth_q_earth_sensor.begin(),
                    rec.truth_q_earth_sensor.begin() + static_cast<std::ptrdiff_t>(n), valid) < 100)
    return std::nullopt;

  std::vector<double> t(n);
  for (std::size_t i = 0; i < n; ++i) t[i] = rec.samples[i].time_s;
  std::vector<double> steps;
  steps.reserve(n);
  for (std::size_t i = 1; i < n; ++i)
    if (t[i] > t[i - 1]) steps.push_back(t[i] - t[i - 1]);
  if (steps.size() < 10) return std::nullopt;
  std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2), steps.end());
  ReferenceDelay out;
  out.step_s = steps[steps.size() / 2];
  const double dt = out.step_s;
  const double coarse = 0.25 * dt;
  const double fine = std::min(options.grid_step_s, coarse);

  // Gyroscope: the mean rate over [t_{i−h}, t_{i+h}] from the reference and from the gyroscope.
  const std::size_t h =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(0.5 * options.rate_span_s / dt)));
  // ∫ gyro dt from t_0 to t_i by the trapezoid rule, and how many steps up to i were not finite (a
  // NaN sample spoils the windows it is in, not the rest of the log).
  std::vector<Vec3d> prefix(n, Vec3d::Zero());
  std::vector<std::size_t> bad(n, 0);
  for (std::size_t i = 1; i < n; ++i) {
    const Vec3d step =
        0.5 * (rec.samples[i - 1].gyr_sensor_radps + rec.samples[i].gyr_sensor_radps) * (t[i] - t[i - 1]);
    const bool ok = step.allFinite();
    prefix[i] = prefix[i - 1] + (ok ? step : Vec3d(Vec3d::Zero()));
    bad[i] = bad[i - 1] + (ok ? 0 : 1);
  }
  const Vec3d nan3 = Vec3d::Constant(std::nan(""));
  std::vector<Vec3d> gyr_mean(n, nan3), ref_rate(n, nan3);
  double rate2 = 0.0;
  std::size_t rate_n = 0;
  for (std::size_t i = h; i + h < n; ++i) {
    const double span = t[i + h] - t[i - h];
    if (!(span > 0.0) || bad[i + h] != bad[i - h]) continue;
    gyr_mean[i] = (prefix[i + h] - prefix[i - h]) / span;
    const Quatd& a = rec.truth_q_earth_sensor[i - h];
    const Quatd& b = rec.truth_q_earth_sensor[i + h];
    if (!valid(a) || !valid(b)) continue;
    ref_rate[i] = log_map(multiply(conjugate(a), b)) / span;
    rate2 += ref_rate[i].squaredNorm();
    ++rate_n;
  }
  auto gyr_cost = [&](double tau) {
    Shifted g(t, gyr_mean, tau);
    Vec3d sum = Vec3d::Zero();
    double sum2 = 0.0;
    std::size_t m = 0;
    Vec3d gi;
    for (std::size_t i = h; i + h < n; ++i) {
      if (!ref_rate[i].allFinite() || !g.at(i, gi)) continue;
      const Vec3d d = gi - ref_rate[i];
      sum += d;
      sum2 += d.squaredNorm();
      ++m;
    }
    Fit f;
    f.samples = m;
    if (m > 0) f.cost = sum2 / double(m) - (sum / double(m)).squaredNorm();  // less the fitted bias
    return f;
  };
  // Without rotation neither delay shows (nor the lever arm): the gravity the accelerometer sees
  // changes only while it turns, and a translation alone is too weak a signal to time against
  // positions differentiated twice.
  const bool turning = rate_n >= 100 && std::sqrt(rate2 / double(rate_n)) >= options.min_rate_radps;
  if (turning) {
    if (const auto r = search(gyr_cost, options.max_delay_s, coarse, fine)) {
      out.gyr_delay_s = r->first;
      out.gyr_residual_radps = std::sqrt(std::max(0.0, r->second.cost));
      out.gyr_samples = r->second.samples;
    }
  }

  // Accelerometer: the specific force from the reference positions and orientation.
  if (turning && rec.truth_pos_m.size() == rec.size()) {
    const std::size_t ha =
        std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(0.5 * options.acc_span_s / dt)));
    // The accelerometer and the gyroscope under the triangle of half-width ha samples (the kernel a
    // second difference over ±ha applies to p̈), and the rate's derivative.
    std::vector<Vec3d> acc_tri(n, nan3), gyr_tri(n, nan3), gyr_dot(n, nan3), force(n, nan3);
    const double norm = 1.0 / double(ha * ha);
    for (std::size_t i = ha; i + ha < n; ++i) {
      Vec3d a = Vec3d::Zero(), w = Vec3d::Zero();
      for (std::size_t k = i - ha; k <= i + ha; ++k) {
        const double wk = double(ha) - std::fabs(double(k) - double(i));
        a += wk * rec.samples[k].acc_sensor_mps2;
        w += wk * rec.samples[k].gyr_sensor_radps;
      }
      acc_tri[i] = a * norm;
      gyr_tri[i] = w * norm;
    }
    for (std::size_t i = ha + 1; i + ha + 1 < n; ++i)
      gyr_dot[i] = (gyr_tri[i + 1] - gyr_tri[i - 1]) / (t[i + 1] - t[i - 1]);
    for (std::size_t i = ha; i + ha < n; ++i) {
      const Vec3d& p0 = rec.truth_pos_m[i - ha];
      const Vec3d& p1 = rec.truth_pos_m[i];
      const Vec3d& p2 = rec.truth_pos_m[i + ha];
      const Quatd& q = rec.truth_q_earth_sensor[i];
      if (!p0.allFinite() || !p1.allFinite() || !p2.allFinite() || !valid(q)) continue;
      const double d1 = t[i] - t[i - ha], d2 = t[i + ha] - t[i];
      if (!(d1 > 0.0 && d2 > 0.0)) continue;
      const Vec3d pdd = 2.0 * ((p2 - p1) / d2 - (p1 - p0) / d1) / (d1 + d2);
      force[i] = rotate_inverse(q, Vec3d(pdd + Vec3d(0.0, 0.0, earth::kStandardGravity_mps2)));
    }
    auto acc_cost = [&](double tau) {
      Shifted a(t, acc_tri, tau), w(t, gyr_tri, tau), wd(t, gyr_dot, tau);
      using Mat7 = Eigen::Matrix<double, 7, 7>;
      using Vec7 = Eigen::Matrix<double, 7, 1>;
      Mat7 ata = Mat7::Zero();
      Vec7 atb = Vec7::Zero();
      double bb = 0.0;
      std::size_t m = 0;
      Vec3d ai, wi, wdi;
      for (std::size_t i = ha + 1; i + ha + 1 < n; ++i) {
        if (!force[i].allFinite() || !a.at(i, ai) || !w.at(i, wi) || !wd.at(i, wdi)) continue;
        const Vec3d res = ai - force[i];
        Eigen::Matrix<double, 3, 7> A;
        A.leftCols<3>().setIdentity();
        A.col(3) = rotate_inverse(rec.truth_q_earth_sensor[i], Vec3d(0.0, 0.0, 1.0));
        const Eigen::Matrix3d sw = skew(wi);
        A.rightCols<3>() = -(skew(wdi) + sw * sw);
        ata.noalias() += A.transpose() * A;
        atb.noalias() += A.transpose() * res;
        bb += res.squaredNorm();
        ++m;
      }
      Fit f;
      f.samples = m;
      if (m < 100) return Fit{};
      const Vec7 x = ata.ldlt().solve(atb);
      f.cost = (bb - x.dot(atb)) / double(m);
      f.lever = x.tail<3>();
      return f;
    };
    if (const auto r = search(acc_cost, options.max_delay_s, coarse, fine)) {
      out.acc_delay_s = r->first;
      out.acc_residual_mps2 = std::sqrt(std::max(0.0, r->second.cost));
      out.acc_samples = r->second.samples;
      out.lever_arm_m = r->second.lever;
    }
  }
  return out;
}

}  // namespace imulab::host

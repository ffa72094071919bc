// Allan deviation and the noise terms read off it.
#include "imulab/calib/allan.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <Eigen/Dense>

#include "imulab/calib/calibration.hpp"
#include "imulab/calib/svg_plot.hpp"

namespace imulab::host {
namespace {

constexpr double kFloorFactor = 0.6642824702679600;  // √(2 ln 2 / π), IEEE 952 C.1.4

// Local log-log slope at point i (central difference).
double slope_at(const AllanCurve& c, std::size_t i) {
  const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(c.tau_s.size() - 1, i + 1);
  if (a == b) return 0.0;
  return std::log(c.adev[b] / c.adev[a]) / std::log(c.tau_s[b] / c.tau_s[a]);
}

// A line of fixed slope s through the points whose local slope lies within ±tol of s:
// log σ = log C + s·log τ, C by least squares (the mean of log σ − s·log τ), weighted by 1/error².
NoiseTerm fit_slope(const AllanCurve& c, double s, double tol, double tau_at, double factor) {
  NoiseTerm t;
  double sw = 0.0, sv = 0.0;
  for (std::size_t i = 0; i < c.tau_s.size(); ++i) {
    if (std::abs(slope_at(c, i) - s) > tol) continue;
    const double w = 1.0 / std::pow(c.error[i] / c.adev[i], 2.0);
    sw += w;
    sv += w * (std::log(c.adev[i]) - s * std::log(c.tau_s[i]));
    if (t.points == 0) t.tau_min_s = c.tau_s[i];
    t.tau_max_s = c.tau_s[i];
    ++t.points;
  }
  if (t.points == 0) return t;
  const double log_c = sv / sw;
  t.value = std::exp(log_c + s * std::log(tau_at)) * factor;
  return t;
}

// Bias instability from the whole curve (IEEE Std 952-1997, annex C: the Allan variance of independent
// noise terms is the sum of their variances): weighted least squares of
//     σ²(τ) = N²/τ + C + K²·τ/3      (white noise, flicker floor C = (0.664·B)², rate random walk)
// over the points with τ ≥ kFitMinTau_s. The floor is read where white noise and random walk are
// modelled rather than at the curve's minimum, which reads their sum there (the accelerometer: all
// three are of the same size near 100–500 s) and, being the least of many noisy points, lies low
// (the gyroscope over 2 h: −13 % on average, −56 % at worst on 40 simulated chips). Each point's
// weight is 1/(its variance's 1σ)² = 1/(2σ²·rel)², rel = error/adev (IEEE 952 C.2's estimate),
// taken from the fitted curve after a first pass so that a point's weight does not follow its own
// scatter. A term fitted negative is dropped and the rest refitted (the coefficients are variances).
constexpr double kFitMinTau_s = 1.0;
NoiseTerm fit_floor(const AllanCurve& c) {
  NoiseTerm t;
  std::vector<std::size_t> idx;
  for (std::size_t i = 0; i < c.tau_s.size(); ++i)
    if (c.tau_s[i] >= kFitMinTau_s) idx.push_back(i);
  if (idx.size() < 3) return t;
  std::array<bool, 3> use{true, true, true};  // N², C, K²
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int pass = 0; pass < 3; ++pass) {
    for (;;) {
      const auto cols = Eigen::Index(std::count(use.begin(), use.end(), true));
      Eigen::MatrixXd a(Eigen::Index(idx.size()), cols);
      Eigen::VectorXd b(Eigen::Index(idx.size()));
      for (std::size_t r = 0; r < idx.size(); ++r) {
        const std::size_t i = idx[r];
        const double tau = c.tau_s[i], rel = c.error[i] / c.adev[i];
        const double model = x[0] / tau + x[1] + x[2] * tau / 3.0;
        const double var = pass == 0 || !(model > 0.0) ? c.adev[i] * c.adev[i] : model;
        const double w = 1.0 / (2.0 * var * rel);
        const std::array<double, 3> col{w / tau, w, w * tau / 3.0};
        Eigen::Index k = 0;
        for (std::size_t j = 0; j < 3; ++j)
          if (use[j]) a(Eigen::Index(r), k++) = col[j];
        b[Eigen::Index(r)] = w * c.adev[i] * c.adev[i];
      }
      const Eigen::VectorXd s = a.colPivHouseholderQr().solve(b);
      Eigen::Index k = 0;
      bool dropped = false;
      for (std::size_t j = 0; j < 3; ++j) {
        x[Eigen::Index(j)] = use[j] ? s[k++] : 0.0;
        if (use[j] && j != 1 && x[Eigen::Index(j)] < 0.0) {
          use[j] = false;
          dropped = true;
        }
      }
      if (!dropped) break;
    }
  }
  if (!(x[1] > 0.0)) return t;  // no floor above the white noise and the random walk
  t.value = std::sqrt(x[1]) / kFloorFactor;
  t.tau_min_s = c.tau_s[idx.front()];
  t.tau_max_s = c.tau_s[idx.back()];
  t.points = idx.size();
  return t;
}

std::vector<double> axis_of(std::span<const ImuSampled> s, bool gyro, int a) {
  std::vector<double> v(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) v[i] = gyro ? s[i].gyr_sensor_radps[a] : s[i].acc_sensor_mps2[a];
  return v;
}

AxisNoise analyse(std::span<const double> x, double rate_hz, int ppd) {
  AxisNoise n;
  n.curve = overlapping_adev(x, rate_hz, ppd);
  const auto& c = n.curve;
  // White noise: σ(τ) = N_IEEE/√τ; read at τ = 1 s. The datasheet's one-sided density is √2 larger.
  n.white = fit_slope(c, -0.5, 0.15, 1.0, 1.0);
  n.arw = n.white.value;
  n.white.value *= std::sqrt(2.0);
  // Bias instability: the floor of the fitted curve (fit_floor); where too few points lie at
  // τ ≥ 1 s, the minimum / 0.664, its range the points within 10 % of the minimum.
  n.bias_instability = fit_floor(c);
  const auto it = std::min_element(c.adev.begin(), c.adev.end());
  if (it != c.adev.end()) {
    const double floor = *it;
    n.floor = floor;
    if (n.bias_instability.points == 0) {
      n.bias_instability.value = floor / kFloorFactor;
      for (std::size_t i = 0; i < c.tau_s.size(); ++i) {
        if (c.adev[i] > 1.1 * floor) continue;
        if (n.bias_instability.points == 0) n.bias_instability.tau_min_s = c.tau_s[i];
        n.bias_instability.tau_max_s = c.tau_s[i];
        ++n.bias_instability.points;
      }
    }
    // Random walk: σ(τ) = K·√(τ/3) on the +½ line after the floor; K = σ(3 s) on that line.
    AllanCurve tail;
    for (std::size_t i = std::size_t(it - c.adev.begin()); i < c.tau_s.size(); ++i) {
      tail.tau_s.push_back(c.tau_s[i]);
      tail.adev.push_back(c.adev[i]);
      tail.error.push_back(c.error[i]);
    }
    if (tail.tau_s.size() >= 3) n.random_walk = fit_slope(tail, 0.5, 0.15, 3.0, 1.0);
    if (n.random_walk.points < 2) {
      // Not reached within the recording: the last point bounds it from above.
      n.random_walk = {};
      n.random_walk.value = c.adev.back() * std::sqrt(3.0 / c.tau_s.back());
      n.random_walk.tau_min_s = n.random_walk.tau_max_s = c.tau_s.back();
      n.random_walk.bound = true;
    }
  }
  return n;
}

}  // namespace

AllanCurve overlapping_adev(std::span<const double> rate, double rate_hz, int ppd, double max_fraction) {
  AllanCurve c;
  const std::size_t n = rate.size();
  if (n < 4) return c;
  const double tau0 = 1.0 / rate_hz;
  // θ_k = Σ_{j<k} y_j·τ0 (the integrated signal), mean removed first for precision.
  double mean = 0.0;
  for (double v : rate) mean += v;
  mean /= double(n);
  std::vector<double> theta(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) theta[i + 1] = theta[i] + (rate[i] - mean) * tau0;
  const auto m_max = std::size_t(std::floor(double(n) * max_fraction));
  std::size_t last = 0;
  for (int k = 0;; ++k) {
    const auto m = std::size_t(std::llround(std::pow(10.0, double(k) / double(ppd))));
    if (m > m_max || 2 * m >= n) break;
    if (m == last) continue;
    last = m;
    // σ²(τ) = Σ (θ_{i+2m} − 2θ_{i+m} + θ_i)² / (2τ²(N − 2m)) over i = 0 … N − 2m (IEEE 952 C.2).
    double s = 0.0;
    const std::size_t terms = n + 1 - 2 * m;
    for (std::size_t i = 0; i < terms; ++i) {
      const double d = theta[i + 2 * m] - 2.0 * theta[i + m] + theta[i];
      s += d * d;
    }
    const double tau = double(m) * tau0;
    const double var = s / (2.0 * tau * tau * double(terms));
    c.tau_s.push_back(tau);
    c.adev.push_back(std::sqrt(var));
    c.error.push_back(std::sqrt(var) / std::sqrt(2.0 * (double(n) / double(m) - 1.0)));
  }
  return c;
}

AllanResult allan_analysis(std::span<const ImuSampled> s, int ppd) {
  AllanResult r;
  const double dt = sample_period_s(s);
  r.rate_hz = 1.0 / dt;
  r.duration_s = dt * double(s.size() - 1);
  if (r.duration_s < 100.0)
    throw CalibrationError(
        fmt::format("{:.1f} s is too short for an Allan analysis (≥ 100 s; hours for the bias "
                    "instability and the random walk)",
                    r.duration_s));
  for (int a = 0; a < 3; ++a) {
    r.gyr[std::size_t(a)] = analyse(axis_of(s, true, a), r.rate_hz, ppd);
    r.acc[std::size_t(a)] = analyse(axis_of(s, false, a), r.rate_hz, ppd);
  }
  r.stillness = check_stillness(s, r.rate_hz);
  return r;
}

Stillness check_stillness(std::span<const ImuSampled> s, double rate_hz) {
  Stillness st;
  const auto m = std::max<std::size_t>(2, std::size_t(std::llround(kStillWindowS * rate_hz)));
  st.windows = s.size() / m;
  if (st.windows < 2) return st;
  // Window means: gyro x y z, accel x y z.
  std::vector<std::array<double, 6>> mean(st.windows);
  for (std::size_t w = 0; w < st.windows; ++w) {
    std::array<double, 6> sum{};
    for (std::size_t i = w * m; i < (w + 1) * m; ++i) {
      for (int a = 0; a < 3; ++a) {
        sum[std::size_t(a)] += s[i].gyr_sensor_radps[a];
        sum[std::size_t(a) + 3] += s[i].acc_sensor_mps2[a];
      }
    }
    for (double& v : sum) v /= double(m);
    mean[w] = sum;
  }
  const auto end_s = [&](std::size_t w) { return s[(w + 1) * m - 1].time_s - s.front().time_s; };
  // The robust σ of each axis' difference; a floor far below any sensor's noise keeps a noiseless
  // (simulated) recording's rounding from counting.
  std::array<double, 6> sigma{};
  std::vector<double> d(st.windows - 1);
  for (std::size_t a = 0; a < 6; ++a) {
    for (std::size_t w = 0; w + 1 < st.windows; ++w) d[w] = std::abs(mean[w + 1][a] - mean[w][a]);
    const auto mid = d.begin() + std::ptrdiff_t(d.size() / 2);
    std::nth_element(d.begin(), mid, d.end());
    sigma[a] = std::max(1.4826 * *mid, 1e-9);
  }
  for (std::size_t w = 0; w + 1 < st.windows; ++w) {
    bool step = false;
    for (std::size_t a = 0; a < 6; ++a)
      step = step || std::abs(mean[w + 1][a] - mean[w][a]) > kStillSteps * sigma[a];
    if (step && st.steps++ == 0) st.first_step_s = end_s(w + 1);
  }
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const auto& w : mean) up += Eigen::Vector3d(w[3], w[4], w[5]);
  if (!(up.norm() > 0.0)) return st;
  up.normalize();
  for (std::size_t w = 0; w < st.windows; ++w) {
    const Eigen::Vector3d f(mean[w][3], mean[w][4], mean[w][5]);
    const double n = f.norm();
    if (!(n > 0.0)) continue;
    const double deg = std::acos(std::clamp(f.dot(up) / n, -1.0, 1.0)) * 180.0 / std::numbers::pi;
    if (deg > st.max_tilt_deg) {
      st.max_tilt_deg = deg;
      st.max_tilt_s = end_s(w);
    }
  }
  return st;
}

std::string Stillness::summary() const {
  if (still()) return "";
  std::string out;
  if (steps > 0)
    out =
        fmt::format("{} step{} between {:.0f}-s windows beyond {:.0f} σ of the noise (the first at {:.1f} s)",
                    steps, steps == 1 ? "" : "s", kStillWindowS, kStillSteps, first_step_s);
  if (max_tilt_deg > kStillTiltDeg)
    out += fmt::format(
        "{}gravity's direction moved by up to {:.1f}° (at {:.1f} s; a still board's accelerometer "
        "drifts by less than {:.0f}°)",
        out.empty() ? "" : "; ", max_tilt_deg, max_tilt_s, kStillTiltDeg);
  return out;
}

std::string kalibr_imu_yaml(const AllanResult& r, const std::string& topic) {
  auto mean = [](const std::array<AxisNoise, 3>& a, auto f) { return (f(a[0]) + f(a[1]) + f(a[2])) / 3.0; };
  const double gn = mean(r.gyr, [](const AxisNoise& x) { return x.arw; });
  const double an = mean(r.acc, [](const AxisNoise& x) { return x.arw; });
  const double gw = mean(r.gyr, [](const AxisNoise& x) { return x.random_walk.value; });
  const double aw = mean(r.acc, [](const AxisNoise& x) { return x.random_walk.value; });
  const bool bound = r.gyr[0].random_walk.bound || r.acc[0].random_walk.bound;
  return fmt::format(
      "# IMU noise model for Kalibr (https://github.com/ethz-asl/kalibr/wiki/IMU-Noise-Model), from imulab "
      "allan.\n"
      "# Continuous-time values, SI units, averaged over the three axes. Noise densities are σ(τ = 1 s) on "
      "the\n"
      "# Allan curve's −1/2 line; random walks K from σ = K·√(τ/3) on its +1/2 line{}.\n"
      "# Kalibr advises inflating these (e.g. ×10 for the random walks) for a real, non-static use.\n"
      "accelerometer_noise_density: {:.6e}   # m/s^2/sqrt(Hz)\n"
      "accelerometer_random_walk: {:.6e}     # m/s^3/sqrt(Hz)\n"
      "gyroscope_noise_density: {:.6e}       # rad/s/sqrt(Hz)\n"
      "gyroscope_random_walk: {:.6e}         # rad/s^2/sqrt(Hz)\n"
      "rostopic: {}\n"
      "update_rate: {:.3f}                   # Hz\n",
      bound ? " (upper bounds: the recording is too short to reach the +1/2 line)" : "", an, aw, gn, gw,
      topic, r.rate_hz);
}

void write_allan_plot(const std::string& path, const AllanResult& r) {
  constexpr double dps = 180.0 / std::numbers::pi;
  const double mg = 1e3 / earth::kStandardGravity_mps2;
  std::vector<Plot> plots(2);
  const char* ax[] = {"x", "y", "z"};
  for (int sensor = 0; sensor < 2; ++sensor) {
    auto& p = plots[std::size_t(sensor)];
    p.log_x = p.log_y = true;
    p.title = sensor == 0 ? "Gyroscope Allan deviation" : "Accelerometer Allan deviation";
    p.x_label = "τ (s)";
    p.y_label = sensor == 0 ? "σ(τ) (°/s)" : "σ(τ) (mg)";
    const double unit = sensor == 0 ? dps : mg;
    const auto& axes = sensor == 0 ? r.gyr : r.acc;
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& a = axes[k];
      PlotSeries s{std::string(ax[k]), a.curve.tau_s, {}, plot_color(k), true, true, false};
      for (double v : a.curve.adev) s.y.push_back(v * unit);
      p.series.push_back(s);
      // Fitted lines over the whole τ range: N/√τ, the floor, K·√(τ/3).
      PlotSeries wn{k == 0 ? "fitted: N/√τ, floor, K√(τ/3)" : "", {}, {}, plot_color(k), true, false, true};
      PlotSeries fl{"", {}, {}, plot_color(k), true, false, true};
      PlotSeries rw{"", {}, {}, plot_color(k), true, false, true};
      for (double t : a.curve.tau_s) {
        wn.x.push_back(t);
        wn.y.push_back(a.arw / std::sqrt(t) * unit);
        fl.x.push_back(t);
        fl.y.push_back(a.bias_instability.value * kFloorFactor * unit);
        rw.x.push_back(t);
        rw.y.push_back(a.random_walk.value * std::sqrt(t / 3.0) * unit);
      }
      p.series.push_back(wn);
      p.series.push_back(fl);
      p.series.push_back(rw);
    }
  }
  write_svg(path, plots);
}

}  // namespace imulab::host

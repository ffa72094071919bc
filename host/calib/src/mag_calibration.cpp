// The magnetometer ellipsoid fit and its quality figures (docs/calibration.md, "Magnetometer").
#include "imulab/calib/mag_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <fmt/format.h>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <nlohmann/json.hpp>

#include "imulab/io/calibration_file.hpp"

namespace imulab::host {
namespace {

using json = nlohmann::json;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Mat64 = Eigen::Matrix<double, 6, 4>;
using Mat4 = Eigen::Matrix<double, 4, 4>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Vec4 = Eigen::Matrix<double, 4, 1>;

constexpr int kBands = 10, kSectors = 10;

json vec_json(const Vec3d& v) { return json::array({v[0], v[1], v[2]}); }
json mat_json(const Mat3<double>& m) {
  json a = json::array();
  for (Eigen::Index r = 0; r < 3; ++r) a.push_back(json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return a;
}

json quality_json(const MagQuality& q) {
  return {{"readings", q.readings},
          {"bins_hit", q.bins_hit},
          {"coverage_percent", q.coverage_percent},
          {"gaps_percent", q.gaps_percent},
          {"variance_percent", q.variance_percent},
          {"wobble_percent", q.wobble_percent},
          {"fit_error_percent", q.fit_error_percent},
          {"field_uT", q.field_uT},
          {"mean_field_uT", q.mean_field_uT}};
}

// A general quadric aᵀ·[x² y² z² 2yz 2xz 2xy 2x 2y 2z 1] = 0 fitted to points near the unit sphere with
// Li and Griffiths' constraint 4J − I² = 1 (k = 4, their eq. 8: I = a + b + c, J = ab + bc + ca − f² −
// g² − h²), which admits ellipsoids only (those with their shortest axis over half their longest, every
// magnetometer's). The constrained least squares S·v = λ·C·v splits (their eq. 13–16) into the 6×6
// eigenproblem C1⁻¹·(S11 − S12·S22⁻¹·S12ᵀ)·v1 = λ·v1, whose eigenvector of the one positive eigenvalue
// is the fit, and v2 = −S22⁻¹·S12ᵀ·v1. Returns false when the system is singular.
bool li_griffiths(const std::vector<Vec3d>& p, Eigen::Matrix<double, 10, 1>& v) {
  Eigen::Matrix<double, 10, 10> s = Eigen::Matrix<double, 10, 10>::Zero();
  for (const Vec3d& q : p) {
    Eigen::Matrix<double, 10, 1> d;
    const double x = q.x(), y = q.y(), z = q.z();
    d << x * x, y * y, z * z, 2.0 * y * z, 2.0 * x * z, 2.0 * x * y, 2.0 * x, 2.0 * y, 2.0 * z, 1.0;
    s.noalias() += d * d.transpose();
  }
  const Mat6 s11 = s.topLeftCorner<6, 6>();
  const Mat64 s12 = s.topRightCorner<6, 4>();
  const Mat4 s22 = s.bottomRightCorner<4, 4>();
  const Eigen::FullPivLU<Mat4> lu22(s22);
  if (!lu22.isInvertible()) return false;
  const Eigen::Matrix<double, 4, 6> s22_s21 = lu22.solve(s12.transpose());
  Mat6 c1 = Mat6::Zero();
  c1.topLeftCorner<3, 3>() << -1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, -1.0;
  c1.bottomRightCorner<3, 3>() = -4.0 * Mat3<double>::Identity();
  const Mat6 e = c1.inverse() * (s11 - s12 * s22_s21);
  const Eigen::EigenSolver<Mat6> es(e);
  if (es.info() != Eigen::Success) return false;
  int best = -1;
  for (int i = 0; i < 6; ++i) {
    const auto lambda = es.eigenvalues()[i];
    if (std::fabs(lambda.imag()) > 1e-9 * std::max(1.0, std::fabs(lambda.real()))) continue;
    if (lambda.real() > 0.0 && (best < 0 || lambda.real() > es.eigenvalues()[best].real())) best = i;
  }
  if (best < 0) return false;
  const Vec6 v1 = es.eigenvectors().col(best).real();
  const Vec4 v2 = -s22_s21 * v1;
  v << v1, v2;
  return v.allFinite();
}

Vec3d mean_of(const std::vector<Vec3d>& p) {
  Vec3d m = Vec3d::Zero();
  for (const Vec3d& q : p) m += q;
  return m / static_cast<double>(p.size());
}

}  // namespace

int sphere_bin(const Vec3d& direction) {
  const double n = direction.norm();
  const double z = std::clamp(direction.z() / n, -1.0, 1.0);
  const int band = std::clamp(static_cast<int>(std::floor((z + 1.0) / 2.0 * kBands)), 0, kBands - 1);
  const double az = std::atan2(direction.y(), direction.x()) + std::numbers::pi;  // [0, 2π]
  const int sector =
      std::clamp(static_cast<int>(std::floor(az / (2.0 * std::numbers::pi) * kSectors)), 0, kSectors - 1);
  return band * kSectors + sector;
}

Vec3d sphere_bin_centre(int bin) {
  const int band = bin / kSectors, sector = bin % kSectors;
  const double z = -1.0 + (2.0 * band + 1.0) / kBands;
  const double az = (2.0 * sector + 1.0) * std::numbers::pi / kSectors - std::numbers::pi;
  const double r = std::sqrt(1.0 - z * z);
  return {r * std::cos(az), r * std::sin(az), z};
}

MagQuality mag_quality(std::span<const Vec3d> m, double field_uT) {
  MagQuality q;
  q.readings = m.size();
  q.field_uT = field_uT;
  if (m.empty() || !(field_uT > 0.0)) return q;
  std::array<Vec3d, kSphereBins> sum{};
  std::array<std::size_t, kSphereBins> count{};
  sum.fill(Vec3d::Zero());
  double s1 = 0.0, s2 = 0.0, e2 = 0.0;
  for (const Vec3d& v : m) {
    const double n = v.norm();
    s1 += n;
    s2 += n * n;
    const double e = (n * n - field_uT * field_uT) / (2.0 * field_uT * field_uT);
    e2 += e * e;
    if (!(n > 0.0)) continue;
    const auto b = static_cast<std::size_t>(sphere_bin(v));
    sum[b] += v;
    ++count[b];
  }
  const double k = static_cast<double>(m.size());
  q.mean_field_uT = s1 / k;
  const double var = std::max(0.0, s2 / k - q.mean_field_uT * q.mean_field_uT);
  q.variance_percent = q.mean_field_uT > 0.0 ? 100.0 * std::sqrt(var) / q.mean_field_uT : 100.0;
  q.fit_error_percent = 100.0 * std::sqrt(e2 / k);
  Vec3d wobble = Vec3d::Zero();
  for (int b = 0; b < kSphereBins; ++b) {
    const auto i = static_cast<std::size_t>(b);
    if (count[i] == 0) continue;
    ++q.bins_hit;
    wobble += sum[i] / static_cast<double>(count[i]) - field_uT * sphere_bin_centre(b);
  }
  q.coverage_percent = 100.0 * q.bins_hit / kSphereBins;
  q.gaps_percent = 100.0 - q.coverage_percent;
  q.wobble_percent = q.bins_hit > 0 ? 100.0 * wobble.norm() / q.bins_hit / field_uT : 100.0;
  return q;
}

MagFitResult fit_magnetometer(std::span<const ImuSampled> samples, const MagFitParams& params) {
  std::vector<Vec3d> raw;
  for (const ImuSampled& s : samples)
    if (s.has_mag() && s.mag_sensor_uT.allFinite()) raw.push_back(s.mag_sensor_uT);
  if (raw.empty()) throw CalibrationError("the recording holds no magnetometer readings");
  if (raw.size() < params.min_readings)
    throw CalibrationError(fmt::format("{} magnetometer readings; the fit needs at least {}: record longer",
                                       raw.size(), params.min_readings));
  MagFitResult r;
  // Centred and scaled to unit rms radius: the design matrix's columns then share one magnitude.
  const Vec3d centre0 = mean_of(raw);
  Mat3<double> cov = Mat3<double>::Zero();
  double scale2 = 0.0;
  for (const Vec3d& q : raw) {
    const Vec3d d = q - centre0;
    cov += d * d.transpose();
    scale2 += d.squaredNorm();
  }
  cov /= static_cast<double>(raw.size());
  const double scale = std::sqrt(scale2 / static_cast<double>(raw.size()));
  {
    std::vector<Vec3d> about_mean(raw.size());
    for (std::size_t i = 0; i < raw.size(); ++i) about_mean[i] = raw[i] - centre0;
    r.raw_quality = mag_quality(about_mean, scale);
  }
  // A rotation about one axis keeps the readings on a circle: through it pass infinitely many
  // ellipsoids, and the smallest principal spread tells (noise only, far below the others).
  const Eigen::SelfAdjointEigenSolver<Mat3<double>> pca(cov);
  const Vec3d spread = pca.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
  r.planarity = spread[2] > 0.0 ? spread[0] / spread[2] : 0.0;
  if (!(spread[2] >= params.min_spread_uT))
    throw CalibrationError(fmt::format(
        "the readings hardly change (spread {:.2f} µT, needs {:.1f} µT): the board did not turn; turn it "
        "through every orientation while recording",
        spread[2], params.min_spread_uT));
  if (!(r.planarity >= params.min_planarity))
    throw CalibrationError(fmt::format(
        "the readings lie near a plane (spread {:.2f} µT across it, {:.2f} µT along it: planarity {:.3f}, "
        "needs {:.2f}): a rotation about one axis cannot fix an ellipsoid; turn the board about all its axes",
        spread[0], spread[2], r.planarity, params.min_planarity));

  std::vector<Vec3d> p(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) p[i] = (raw[i] - centre0) / scale;
  Eigen::Matrix<double, 10, 1> v;
  if (!li_griffiths(p, v)) throw CalibrationError("the ellipsoid fit found no solution (singular readings)");
  Mat3<double> a;
  a << v[0], v[5], v[4], v[5], v[1], v[3], v[4], v[3], v[2];
  const Vec3d u(v[6], v[7], v[8]);
  const Eigen::FullPivLU<Mat3<double>> lu(a);
  if (!lu.isInvertible()) throw CalibrationError("the ellipsoid fit degenerated (a singular quadric)");
  const Vec3d c = -lu.solve(u);  // (x − c)ᵀ·A·(x − c) = cᵀ·A·c − d
  const double rhs = c.dot(a * c) - v[9];
  if (!(std::fabs(rhs) > 0.0) || !std::isfinite(rhs))
    throw CalibrationError("the ellipsoid fit degenerated (a quadric through its own centre)");
  const Mat3<double> shape = a / rhs;  // unit-radius form, in the scaled coordinates
  const Eigen::SelfAdjointEigenSolver<Mat3<double>> es(shape);
  if (es.info() != Eigen::Success || !(es.eigenvalues().minCoeff() > 0.0))
    throw CalibrationError("the readings do not form an ellipsoid (the quadric fitted is not one)");
  // Back to µT: x_scaled = (x − centre0)/scale, so the ellipsoid is (x − h)ᵀ·(shape/scale²)·(x − h) = 1.
  r.cal.hard_iron_uT = centre0 + scale * c;
  const Vec3d lambda = es.eigenvalues() / (scale * scale);
  const Mat3<double> sqrt_shape =
      es.eigenvectors() * lambda.cwiseSqrt().asDiagonal() * es.eigenvectors().transpose();
  // Semi-axes 1/√λ_i: the sphere of equal volume has their geometric mean as radius.
  r.field_uT = std::pow(lambda.prod(), -1.0 / 6.0);
  r.cal.soft_iron = r.field_uT * sqrt_shape;

  std::vector<Vec3d> m(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) m[i] = r.cal.soft_iron * (raw[i] - r.cal.hard_iron_uT);
  r.quality = mag_quality(m, r.field_uT);
  if (r.quality.coverage_percent < params.min_coverage_percent)
    throw CalibrationError(fmt::format(
        "the readings cover {:.0f} % of the sphere ({} of {} bins); the fit needs {:.0f} %: turn the board "
        "through more orientations (every face up and down, and between)",
        r.quality.coverage_percent, r.quality.bins_hit, kSphereBins, params.min_coverage_percent));
  if (r.quality.fit_error_percent > params.max_fit_error_percent)
    throw CalibrationError(fmt::format(
        "the readings do not lie on one ellipsoid (fit error {:.1f} % of the field, at most {:.1f} %): a "
        "magnet, a ferrous table or a motor nearby while recording? Record again away from them",
        r.quality.fit_error_percent, params.max_fit_error_percent));
  return r;
}

std::string MagFitResult::report_json() const {
  json j;
  j["method"] = "ellipsoid (Li & Griffiths 2004)";
  j["hard_iron_uT"] = vec_json(cal.hard_iron_uT);
  j["soft_iron"] = mat_json(cal.soft_iron);
  j["field_uT"] = field_uT;
  j["field_scaling"] = "volume-preserving (det soft_iron = 1): the field's norm as measured";
  j["planarity"] = planarity;
  j["quality"] = quality_json(quality);
  j["raw_quality"] = quality_json(raw_quality);
  j["models"] = json::parse(mag_models_json(cal, field_uT));
  return j.dump();
}

}  // namespace imulab::host

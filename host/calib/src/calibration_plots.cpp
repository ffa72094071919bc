// The calibration plots (SVG).
#include "imulab/calib/calibration_plots.hpp"

#include <algorithm>
#include <numbers>

#include "imulab/calib/svg_plot.hpp"

namespace imulab::host {

void write_pose_residual_plot(const std::string& path, const AccelCalibrationResult& r) {
  constexpr double mg = 1e3 / earth::kStandardGravity_mps2;
  Plot p;
  p.title = "Accelerometer calibration (" + r.method + "): |a| − g per pose";
  p.x_label = "pose";
  p.y_label = "|a| − g (mg)";
  PlotSeries raw{"raw", {}, {}, plot_color(1), true, true, true};
  PlotSeries cal{"calibrated", {}, {}, plot_color(0), true, true, false};
  for (std::size_t i = 0; i < r.poses.size(); ++i) {
    raw.x.push_back(double(i + 1));
    raw.y.push_back(r.poses[i].raw_residual_mps2 * mg);
    cal.x.push_back(double(i + 1));
    cal.y.push_back(r.poses[i].residual_mps2 * mg);
  }
  p.series = {raw, cal};
  Plot zoom = p;
  zoom.title = "calibrated only";
  zoom.series = {cal};
  write_svg(path, {p, zoom});
}

void write_temperature_plot(const std::string& path, const TemperatureFitResult& r) {
  constexpr double dps = 180.0 / std::numbers::pi, mg = 1e3 / earth::kStandardGravity_mps2;
  Plot g, a;
  g.title = "Gyroscope offset against temperature";
  g.x_label = "temperature (°C)";
  g.y_label = "offset − offset at reference (°/s)";
  a.title = "Accelerometer offset against temperature";
  a.x_label = g.x_label;
  a.y_label = "offset − offset at reference (mg)";
  const char* ax[] = {"x", "y", "z"};
  for (std::size_t k = 0; k < 3; ++k) {
    for (int sensor = 0; sensor < 2; ++sensor) {
      const auto& m = sensor == 0 ? r.gyr[k] : r.acc[k];
      const double unit = sensor == 0 ? dps : mg;
      PlotSeries data{
          std::string(sensor == 0 ? "gyr " : "acc ") + ax[k], {}, {}, plot_color(k), false, true, false};
      PlotSeries model{"", {}, {}, plot_color(k), true, false, true};
      for (const auto& b : r.bins) {
        const double v = sensor == 0 ? b.gyr_mean_radps[Eigen::Index(k)] : b.acc_mean_mps2[Eigen::Index(k)];
        data.x.push_back(b.temperature_c);
        data.y.push_back((v - m.offset) * unit);
      }
      for (int i = 0; i <= 100; ++i) {
        const double t = r.min_c + (r.max_c - r.min_c) * double(i) / 100.0;
        const double v = m.slope * (t - r.reference_c) + m.slope_above * std::max(0.0, t - m.knee_c);
        model.x.push_back(t);
        model.y.push_back(v * unit);
      }
      auto& plot = sensor == 0 ? g : a;
      plot.series.push_back(data);
      plot.series.push_back(model);
    }
  }
  write_svg(path, {g, a});
}

}  // namespace imulab::host

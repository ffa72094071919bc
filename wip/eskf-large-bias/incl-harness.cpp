// Experiment harness: eskf over an imulab-simulated CSV, inclination error vs truth.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
#include "imulab/core/estimators/error_state_kf.hpp"
using namespace imulab;
int main(int argc, char** argv) {
  std::ifstream f(argv[1]);
  double t0 = std::atof(argv[2]);
  using E = est::ErrorStateKf<double>;
  E::Params p;
  for (int i = 3; i < argc; ++i) {
    std::string kv = argv[i];
    auto eq = kv.find('=');
    std::string k = kv.substr(0, eq);
    double v = std::atof(kv.c_str() + eq + 1);
    bool ok = false;
    for (const auto& info : E::kParams)
      if (info.name == k) {
        p.*(info.field) = v;
        ok = true;
      }
    if (!ok) {
      std::fprintf(stderr, "bad %s\n", k.c_str());
      return 1;
    }
  }
  E e(p);
  std::string line;
  std::vector<std::string> hdr;
  int it = -1, ia = -1, ig = -1, iq = -1;
  double prev = NAN, mx = 0;
  std::vector<double> cps{1, 2, 5, 10, 15, 20, 25, 30, 40, 50, 60, 70, 80, 89};
  size_t ci = 0;
  std::string out;
  int rests = 0;
  while (std::getline(f, line)) {
    if (line[0] == '#') continue;
    std::vector<std::string> c;
    std::stringstream ss(line);
    std::string x;
    while (std::getline(ss, x, ',')) c.push_back(x);
    if (hdr.empty()) {
      hdr = c;
      for (size_t i = 0; i < c.size(); ++i) {
        if (c[i] == "time_s") it = i;
        if (c[i] == "acc_x_mps2") ia = i;
        if (c[i] == "gyr_x_radps") ig = i;
        if (c[i] == "true_qw") iq = i;
      }
      continue;
    }
    ImuSample<double> s;
    double t = std::atof(c[it].c_str());
    for (int k = 0; k < 3; ++k) {
      s.acc_sensor_mps2[k] = std::atof(c[ia + k].c_str());
      s.gyr_sensor_radps[k] = std::atof(c[ig + k].c_str());
    }
    double dt = std::isnan(prev) ? 0.005 : t - prev;
    prev = t;
    e.update(s, dt);
    rests += e.diagnostics().rest;
    if (std::getenv("DBG") && std::fmod(t, 1.0) < dt * 0.99 && t > 18 && t < 32) {
      const auto& st = e.state();
      std::printf("t %.1f lp %.2f %.2f %.2f b %.2f %.2f %.2f sdP %.3f rest_s %.2f\n", t, st.gyr_lp.x() * 57.3,
                  st.gyr_lp.y() * 57.3, st.gyr_lp.z() * 57.3, st.bias_radps.x() * 57.3,
                  st.bias_radps.y() * 57.3, st.bias_radps.z() * 57.3, std::sqrt(st.p.f.trace()) * 57.3,
                  st.rest_s);
    }
    auto q = e.orientation();
    Quaternion<double> qt{std::atof(c[iq].c_str()), std::atof(c[iq + 1].c_str()),
                          std::atof(c[iq + 2].c_str()), std::atof(c[iq + 3].c_str())};
    auto up = [](const Quaternion<double>& q) {
      return Vec3<double>(2 * (q.x * q.z - q.w * q.y), 2 * (q.y * q.z + q.w * q.x),
                          1 - 2 * (q.x * q.x + q.y * q.y));
    };
    double d = std::clamp(up(q).dot(up(qt)), -1.0, 1.0);
    double err = std::acos(d) * 180 / M_PI;
    if (t >= t0) mx = std::max(mx, err);
    if (ci < cps.size() && t >= cps[ci]) {
      char b[64];
      std::snprintf(b, sizeof b, " %g:%.2f", cps[ci], err);
      out += b;
      ++ci;
    }
  }
  auto b = e.bias() * 180 / M_PI;
  std::printf("max>=%g %.3f |%s | bias %.1f %.1f %.1f rest %d\n", t0, mx, out.c_str(), b.x(), b.y(), b.z(),
              rests);
}

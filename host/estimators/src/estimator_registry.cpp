#include "imulab/estimators/estimator_registry.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <memory>
#include <new>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

#include <fmt/format.h>
#ifdef __linux__
#include <sys/mman.h>
#endif

#include "imulab/core/estimators/complementary.hpp"
#include "imulab/core/estimators/error_state_kf.hpp"
#include "imulab/core/estimators/gyro_integration.hpp"
#include "imulab/core/estimators/kalman1d.hpp"
#include "imulab/core/estimators/madgwick.hpp"
#include "imulab/core/estimators/mahony.hpp"
#include "imulab/core/estimators/offline.hpp"
#include "imulab/core/estimators/quaternion_ekf.hpp"
#include "imulab/core/estimators/thesis_ekf.hpp"

namespace imulab::host {
namespace {

// Parameters that were renamed: the old name is refused with the new one, so a script that still uses
// it learns what to write instead.
constexpr std::array<std::pair<std::string_view, std::string_view>, 1> kRenamedParams{{
    {"acc_saturation", "acc_sat_mps2"},
}};

std::string renamed_hint(std::string_view key) {
  for (const auto& [old_name, new_name] : kRenamedParams)
    if (key == old_name) return fmt::format("; it is now called '{}'", new_name);
  return "";
}

std::string valid_keys(const EstimatorInfo& info) {
  if (info.params.empty()) return "it has no parameters";
  std::string s = "valid: ";
  for (std::size_t i = 0; i < info.params.size(); ++i) s += (i ? ", " : "") + info.params[i].name;
  return s;
}

template <typename S>
ImuSample<S> convert(const ImuSampled& s) {
  if constexpr (std::is_same_v<S, double>) {
    return s;
  } else {
    ImuSample<S> o;
    o.time_s = s.time_s;
    o.acc_sensor_mps2 = s.acc_sensor_mps2.cast<S>();
    o.gyr_sensor_radps = s.gyr_sensor_radps.cast<S>();
    o.temperature_c = static_cast<S>(s.temperature_c);
    o.sequence = s.sequence;
    o.device_time_us = s.device_time_us;
    o.mag_sensor_uT = s.mag_sensor_uT.cast<S>();
    return o;
  }
}

// Storage for the offline smoother's forward pass (one Step per filter step: 105 MB for BROAD's
// 1.2 M samples). Fresh pages each fault once; on this kind of machine (a VM) the faults of 4 KiB pages cost
// more than the fusion, so on Linux the buffer asks for transparent huge pages (2 MiB, one fault per
// 29 000 samples) where the kernel offers them on request ("madvise", Debian's default).
template <typename T>
class PassBuffer {
 public:
  explicit PassBuffer(std::size_t n) : n_(n) {
    constexpr std::size_t kHuge = std::size_t(2) << 20;
    const std::size_t bytes = (n * sizeof(T) + kHuge - 1) / kHuge * kHuge;
    void* p = n ? std::aligned_alloc(kHuge, bytes) : nullptr;
    if (n && !p) throw std::bad_alloc();
#ifdef __linux__
    if (p) (void)madvise(p, bytes, MADV_HUGEPAGE);  // advice only: 4 KiB pages if refused
#endif
    data_ = static_cast<T*>(p);
    std::uninitialized_default_construct_n(data_, n_);
  }
  ~PassBuffer() {
    std::destroy_n(data_, n_);
    std::free(data_);
  }
  PassBuffer(const PassBuffer&) = delete;
  PassBuffer& operator=(const PassBuffer&) = delete;
  std::span<T> span() { return {data_, n_}; }

 private:
  T* data_ = nullptr;
  std::size_t n_ = 0;
};

template <typename S>
Quatd to_double(const Quaternion<S>& q) {
  return {static_cast<double>(q.w), static_cast<double>(q.x), static_cast<double>(q.y),
          static_cast<double>(q.z)};
}

template <typename S>
Quaternion<S> from_double(const Quatd& q) {
  return {static_cast<S>(q.w), static_cast<S>(q.x), static_cast<S>(q.y), static_cast<S>(q.z)};
}

template <typename S>
est::Diagnostics<double> to_double(const est::Diagnostics<S>& d) {
  est::Diagnostics<double> o;
  o.samples = d.samples;
  o.skipped_nonfinite = d.skipped_nonfinite;
  o.skipped_dt = d.skipped_dt;
  o.skipped_range = d.skipped_range;
  o.acc_rejected = d.acc_rejected;
  o.last_status = d.last_status;
  o.acc_norm_rel_error = static_cast<double>(d.acc_norm_rel_error);
  o.innovation = d.innovation.template cast<double>();
  o.gyr_bias_radps = d.gyr_bias_radps.template cast<double>();
  o.rest = d.rest;
  o.mag_disturbed = d.mag_disturbed;
  o.mag_rejected = d.mag_rejected;
  o.mag_norm_uT = static_cast<double>(d.mag_norm_uT);
  o.mag_dip_deg = static_cast<double>(d.mag_dip_deg);
  return o;
}

template <typename E>
class Erased final : public AnyEstimator {
  using S = typename E::ScalarType;

 public:
  std::string_view name() const override { return E::kName; }
  Precision precision() const override {
    return std::is_same_v<S, float> ? Precision::Float : Precision::Double;
  }
  est::UpdateStatus update(const ImuSampled& sample, double dt_s) override {
    return e_.update(convert<S>(sample), static_cast<S>(dt_s));
  }
  Quatd orientation() const override { return to_double(e_.orientation()); }
  est::Diagnostics<double> diagnostics() const override { return to_double(e_.diagnostics()); }
  void reset() override { e_.reset(); }
  void reset(const Quatd& q) override { e_.reset(from_double<S>(q)); }
  void set_param(std::string_view key, double value) override {
    for (const auto& info : E::kParams) {
      if (info.name != key) continue;
      const S v = static_cast<S>(value);
      if (std::isfinite(value) && est::is_flag(info) && v >= info.min && v <= info.max &&
          !est::param_value_valid(info, v))
        throw std::invalid_argument(
            fmt::format("estimator '{}': parameter {} = {} is a flag: 0 (off) or 1 (on), nothing between",
                        E::kName, key, value));
      if (!(std::isfinite(value) && est::param_value_valid(info, v)))
        throw std::invalid_argument(
            fmt::format("estimator '{}': parameter {} = {} is outside the valid range [{}, {}] {}", E::kName,
                        key, value, static_cast<double>(info.min), static_cast<double>(info.max), info.unit));
      typename E::Params p = e_.params();
      p.*(info.field) = v;
      e_.set_params(p);
      return;
    }
    throw std::invalid_argument(fmt::format("estimator '{}': unknown parameter '{}'{} ({})", E::kName, key,
                                            renamed_hint(key), valid_keys(estimator_info(E::kName))));
  }
  est::InputLimits<double> input_limits() const override {
    const auto& l = e_.params().limits;
    return {static_cast<double>(l.max_dt_s), static_cast<double>(l.max_gyr_radps),
            static_cast<double>(l.max_acc_mps2)};
  }
  void set_input_limits(const est::InputLimits<double>& l) override {
    if (!(l.max_dt_s > 0.0 && l.max_gyr_radps > 0.0 && l.max_acc_mps2 > 0.0))
      throw std::invalid_argument(fmt::format(
          "estimator '{}': input limits must be > 0 (max_dt {} s, max_gyr {} rad/s, max_acc {} m/s^2)",
          E::kName, l.max_dt_s, l.max_gyr_radps, l.max_acc_mps2));
    typename E::Params p = e_.params();
    p.limits = {static_cast<S>(l.max_dt_s), static_cast<S>(l.max_gyr_radps), static_cast<S>(l.max_acc_mps2)};
    e_.set_params(p);
  }
  std::vector<ParamValue> params() const override {
    std::vector<ParamValue> out;
    out.reserve(E::kParams.size());
    const typename E::Params p = e_.params();
    for (const auto& info : E::kParams)
      out.push_back({std::string(info.name), static_cast<double>(p.*(info.field))});
    return out;
  }
  std::unique_ptr<AnyEstimator> clone() const override { return std::make_unique<Erased>(*this); }
  bool smoother() const override {
    return requires { typename E::Step; };
  }
  void run(std::span<const ImuSampled> samples, std::span<const double> dt_s,
           std::span<Quatd> q_out) override {
    if (dt_s.size() != samples.size() || q_out.size() != samples.size())
      throw std::invalid_argument("AnyEstimator::run: samples, dt and output differ in length");
    if constexpr (requires { typename E::Step; }) {
      // An offline estimator: the whole log at once (its smooth()), not sample by sample. In double
      // the caller's spans are used as they are (a long log's copies cost more than the fusion).
      if constexpr (std::is_same_v<S, double>) {
        PassBuffer<typename E::Step> scratch(e_.steps_needed(samples, dt_s));
        e_.smooth(samples, dt_s, q_out, scratch.span());
      } else {
        std::vector<ImuSample<S>> in(samples.size());
        std::vector<S> dt(samples.size());
        for (std::size_t i = 0; i < samples.size(); ++i) {
          in[i] = convert<S>(samples[i]);
          dt[i] = static_cast<S>(dt_s[i]);
        }
        std::vector<Quaternion<S>> q(samples.size());
        PassBuffer<typename E::Step> scratch(e_.steps_needed(in, dt));
        e_.smooth(in, dt, q, scratch.span());
        for (std::size_t i = 0; i < samples.size(); ++i) q_out[i] = to_double(q[i]);
      }
      return;
    }
    for (std::size_t i = 0; i < samples.size(); ++i) {
      e_.update(convert<S>(samples[i]), static_cast<S>(dt_s[i]));
      q_out[i] = to_double(e_.orientation());
    }
  }

 private:
  E e_{};
};

struct Entry {
  EstimatorInfo info;
  std::function<std::unique_ptr<AnyEstimator>(Precision)> make;
};

class Registry {
 public:
  // One estimator, given as its Scalar template (both precisions are registered together).
  template <template <typename> class E>
  void add() {
    using D = E<double>;
    static_assert(est::OrientationEstimator<D> && est::OrientationEstimator<E<float>>);
    // Every row of the table names a field (a std::array longer than its initialisers would leave a
    // null member pointer at the end).
    static_assert(
        std::ranges::all_of(D::kParams, [](const auto& p) { return p.field != nullptr && !p.name.empty(); }));
    Entry entry;
    entry.info.name = std::string(D::kName);
    if constexpr (requires { D::kSummary; }) entry.info.summary = std::string(D::kSummary);
    const typename D::Params defaults{};
    for (const auto& p : D::kParams)
      entry.info.params.push_back({std::string(p.name), std::string(p.unit), std::string(p.meaning),
                                   defaults.*(p.field), p.min, p.max, est::is_flag(p)});
    entry.make = [](Precision precision) -> std::unique_ptr<AnyEstimator> {
      if (precision == Precision::Float) return std::make_unique<Erased<E<float>>>();
      return std::make_unique<Erased<D>>();
    };
    entries_.push_back(std::move(entry));
    infos_.push_back(entries_.back().info);
  }
  const std::vector<Entry>& entries() const { return entries_; }
  const std::vector<EstimatorInfo>& infos() const { return infos_; }

 private:
  std::vector<Entry> entries_;
  std::vector<EstimatorInfo> infos_;
};

const Registry& registry() {
  static const Registry r = [] {
    Registry reg;
    reg.add<est::Madgwick>();
    reg.add<est::Mahony>();
    reg.add<est::Complementary>();
    reg.add<est::GyroIntegration>();
    reg.add<est::Kalman1D>();
    reg.add<est::ThesisEkf>();
    reg.add<est::QuaternionEkf>();
    reg.add<est::ErrorStateKf>();
    reg.add<est::OfflineSmoother>();
    // REGISTRY: add estimators here (one line each: reg.add<est::YourFilter>();)
    return reg;
  }();
  return r;
}

const Entry& find_entry(std::string_view name) {
  for (const auto& e : registry().entries())
    if (e.info.name == name) return e;
  std::string known;
  for (const auto& e : registry().entries()) known += (known.empty() ? "" : ", ") + e.info.name;
  throw std::invalid_argument(fmt::format("unknown estimator '{}' (known: {})", name, known));
}

}  // namespace

const std::vector<EstimatorInfo>& list_estimators() { return registry().infos(); }

const EstimatorInfo& estimator_info(std::string_view name) { return find_entry(name).info; }

std::unique_ptr<AnyEstimator> make_estimator(std::string_view name, std::span<const ParamValue> params,
                                             Precision precision) {
  auto e = find_entry(name).make(precision);
  for (const auto& p : params) e->set_param(p.name, p.value);
  return e;
}

ParamValue parse_param_assignment(std::string_view text) {
  const auto eq = text.find('=');
  if (eq == std::string_view::npos || eq == 0)
    throw std::invalid_argument(fmt::format("--param '{}': expected KEY=VALUE, e.g. beta=0.03", text));
  const std::string_view key = text.substr(0, eq);
  const std::string_view value = text.substr(eq + 1);
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), v);
  if (value.empty() || ec != std::errc{} || ptr != value.data() + value.size())
    throw std::invalid_argument(
        fmt::format("--param '{}': value '{}' of '{}' is not a number", text, value, key));
  return {std::string(key), v};
}

std::vector<ParamValue> parse_param_assignments(std::span<const std::string> texts) {
  std::vector<ParamValue> out;
  out.reserve(texts.size());
  for (const auto& t : texts) out.push_back(parse_param_assignment(t));
  return out;
}

}  // namespace imulab::host

// imulab eval --dataset DIR --estimator NAME [--param KEY=VALUE ...] [--json] [--tune KEY=V1,V2,...]
//             [--paired OTHER.json] [--mag]
// — an estimator over every BROAD-layout file of a folder, the benchmark's RMSE per trial and mean
// (Laidig et al., Data 6(7) 2021), and the benchmark's grid search: one parameter set for all trials,
// the one minimising the mean of the chosen metric; against another saved result, the paired
// per-trial differences with a bootstrap interval.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "imulab/analysis/evaluation.hpp"
#include "imulab/analysis/paired.hpp"
#include "imulab/estimators/estimator_registry.hpp"
#include "imulab/io/progress.hpp"
#include "imulab/pipeline/benchmark.hpp"

namespace imulab::app {
namespace {

struct EvalArgs {
  std::string dataset;
  std::string estimator{host::kDefaultEstimator};
  std::vector<std::string> params;
  std::vector<std::string> tune;
  std::string metric = "inclination";
  std::string precision = "double";
  unsigned threads = 2;
  bool json = false;
  bool mag = false;    // 9-D: the estimator gets the magnetometer readings
  std::string paired;  // an earlier `eval --json` result to compare with, trial by trial
};

struct Trial {
  std::string name;  // file stem
  std::shared_ptr<const host::Recording> rec;
};

// One tuning axis: KEY=V1,V2,...
struct Axis {
  std::string key;
  std::vector<double> values;
};

Axis parse_axis(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw std::invalid_argument(fmt::format("--tune '{}': expected KEY=V1,V2,...", text));
  Axis a{text.substr(0, eq), {}};
  std::size_t start = eq + 1;
  while (start <= text.size()) {
    const auto comma = std::min(text.find(',', start), text.size());
    a.values.push_back(host::parse_param_assignment(a.key + "=" + text.substr(start, comma - start)).value);
    start = comma + 1;
  }
  return a;
}

double pick(const host::TrialErrors& e, const std::string& metric) {
  return metric == "heading" ? e.heading_deg : metric == "total" ? e.total_deg : e.inclination_deg;
}

nlohmann::json number(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json errors_json(const host::TrialErrors& e) {
  return {{"inclination_deg", number(e.inclination_deg)},
          {"heading_deg", number(e.heading_deg)},
          {"total_deg", number(e.total_deg)}};
}

// Every (parameter set, trial) pair, spread over `threads` workers; the trials are shared read-only.
std::vector<std::vector<host::TrialErrors>> evaluate_grid(
    const EvalArgs& args, host::Precision precision, const std::vector<std::vector<host::ParamValue>>& sets,
    const std::vector<Trial>& trials) {
  // Build every set once here, so a bad value fails before any thread starts.
  for (const auto& s : sets) (void)host::make_estimator(args.estimator, s, precision);
  const std::size_t jobs = sets.size() * trials.size();
  std::vector<std::vector<host::TrialErrors>> out(sets.size(), std::vector<host::TrialErrors>(trials.size()));
  std::atomic<std::size_t> next{0}, done{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto worker = [&] {
    for (std::size_t j = next++; j < jobs; j = next++) {
      try {
        const std::size_t si = j / trials.size(), ti = j % trials.size();
        const Trial& t = trials[ti];
        auto est = host::make_estimator(args.estimator, sets[si], precision);
        out[si][ti] = host::evaluate_trial(t.rec, *est, args.mag);
      } catch (...) {
        const std::lock_guard lock(failure_mutex);
        if (!failure) failure = std::current_exception();
      }
      ++done;
    }
  };
  const unsigned n_threads = std::max(1U, std::min<unsigned>(args.threads, static_cast<unsigned>(jobs)));
  std::vector<std::thread> pool;
  for (unsigned k = 0; k < n_threads; ++k) pool.emplace_back(worker);
  {
    host::Progress progress(fmt::format("evaluating {} ({} runs)", args.estimator, jobs), jobs);
    while (done.load() < jobs) {
      progress.update(done.load());
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    progress.finish();
  }
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  return out;
}

std::string params_text(const std::vector<host::ParamValue>& p) {
  std::string s;
  for (const auto& v : p) s += fmt::format("{}{}={}", s.empty() ? "" : " ", v.name, v.value);
  return s.empty() ? "(defaults)" : s;
}

// The saved result's per-trial figure `field` (e.g. inclination_deg) of an `imulab eval --json`
// output, and its estimator's name.
struct OtherResult {
  std::string estimator;
  std::map<std::string, double> trials;
};

OtherResult read_other_result(const std::string& path, const std::string& field) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument(fmt::format("--paired {}: cannot open it", path));
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::invalid_argument(fmt::format("--paired {}: not JSON: {}", path, e.what()));
  }
  if (!j.is_object() || !j.contains("trials") || !j["trials"].is_object())
    throw std::invalid_argument(
        fmt::format("--paired {}: no \"trials\" object: expected what `imulab eval --json` prints", path));
  OtherResult r;
  if (j.contains("estimator") && j["estimator"].is_string()) r.estimator = j["estimator"].get<std::string>();
  for (const auto& [name, t] : j["trials"].items()) {
    const bool ok = t.is_object() && t.contains(field) && t[field].is_number();
    if (!ok)
      throw std::invalid_argument(
          fmt::format("--paired {}: trials.{}.{} is {}: expected a number", path, name, field,
                      t.is_object() && t.contains(field) ? t[field].dump() : "missing"));
    r.trials[name] = t[field].get<double>();
  }
  return r;
}

// This run against the saved one on the trials both have (this − other, in the metric's unit).
struct Paired {
  std::vector<std::string> names;
  std::vector<double> mine, other, diff;
  std::vector<std::string> unmatched;  // trials of only one of the two
  host::PairedSummary summary;
};

Paired compare(const std::vector<Trial>& trials, const std::vector<host::TrialErrors>& errors,
               const std::string& metric, const OtherResult& other, const std::string& path) {
  Paired p;
  std::map<std::string, bool> seen;
  for (std::size_t t = 0; t < trials.size(); ++t) {
    const auto it = other.trials.find(trials[t].name);
    if (it == other.trials.end()) {
      p.unmatched.push_back(trials[t].name);
      continue;
    }
    seen[it->first] = true;
    p.names.push_back(trials[t].name);
    p.mine.push_back(pick(errors[t], metric));
    p.other.push_back(it->second);
    p.diff.push_back(p.mine.back() - p.other.back());
  }
  for (const auto& [name, v] : other.trials)
    if (!seen.count(name)) p.unmatched.push_back(name);
  if (p.names.empty())
    throw std::invalid_argument(fmt::format("--paired {}: no trial in common with --dataset", path));
  p.summary = host::paired_summary(p.diff);
  return p;
}

void run_eval(const EvalArgs& args) {
  const host::Precision precision =
      args.precision == "float" ? host::Precision::Float : host::Precision::Double;
  const auto base = host::parse_param_assignments(args.params);
  (void)host::make_estimator(args.estimator, base, precision);  // fail early on a bad name or value
  std::vector<Axis> axes;
  for (const auto& t : args.tune) axes.push_back(parse_axis(t));

  const auto files = host::benchmark_files(args.dataset);
  std::vector<Trial> trials;
  std::vector<std::pair<std::string, std::string>> skipped;  // trial, why its reference cannot score
  {
    host::Progress progress("reading " + args.dataset, files.size());
    for (const auto& f : files) {
      // Only what the metrics need: samples, reference orientation, movement flags.
      Trial t{std::filesystem::path(f).stem().string(), host::load_benchmark_trial(f, args.mag)};
      if (args.mag && !t.rec->has_mag)
        throw std::invalid_argument(fmt::format("--mag: {} has no magnetometer readings (imu_mag)", f));
      if (auto why = host::reference_problem(*t.rec)) {
        fmt::print(stderr, "imulab eval: {}: skipped: {}\n", f, *why);
        skipped.emplace_back(t.name, std::move(*why));
      } else {
        trials.push_back(std::move(t));
      }
      progress.update(trials.size() + skipped.size());
    }
    progress.finish();
  }
  if (trials.empty())
    throw std::invalid_argument(fmt::format(
        "--dataset {}: none of its {} files has a reference that can score an estimate (see above)",
        args.dataset, files.size()));

  // The grid: the cartesian product of the tuning axes on top of the --param values.
  std::vector<std::vector<host::ParamValue>> sets{base};
  for (const auto& a : axes) {
    std::vector<std::vector<host::ParamValue>> next;
    for (const auto& s : sets)
      for (double v : a.values) {
        auto s2 = s;
        s2.push_back({a.key, v});
        next.push_back(std::move(s2));
      }
    sets = std::move(next);
  }
  // Read before the run, so that a bad file fails before minutes of work.
  const std::string field = args.metric + "_deg";
  const std::optional<OtherResult> other =
      args.paired.empty() ? std::nullopt : std::optional(read_other_result(args.paired, field));
  const auto results = evaluate_grid(args, precision, sets, trials);
  std::size_t best = 0;
  std::vector<host::TrialErrors> means;
  means.reserve(results.size());
  for (const auto& r : results) means.push_back(host::mean_errors(r));
  for (std::size_t i = 1; i < means.size(); ++i)
    if (pick(means[i], args.metric) < pick(means[best], args.metric)) best = i;

  // The effective parameter values of the chosen set (defaults included).
  const auto chosen = host::make_estimator(args.estimator, sets[best], precision)->params();
  const std::optional<Paired> paired =
      other ? std::optional(compare(trials, results[best], args.metric, *other, args.paired)) : std::nullopt;
  if (args.json) {
    nlohmann::json j;
    j["estimator"] = args.estimator;
    j["magnetometer"] = args.mag;
    auto& jp = j["params"] = nlohmann::json::object();
    for (const auto& p : chosen) jp[p.name] = p.value;
    auto& jt = j["trials"] = nlohmann::json::object();
    for (std::size_t t = 0; t < trials.size(); ++t) jt[trials[t].name] = errors_json(results[best][t]);
    j["mean"] = errors_json(means[best]);
    auto& js = j["skipped"] = nlohmann::json::object();
    for (const auto& [name, why] : skipped) js[name] = why;
    if (!axes.empty()) {
      j["tune"]["metric"] = args.metric;
      auto& grid = j["tune"]["grid"] = nlohmann::json::array();
      for (std::size_t i = 0; i < sets.size(); ++i) {
        nlohmann::json g{{"params", nlohmann::json::object()}, {"mean", errors_json(means[i])}};
        for (const auto& p : sets[i]) g["params"][p.name] = p.value;
        grid.push_back(g);
      }
    }
    if (paired) {
      const auto& ps = paired->summary;
      auto& jd = j["paired"];
      jd["other"] = args.paired;
      jd["other_estimator"] = other->estimator;
      jd["metric"] = field;
      jd["n"] = ps.n;
      jd["mean_diff"] = ps.mean_diff;
      jd["sd_diff"] = ps.sd_diff;
      jd["ci95"] = {ps.ci95_low, ps.ci95_high};
      jd["better"] = ps.better;
      jd["worse"] = ps.worse;
      auto& jdt = jd["trials"] = nlohmann::json::object();
      for (std::size_t i = 0; i < paired->names.size(); ++i) jdt[paired->names[i]] = paired->diff[i];
      jd["unmatched"] = paired->unmatched;
    }
    fmt::print("{}\n", j.dump(2));
    return;
  }
  if (!axes.empty()) {
    fmt::print("grid search over {} parameter sets, mean {} RMSE (deg):\n", sets.size(), args.metric);
    for (std::size_t i = 0; i < sets.size(); ++i)
      fmt::print("  {:<40} {:9.4f}{}\n", params_text(sets[i]), pick(means[i], args.metric),
                 i == best ? "  <- best" : "");
    fmt::print("\n");
  }
  fmt::print("{} ({}) with {} on {} trials of {}\n", args.estimator, args.mag ? "9-D" : "6-D",
             params_text(chosen), trials.size(), args.dataset);
  fmt::print("  {:<48} {:>12} {:>12} {:>12}\n", "trial", "incl_deg", "head_deg", "total_deg");
  for (std::size_t t = 0; t < trials.size(); ++t) {
    const auto& e = results[best][t];
    fmt::print("  {:<48} {:12.4f} {:12.4f} {:12.4f}\n", trials[t].name, e.inclination_deg, e.heading_deg,
               e.total_deg);
  }
  const auto& m = means[best];
  fmt::print("  {:<48} {:12.4f} {:12.4f} {:12.4f}\n", "mean", m.inclination_deg, m.heading_deg, m.total_deg);
  for (const auto& [name, why] : skipped) fmt::print("  {:<48} skipped: {}\n", name, why);
  if (!paired) return;
  const auto& ps = paired->summary;
  fmt::print("\npaired with {} ({}): {} RMSE (deg), this − other\n", args.paired,
             other->estimator.empty() ? "estimator not stated" : other->estimator, args.metric);
  fmt::print("  {:<48} {:>12} {:>12} {:>12}\n", "trial", "this", "other", "difference");
  for (std::size_t i = 0; i < paired->names.size(); ++i)
    fmt::print("  {:<48} {:12.4f} {:12.4f} {:+12.4f}\n", paired->names[i], paired->mine[i], paired->other[i],
               paired->diff[i]);
  fmt::print(
      "  mean difference {:+.4f} (sd {:.4f}), bootstrap 95 % interval [{:+.4f}, {:+.4f}]; better on "
      "{} of {} trials, worse on {}{}\n",
      ps.mean_diff, ps.sd_diff, ps.ci95_low, ps.ci95_high, ps.better, ps.n, ps.worse,
      ps.ci95_high < 0.0  ? ": better"
      : ps.ci95_low > 0.0 ? ": worse"
                          : ": no difference shown");
  for (const auto& name : paired->unmatched) fmt::print("  {:<48} in only one of the two, left out\n", name);
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  auto* cmd = app.add_subcommand("eval",
                                 "Benchmark an estimator on every BROAD-layout HDF5 file of a folder: "
                                 "inclination, heading and total RMSE (deg) per trial and mean");
  cmd->add_option("--dataset", args->dataset, "Folder of BROAD-layout HDF5 files")->required();
  cmd->add_option("--estimator", args->estimator,
                  fmt::format("Estimator (see `imulab estimators`; default {})", host::kDefaultEstimator));
  cmd->add_option("--param", args->params, "Estimator parameter KEY=VALUE (repeatable)");
  cmd->add_option("--tune", args->tune,
                  "Grid search axis KEY=V1,V2,... (repeatable): one set for all trials, minimising --metric");
  cmd->add_option("--metric", args->metric, "What --tune minimises: mean inclination, heading or total RMSE")
      ->check(CLI::IsMember({"inclination", "heading", "total"}));
  cmd->add_option("--threads", args->threads, "Worker threads (default 2)")->check(CLI::Range(1U, 64U));
  cmd->add_option("--precision", args->precision, "Arithmetic of the estimator: double or float")
      ->check(CLI::IsMember({"double", "float"}));
  cmd->add_flag("--json", args->json, "Print the result as JSON");
  cmd->add_flag("--mag", args->mag,
                "9-D: give the estimator the magnetometer readings (imu_mag); without, it runs on gyro and "
                "accelerometer alone");
  cmd->add_option("--paired", args->paired,
                  "An earlier `eval --json` result (another estimator, other parameters): per-trial "
                  "differences of --metric, their mean and a bootstrap 95 % interval")
      ->check(CLI::ExistingFile);
  cmd->callback([args] { run_eval(*args); });
}

}  // namespace imulab::app

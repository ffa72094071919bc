#include "imulab/io/recording.hpp"

#include <charconv>
#include <cmath>

#include <fmt/format.h>

namespace imulab::host {

std::optional<std::string> Metadata::get(std::string_view key) const {
  for (const auto& [k, v] : entries_) {
    if (k == key) return v;
  }
  return std::nullopt;
}

std::optional<double> Metadata::get_number(std::string_view key) const {
  const auto v = get(key);
  if (!v) return std::nullopt;
  double d = 0.0;
  const char* end = v->data() + v->size();
  const auto [ptr, ec] = std::from_chars(v->data(), end, d);
  if (ec != std::errc{} || ptr != end || !std::isfinite(d)) return std::nullopt;
  return d;
}

void Metadata::set(std::string key, std::string value) {
  for (auto& [k, v] : entries_) {
    if (k == key) {
      v = std::move(value);
      return;
    }
  }
  entries_.emplace_back(std::move(key), std::move(value));
}

namespace {
std::string describe(const InputError::Where& w, const std::string& message) {
  std::string out = w.file.empty() ? std::string("<input>") : w.file;
  if (w.line > 0) out += fmt::format(":{}", w.line);
  if (w.column > 0) out += fmt::format(":{}", w.column);
  out += ": " + message;
  if (!w.field.empty() || !w.value.empty()) {
    out += " (";
    if (!w.field.empty()) out += fmt::format("field '{}'", w.field);
    if (!w.field.empty() && !w.value.empty()) out += ", ";
    if (!w.value.empty())
      out += fmt::format("value '{}'", w.value.size() > 40 ? w.value.substr(0, 40) + "…" : w.value);
    out += ")";
  }
  return out;
}
}  // namespace

InputError::InputError(Where where, const std::string& message)
    : std::runtime_error(describe(where, message)), where_(std::move(where)), message_(message) {}

InputError json_syntax_error(std::string_view text, std::size_t byte, const std::string& file,
                             const char* what) {
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    } else {
      ++col;
    }
  }
  return InputError({file, line, col, "", ""}, fmt::format("not valid JSON ({})", what));
}

}  // namespace imulab::host

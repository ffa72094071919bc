// What every fuzz target checks besides crashes and undefined behaviour: a broken promise prints which
// one and aborts, which libFuzzer reports as a finding with the input that caused it.
#pragma once

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "imulab/io/recording.hpp"

namespace imulab::fuzz {

inline void check(bool ok, const char* promise) {
  if (ok) return;
  std::fprintf(stderr, "fuzz: broken promise: %s\n", promise);
  std::abort();
}

inline std::size_t lines_of(std::string_view text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1;
}

// A refused input is an InputError that names the input and, where it gives one, a line of it.
inline void check_located(const host::InputError& e, std::string_view name, std::string_view text) {
  check(e.where().file == name, "an InputError names the file");
  check(std::string_view(e.what()).find(name) != std::string_view::npos, "the message names the file");
  check(!e.message().empty(), "an InputError says what is wrong");
  check(e.where().line <= lines_of(text), "an InputError's line is a line of the input");
}

}  // namespace imulab::fuzz

// A device link's raw console (imulab/pipeline/source.hpp's LinkConsole): a bounded ring of what the
// link's bytes became — a sketch's lines, binary frames summarised, dropped bytes — and what was sent,
// kept only while someone looks; and the console's binary commands by name.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <string_view>

#include "imulab/core/protocol.hpp"
#include "imulab/pipeline/source.hpp"

namespace imulab::host {

class ConsoleRing {
 public:
  // How long a look keeps the ring on: a page polls several times a second.
  static constexpr std::chrono::seconds kHold{5};

  // True while a look was made within kHold (checked once per read: no entry is made otherwise).
  bool on(std::chrono::steady_clock::time_point now) const { return now < until_; }
  // Adds an entry (its text escaped and cut to kMaxConsoleText), dropping the oldest beyond
  // kMaxConsoleEntries; returns it.
  ConsoleEntry add(ConsoleEntry::Kind kind, std::string_view text, double time_s);
  // The entries after `after`, and keeps the ring on for kHold from `now`.
  ConsoleView after(std::uint64_t after, std::chrono::steady_clock::time_point now);
  // Keeps the ring on for kHold from `now`.
  void hold(std::chrono::steady_clock::time_point now) { until_ = now + kHold; }

 private:
  std::deque<ConsoleEntry> entries_;
  std::uint64_t last_ = 0;
  std::chrono::steady_clock::time_point until_{};
};

// A console line as a binary board's command: start, stop, info, rate HZ (1–65535), ranges G DPS
// (2/4/8/16, 250/500/1000/2000), dlpf N (0–6); case and extra spaces do not matter. nullopt, with
// what is accepted in `why`, for anything else.
std::optional<protocol::Command> console_command(std::string_view line, std::string& why);
// A command as the console shows it ("rate 200").
std::string command_text(const protocol::Command& c);
// One decoded frame in a line: its type, sequence and content (raw words, device info, status, ack).
std::string describe_message(const protocol::Message& m);

}  // namespace imulab::host

// The serial link's raw console: command names, the ring's accounting, and a console on the simulated
// board's pty answered by the board while another thread reads the samples.
#include <gtest/gtest.h>

#include <atomic>
#include <regex>
#include <thread>

#include "flat_board.hpp"
#include "imulab/live/link_console.hpp"
#include "imulab/live/serial_source.hpp"
#include "imulab/sim/pty_board.hpp"

namespace imulab::host {
namespace {

TEST(ConsoleCommand, NamesTheProtocolsCommandsAndSaysWhatItTakes) {
  std::string why;
  auto c = console_command("  Rate   250 ", why);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->opcode, protocol::Opcode::SetRate);
  EXPECT_EQ(c->rate_hz, 250);
  c = console_command("ranges 8 1000", why);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->accel_range, mpu6050::AccelRange::G8);
  EXPECT_EQ(c->gyro_range, mpu6050::GyroRange::Dps1000);
  EXPECT_EQ(command_text(*c), "ranges 8 1000");
  c = console_command("dlpf 6", why);
  ASSERT_TRUE(c) << why;
  EXPECT_EQ(c->dlpf_cfg, 6);
  for (const char* ok : {"start", "stop", "INFO"}) EXPECT_TRUE(console_command(ok, why)) << ok << ": " << why;
  // Refused, each saying what is wrong.
  const std::pair<const char*, const char*> bad[] = {
      {"rate 0", "1-65535"},
      {"rate 65536", "1-65535"},
      {"rate 2.5", "whole number"},
      {"ranges 3 250", "2, 4, 8 or 16"},
      {"ranges 2", "takes 2 arguments"},
      {"dlpf 7", "0-6"},
      {"start now", "takes 0 arguments"},
      {"reboot", "'reboot' is not a command"},
      {"", "an empty line"},
  };
  for (const auto& [line, says] : bad) {
    EXPECT_FALSE(console_command(line, why)) << line;
    EXPECT_NE(why.find(says), std::string::npos) << line << ": " << why;
  }
}

TEST(ConsoleRing, KeepsTheNewestCountsWhatWasMissedAndEscapesBytes) {
  ConsoleRing r;
  const auto now = std::chrono::steady_clock::now();
  EXPECT_FALSE(r.on(now));  // nobody looked yet
  for (std::size_t i = 0; i < kMaxConsoleEntries + 50; ++i) r.add(ConsoleEntry::Kind::Line, "x", double(i));
  ConsoleView v = r.after(0, now);
  EXPECT_TRUE(r.on(now + std::chrono::seconds(1)));
  EXPECT_FALSE(r.on(now + ConsoleRing::kHold));
  ASSERT_EQ(v.entries.size(), kMaxConsoleEntries);
  EXPECT_EQ(v.missed, 50U);  // entries 1..50 went before this look
  EXPECT_EQ(v.entries.front().index, 51U);
  EXPECT_EQ(v.next, kMaxConsoleEntries + 50);
  v = r.after(v.next, now);
  EXPECT_TRUE(v.entries.empty());
  EXPECT_EQ(v.missed, 0U);
  // A sketch's bytes as they came, but text: a tab and a stray byte as \xNN; cut at kMaxConsoleText.
  const ConsoleEntry e =
      r.add(ConsoleEntry::Kind::Line, std::string("a/g:\t1\xff") + std::string(300, 'y'), 0.0);
  EXPECT_EQ(e.text.substr(0, 15), "a/g:\\x091\\xffyy");
  EXPECT_EQ(e.text.size(), kMaxConsoleText);
}

TEST(SerialSource, ConsoleSendsACommandTheBoardAnswersWhileSamplesAreRead) {
  sim::PtyBoardOptions o = test::flat_board(20.0, 200.0);
  sim::PtyBoard board(o);
  std::atomic<bool> stop{false};
  std::thread t([&] { board.run(stop); });
  {
    LiveOptions lo;
    lo.port = board.path();
    SerialSource src(lo);
    ASSERT_NE(src.console(), nullptr);
    std::atomic<bool> reading{true};
    std::thread reader([&] {
      std::vector<SourceSample> got;
      while (reading) src.read(got, std::chrono::milliseconds(50)), got.clear();
    });
    // Until the link has told binary from text.
    std::uint64_t next = 0;
    for (int i = 0; i < 100 && src.console()->console_after(0).mode == "detecting"; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_EQ(src.console()->console_after(0).mode, "binary");
    EXPECT_THROW(src.console()->send_line("rate fast"), std::invalid_argument);
    const ConsoleEntry sent = src.console()->send_line("rate 100");
    EXPECT_EQ(sent.kind, ConsoleEntry::Kind::Sent);
    EXPECT_EQ(sent.text, "rate 100");
    // The board acknowledges and tells its new rate; the frames in between are summarised.
    std::string seen;
    for (int i = 0; i < 100 && seen.find("100.000 Hz") == std::string::npos; ++i) {
      const ConsoleView v = src.console()->console_after(next);
      next = v.next;
      for (const auto& e : v.entries) seen += e.text + "\n";
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_TRUE(std::regex_search(seen, std::regex(R"(ack of command #\d+ \(rate\): ok)")))
        << seen.substr(0, 2000);
    EXPECT_TRUE(std::regex_search(seen, std::regex(R"(info #\d+: firmware .*, 100\.000 Hz)")))
        << seen.substr(0, 2000);
    EXPECT_TRUE(std::regex_search(seen, std::regex(R"(raw #\d+ t \d+ µs  acc -?\d+ -?\d+ -?\d+)")));
    reading = false;
    reader.join();
    EXPECT_EQ(src.nominal_rate_hz().value_or(0.0), 100.0);
  }
  stop = true;
  t.join();
}

}  // namespace
}  // namespace imulab::host

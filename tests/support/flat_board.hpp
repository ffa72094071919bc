// Test helper: the simulated board of the serial-road tests, lying flat and still (static-tilt) with
// the ideal chip, behind a pseudo-terminal.
#pragma once

#include "imulab/sim/pty_board.hpp"

namespace imulab::test {

inline host::sim::PtyBoardOptions flat_board(double duration_s, double rate_hz) {
  host::sim::PtyBoardOptions o;
  host::sim::ScenarioOptions so;
  so.duration_s = duration_s;
  o.scenario = host::sim::builtin_scenario("static-tilt", so);
  o.model = host::sim::named_model("ideal");
  o.config.rate_hz = rate_hz;
  return o;
}

}  // namespace imulab::test

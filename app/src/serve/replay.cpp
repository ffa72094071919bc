// Replay control: pause, resume, speed and position of a source that plays back, through its
// PlaybackControl.
#include <limits>
#include <optional>

#include <fmt/format.h>

#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

void add_replay_routes(Http& http, Dashboard& d) {
  http.post("/api/replay", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"paused", "speed", "position_s"});
    std::optional<bool> paused;
    std::optional<double> speed;
    std::optional<double> position;
    if (j.contains("paused")) paused = bool_field(j, "paused");
    if (j.contains("speed")) speed = number_field(j, "speed", 0.01, 1000.0);
    if (j.contains("position_s"))
      position = number_field(j, "position_s", 0.0, std::numeric_limits<double>::max());
    bool plays_back = false;
    d.pipeline.with_source([&](host::Source& s) {
      auto* p = s.playback();
      if (!p) return;
      plays_back = true;
      // Every field checked before any is applied: a refused request changes nothing.
      if (position && *position > p->duration_s())
        throw HttpError(
            400, fmt::format("field 'position_s' = {} is outside [0, {}] (s, the recording's duration)",
                             *position, p->duration_s()));
      if (paused) p->set_paused(*paused);
      if (speed) p->set_speed(*speed);
      if (position) p->set_position_s(*position);
    });
    if (!plays_back) throw HttpError(409, "the source is not a replay");
    return d.status();
  });
}

}  // namespace imulab::app::serve

// Replay control: pause, resume and speed of a source that plays back, through its PlaybackControl.
#include <optional>

#include "serve.hpp"

// Last: it pulls in <resolv.h>, whose macros clash with Eigen's parameter names.
#include <httplib.h>

namespace imulab::app::serve {

void add_replay_routes(Http& http, Dashboard& d) {
  http.post("/api/replay", [&d](const httplib::Request& req, auto&) {
    const json j = body_object(req);
    only_keys(j, {"paused", "speed"});
    std::optional<bool> paused;
    std::optional<double> speed;
    if (j.contains("paused")) paused = bool_field(j, "paused");
    if (j.contains("speed")) speed = number_field(j, "speed", 0.01, 1000.0);
    bool plays_back = false;
    d.pipeline.with_source([&](host::Source& s) {
      if (auto* p = s.playback()) {
        plays_back = true;
        if (paused) p->set_paused(*paused);
        if (speed) p->set_speed(*speed);
      }
    });
    if (!plays_back) throw HttpError(409, "the source is not a replay");
    return d.status();
  });
}

}  // namespace imulab::app::serve

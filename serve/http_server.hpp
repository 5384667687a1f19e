#pragma once
// `calbench serve`'s HTTP side: the page and its assets, the JSON API the page
// calls, the event stream (Server-Sent Events), reports and downloads from the
// sessions folder, served by the event loop of event_loop_server.hpp. Every
// request passes security.hpp's checks first; every response carries the CSP
// and no-sniff headers.
//
//   GET  /                            the station page (Start, Live, Sessions, Nodes)
//   GET  /app.js, /app.css            its script and style
//   GET  /api/state                   the station: running, session, asking, bench
//   GET  /api/procedures              the built-in procedures
//   GET  /api/files                   the bench and procedure files a run may name (--bench, --benches)
//   GET  /api/plan?procedure=&nodes=  `run --plan`'s estimate
//   GET  /api/events                  the run's events (SSE; Last-Event-ID resumes; ?probe: 204 or why not)
//   GET  /api/sessions                the sessions folder: running, finished, interrupted
//   GET  /api/sessions/NAME/files     what a session holds to download
//   GET  /sessions/NAME/report        its HTML report
//   GET  /sessions/NAME/files/PATH    one of its files, as a download
//   GET  /sessions/NAME/export/SERIAL?format=json|yaml|csv|c-header|kalibr|openvins|px4|ardupilot|imu-tk|ros
//        [&part=acc|gyro|notes (imu-tk)][&imu_index=N][&clamp=1]   a node's calibration; a tool's form is
//        projected with the session's captures (422 and why when the tool cannot take it)
//   GET  /api/nodes?serial=S          a node's history from the store
//   GET  /api/nodes/SERIAL/export?format=json|yaml|csv|c-header   its current calibration
//   POST /api/start  {procedure, nodes, seed, operator}
//   POST /api/answer {step, answer: "done" | "abort"}
//   POST /api/stop                    ends the step under way; the session resumes
//   POST /api/resume {session}
#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include "core/error.hpp"
#include "serve/event_hub.hpp"
#include "serve/event_loop_server.hpp"
#include "serve/security.hpp"
#include "serve/station.hpp"

namespace calbench::serve {

struct ServeOptions {
  BindAddress bind;
  // Required for a non-loopback bind: then every request must carry it. On
  // loopback without one, a random token still guards every POST.
  std::optional<std::string> token;
  StationOptions station;
  HttpLimits limits;
  std::optional<std::string> validate() const;
};

class HttpServer {
 public:
  static Expected<std::unique_ptr<HttpServer>> create(const ServeOptions& options);
  ~HttpServer();
  // Binds (port 0: a free one); the port bound.
  Expected<int> bind();
  // Serves until stop(); returns when it has stopped. Destroy the server after.
  void serve();
  // Stops the run under way (the table stopped), then the server.
  void stop();
  int port() const { return port_; }
  std::string address() const;  // http://host:port/ (with ?token= when one is required)
  Station& station() { return *station_; }
  EventHub& hub() { return hub_; }
  HttpCounters counters() const;

 private:
  HttpServer() = default;
  struct Routes;
  ServeOptions options_;
  std::string page_token_;
  EventHub hub_;
  std::unique_ptr<Station> station_;
  std::unique_ptr<Routes> routes_;
  int port_ = 0;
};

}  // namespace calbench::serve

#pragma once
// The station's HTTP server: libmicrohttpd in its epoll mode, driven by one
// loop thread, so that no client holds anything another client needs.
//
//   - an idle connection or a slow sender costs a socket and a small buffer,
//     never a thread; its request headers must be complete within
//     `header_timeout_s` of its connection (or of its last answer), its body
//     within `body_timeout_s` of its headers, else the connection is cut;
//   - an event stream (Server-Sent Events from the hub) is suspended while
//     there is nothing to send and woken when something is published; it is
//     counted per peer address and in all, and one beyond either limit is
//     answered 503 with a Retry-After;
//   - connections are capped per peer address and in all;
//   - a request whose answer may take time (a report, the store, a start that
//     opens the bench) is answered on one of a few workers while its
//     connection is suspended; the loop itself only parses, admits and
//     answers what is at hand (the page, /api/state).
//
// Why not cpp-httplib: it gives every connection a thread of a fixed pool for
// as long as it is open, so 32 open streams or slow senders took every thread.
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/error.hpp"
#include "serve/event_hub.hpp"

namespace calbench::serve {

struct HttpLimits {
  int max_connections = 4000;           // in all (the open-file limit is raised to fit)
  int max_connections_per_peer = 1500;  // one address: beyond it a new connection is closed at once
  int max_streams = 256;                // open event streams in all
  int max_streams_per_peer = 128;       // and from one address
  double header_timeout_s = 10;         // a request's headers, from its connection or the last answer
  double body_timeout_s = 10;           // its body, from its headers
  double idle_timeout_s = 60;           // a connection nothing moves on (a client that stops reading)
  double stream_idle_s = 10;            // an event stream with nothing to say sends a comment this often
  int retry_after_s = 5;                // what a refused stream is told
  int workers = 4;                      // threads for the answers that take time
  int max_queued = 256;                 // answers waiting for a worker; beyond it 503
  std::size_t max_body_bytes = 64 * 1024;
  std::optional<std::string> validate() const;
};

struct HttpRequest {
  std::string method, path, peer;              // path decoded; peer the client's address
  std::map<std::string, std::string> headers;  // names in lower case
  std::map<std::string, std::string> query, cookies;
  std::string body;
  std::string header(const std::string& lower_case_name) const;
  bool has(const std::string& param) const { return query.count(param) > 0; }
  std::string param(const std::string& name) const;
};

struct HttpReply {
  int status = 200;
  std::string type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

HttpReply json_reply(int status, const std::string& json_text);
HttpReply error_reply(int status, const std::string& message);

// Where a request is answered.
enum class Answering {
  on_the_loop,  // at once: it must not wait for anything (a lock held long, a file, a device)
  by_a_worker,  // may take time
  as_a_stream,  // the hub's events, for as long as the client stays
};

struct HttpRoutes {
  // Runs first, on the loop: a reply refuses the request; `extra` headers go on its answer.
  std::function<std::optional<HttpReply>(const HttpRequest&, std::vector<std::pair<std::string, std::string>>& extra)>
      admit;
  std::function<Answering(const HttpRequest&)> answering;
  std::function<HttpReply(const HttpRequest&)> answer;
  std::vector<std::pair<std::string, std::string>> headers;  // on every answer
};

// What the server is doing now, for the benchmark and /api/state.
struct HttpCounters {
  int connections = 0, streams = 0, queued = 0, cut_slow = 0, refused_streams = 0;
};

class EventLoopServer {
 public:
  EventLoopServer(HttpLimits limits, HttpRoutes routes, EventHub& hub);
  ~EventLoopServer();
  EventLoopServer(const EventLoopServer&) = delete;
  EventLoopServer& operator=(const EventLoopServer&) = delete;

  // Listens on host:port (port 0: a free one); the port.
  Expected<int> listen(const std::string& host, int port);
  // Serves until stop(); returns when it has stopped.
  void serve();
  // Ends serve(): the workers finish what they hold, every connection is closed.
  void stop();
  HttpCounters counters() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace calbench::serve

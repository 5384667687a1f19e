#include "serve/event_loop_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <fmt/format.h>
#include <microhttpd.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/resource.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>

namespace calbench::serve {

namespace {

// Client sockets are moved to file numbers from here up, so that the bench's
// own (libmodbus waits on its sockets with select(), which cannot see a
// number past FD_SETSIZE, 1024) stay below it however many clients connect.
constexpr int kFirstClientFd = FD_SETSIZE;
// Without room up there, a client may take a low number only below this.
constexpr int kLowClientFdCeiling = FD_SETSIZE - 128;

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string peer_of(MHD_Connection* c) {
  const auto* info = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CLIENT_ADDRESS);
  if (!info || !info->client_addr) return "";
  char text[INET6_ADDRSTRLEN] = {};
  const sockaddr* a = info->client_addr;
  if (a->sa_family == AF_INET)
    inet_ntop(AF_INET, &reinterpret_cast<const sockaddr_in*>(a)->sin_addr, text, sizeof text);
  else if (a->sa_family == AF_INET6)
    inet_ntop(AF_INET6, &reinterpret_cast<const sockaddr_in6*>(a)->sin6_addr, text, sizeof text);
  return text;
}

}  // namespace

std::optional<std::string> HttpLimits::validate() const {
  if (max_connections < 16) return "at least 16 connections in all";
  if (max_connections_per_peer < 4) return "at least 4 connections per peer";
  if (max_streams < 1 || max_streams_per_peer < 1) return "at least one event stream";
  if (!(header_timeout_s > 0) || !(body_timeout_s > 0) || !(idle_timeout_s >= 1))
    return "the timeouts must be positive (the idle one at least 1 s)";
  if (workers < 1 || workers > 64) return "1-64 workers";
  return std::nullopt;
}

std::string HttpRequest::header(const std::string& name) const {
  auto it = headers.find(name);
  return it == headers.end() ? "" : it->second;
}

std::string HttpRequest::param(const std::string& name) const {
  auto it = query.find(name);
  return it == query.end() ? "" : it->second;
}

HttpReply json_reply(int status, const std::string& json_text) {
  return HttpReply{status, "application/json", json_text, {}};
}

HttpReply error_reply(int status, const std::string& message) {
  return json_reply(status, nlohmann::json{{"error", message}}.dump());
}

// A connection as the loop sees it, for the deadlines libmicrohttpd does not keep.
struct Connection {
  enum class Phase { awaiting_request, receiving, answering } phase = Phase::awaiting_request;
  double since = 0;  // when the phase began
  int fd = -1;
  bool cut = false;
};

struct Request {
  HttpRequest http;
  Connection* connection = nullptr;
  bool too_large = false, dispatched = false;
  std::vector<std::pair<std::string, std::string>> extra;  // the admission's headers (a cookie), for the answer
  std::optional<HttpReply> reply;                          // from a worker
};

struct Stream {
  EventLoopServer::Impl* server = nullptr;
  MHD_Connection* connection = nullptr;
  std::string peer;
  std::uint64_t cursor = 0;
  std::string pending;
  std::size_t sent = 0;  // of pending
  int fd = -1;
  bool first = true, waiting = false, gone = false;
  double last_write = 0;
};

struct EventLoopServer::Impl {
  HttpLimits limits;
  HttpRoutes routes;
  EventHub& hub;
  MHD_Daemon* daemon = nullptr;
  int listen_fd = -1, wake_fd = -1;
  std::atomic<bool> stopping{false}, published{false};

  // The loop's own (touched on the loop thread only).
  std::set<Connection*> connections;
  std::set<Stream*> streams;
  std::map<std::string, int> streams_of_peer;
  std::atomic<int> cut_slow{0}, refused_streams{0};
  double last_sweep = 0;

  // Shared with the workers.
  std::mutex m;
  std::condition_variable work_cv;
  std::deque<std::pair<Request*, MHD_Connection*>> jobs;
  std::vector<MHD_Connection*> answered;  // to resume on the loop
  std::vector<std::thread> workers;
  std::atomic<int> queued{0}, open_connections{0}, open_streams{0};

  Impl(HttpLimits l, HttpRoutes r, EventHub& h) : limits(std::move(l)), routes(std::move(r)), hub(h) {}

  void wake() {
    const std::uint64_t one = 1;
    if (wake_fd >= 0) (void)!::write(wake_fd, &one, sizeof one);
  }

  // Sends `r` with every answer's headers — the defaults unless the reply sets
  // its own (a report's CSP), the reply's, the admission's — and its type.
  MHD_Result send(MHD_Connection* c, MHD_Response* r, int status, const HttpReply& reply,
                  const std::vector<std::pair<std::string, std::string>>& extra) {
    if (!r) return MHD_NO;
    for (const auto& header : routes.headers)
      if (std::none_of(reply.headers.begin(), reply.headers.end(),
                       [&](const auto& h) { return h.first == header.first; }))
        MHD_add_response_header(r, header.first.c_str(), header.second.c_str());
    for (const auto& [k, v] : reply.headers) MHD_add_response_header(r, k.c_str(), v.c_str());
    for (const auto& [k, v] : extra) MHD_add_response_header(r, k.c_str(), v.c_str());
    if (!reply.type.empty()) MHD_add_response_header(r, MHD_HTTP_HEADER_CONTENT_TYPE, reply.type.c_str());
    const auto ok = MHD_queue_response(c, static_cast<unsigned>(status), r);
    MHD_destroy_response(r);
    return ok;
  }

  MHD_Result queue(MHD_Connection* c, const HttpReply& reply,
                   const std::vector<std::pair<std::string, std::string>>& extra) {
    return send(
        c,
        MHD_create_response_from_buffer(reply.body.size(), const_cast<char*>(reply.body.data()), MHD_RESPMEM_MUST_COPY),
        reply.status, reply, extra);
  }

  static MHD_Result collect(void* cls, MHD_ValueKind, const char* key, const char* value) {
    auto* map = static_cast<std::map<std::string, std::string>*>(cls);
    if (key) (*map)[lower(key)] = value ? value : "";
    return MHD_YES;
  }
  static MHD_Result collect_as_is(void* cls, MHD_ValueKind, const char* key, const char* value) {
    auto* map = static_cast<std::map<std::string, std::string>*>(cls);
    if (key) map->emplace(key, value ? value : "");
    return MHD_YES;
  }

  MHD_Result on_request(MHD_Connection* c, const char* url, const char* method, const char* upload,
                        std::size_t* upload_size, void** context) {
    auto* req = static_cast<Request*>(*context);
    if (!req) {
      req = new Request();
      req->http.method = method;
      req->http.path = url;
      req->http.peer = peer_of(c);
      const auto* info = MHD_get_connection_info(c, MHD_CONNECTION_INFO_SOCKET_CONTEXT);
      req->connection = info ? static_cast<Connection*>(info->socket_context) : nullptr;
      if (req->connection) {
        req->connection->phase = Connection::Phase::receiving;
        req->connection->since = now_s();
      }
      *context = req;
      return MHD_YES;  // the headers are in; the body (if any) follows
    }
    if (*upload_size > 0) {
      if (req->http.body.size() + *upload_size > limits.max_body_bytes)
        req->too_large = true;
      else
        req->http.body.append(upload, *upload_size);
      *upload_size = 0;
      return MHD_YES;
    }
    if (req->reply) return queue(c, *req->reply, req->extra);  // a worker's answer, resumed
    if (req->dispatched) return MHD_YES;
    if (req->connection) req->connection->phase = Connection::Phase::answering;
    MHD_get_connection_values(c, MHD_HEADER_KIND, collect, &req->http.headers);
    MHD_get_connection_values(c, MHD_GET_ARGUMENT_KIND, collect_as_is, &req->http.query);
    MHD_get_connection_values(c, MHD_COOKIE_KIND, collect_as_is, &req->http.cookies);
    if (req->too_large)
      return queue(c, error_reply(413, fmt::format("the request body is over {} bytes", limits.max_body_bytes)), {});
    std::vector<std::pair<std::string, std::string>> extra;
    if (routes.admit)
      if (auto refused = routes.admit(req->http, extra)) return queue(c, *refused, {});
    try {
      switch (routes.answering(req->http)) {
        case Answering::on_the_loop:
          return queue(c, routes.answer(req->http), extra);
        case Answering::as_a_stream:
          return open_stream(c, req->http, extra);
        case Answering::by_a_worker:
          break;
      }
    } catch (const std::exception& e) {
      spdlog::error("serve: internal error: {}", e.what());
      return queue(c, error_reply(500, fmt::format("internal error: {}", e.what())), {});
    }
    if (queued >= limits.max_queued) {
      auto busy = error_reply(503, "the station is busy; try again in a second");
      busy.headers.push_back({"Retry-After", "1"});
      return queue(c, busy, {});
    }
    req->dispatched = true;
    req->extra = std::move(extra);
    MHD_suspend_connection(c);
    {
      std::lock_guard lock(m);
      ++queued;
      jobs.emplace_back(req, c);
    }
    work_cv.notify_one();
    return MHD_YES;
  }

  void work() {
    while (true) {
      std::pair<Request*, MHD_Connection*> job;
      {
        std::unique_lock lock(m);
        work_cv.wait(lock, [&] { return stopping || !jobs.empty(); });
        if (jobs.empty()) return;
        job = jobs.front();
        jobs.pop_front();
      }
      HttpReply reply;
      try {
        reply = routes.answer(job.first->http);
      } catch (const std::exception& e) {
        spdlog::error("serve: internal error: {}", e.what());
        reply = error_reply(500, fmt::format("internal error: {}", e.what()));
      }
      {
        std::lock_guard lock(m);
        job.first->reply = std::move(reply);
        answered.push_back(job.second);
        --queued;
      }
      wake();
    }
  }

  MHD_Result open_stream(MHD_Connection* c, const HttpRequest& http,
                         const std::vector<std::pair<std::string, std::string>>& extra) {
    const int of_peer = streams_of_peer[http.peer];
    if (static_cast<int>(streams.size()) >= limits.max_streams || of_peer >= limits.max_streams_per_peer) {
      ++refused_streams;
      const bool all = static_cast<int>(streams.size()) >= limits.max_streams;
      auto refused = error_reply(
          503, all ? fmt::format("the station serves {} event streams, the most it allows; live updates come back "
                                 "when one closes (retrying in {} s)",
                                 limits.max_streams, limits.retry_after_s)
                   : fmt::format("this address has {} event streams open, the most one address may; close a tab "
                                 "(retrying in {} s)",
                                 limits.max_streams_per_peer, limits.retry_after_s));
      refused.headers.push_back({"Retry-After", std::to_string(limits.retry_after_s)});
      return queue(c, refused, extra);
    }
    if (http.has("probe")) return queue(c, HttpReply{204, "", "", {}}, extra);  // there is room: nothing opened
    auto* s = new Stream();
    s->server = this;
    s->connection = c;
    s->peer = http.peer;
    try {
      const auto last = http.header("last-event-id");
      if (!last.empty()) s->cursor = std::stoull(last);
    } catch (const std::exception&) {
    }
    s->last_write = now_s();
    if (const auto* info = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD)) s->fd = info->connect_fd;
    auto* r = MHD_create_response_from_callback(MHD_SIZE_UNKNOWN, 16 * 1024, &Impl::read_stream, s, &Impl::free_stream);
    if (!r) {
      delete s;
      return MHD_NO;
    }
    streams.insert(s);
    ++streams_of_peer[s->peer];
    ++open_streams;
    return send(c, r, MHD_HTTP_OK, HttpReply{MHD_HTTP_OK, "text/event-stream", "", {}}, extra);
  }

  static ssize_t read_stream(void* cls, std::uint64_t, char* buf, std::size_t max) {
    auto* s = static_cast<Stream*>(cls);
    auto& self = *s->server;
    if (s->sent >= s->pending.size()) {
      s->pending.clear();
      s->sent = 0;
      if (s->gone || self.hub.closed() || self.stopping) return MHD_CONTENT_READER_END_OF_STREAM;
      if (s->first) s->pending = "retry: 1000\n\n";  // a dropped connection comes back within a second
      s->first = false;
      for (const auto& e : self.hub.after(s->cursor, 0)) {
        s->pending += fmt::format("id: {}\ndata: {}\n\n", e.id, e.data);
        s->cursor = std::max(s->cursor, e.id);
      }
      if (s->pending.empty()) {
        if (now_s() - s->last_write < self.limits.stream_idle_s) {
          s->waiting = true;  // woken by the next event, or to say it is idle
          MHD_suspend_connection(s->connection);
          return 0;
        }
        s->pending = ": idle\n\n";  // finds a client that has gone
      }
    }
    const std::size_t n = std::min(max, s->pending.size() - s->sent);
    std::memcpy(buf, s->pending.data() + s->sent, n);
    s->sent += n;
    s->last_write = now_s();
    return static_cast<ssize_t>(n);
  }

  static void free_stream(void* cls) {
    auto* s = static_cast<Stream*>(cls);
    auto& self = *s->server;
    self.streams.erase(s);
    if (--self.streams_of_peer[s->peer] <= 0) self.streams_of_peer.erase(s->peer);
    --self.open_streams;
    delete s;
  }

  void resume_streams(bool all_waiting) {
    const double now = now_s();
    for (auto* s : streams)
      if (s->waiting && (all_waiting || now - s->last_write >= limits.stream_idle_s)) {
        s->waiting = false;
        MHD_resume_connection(s->connection);
      }
  }

  // The deadlines: a connection whose request has not arrived, or whose body
  // has not, in time is cut (shut down; libmicrohttpd then closes it).
  void sweep() {
    const double now = now_s();
    for (auto* c : connections) {
      if (c->cut || c->fd < 0) continue;
      const bool late = (c->phase == Connection::Phase::awaiting_request && now - c->since > limits.header_timeout_s) ||
                        (c->phase == Connection::Phase::receiving && now - c->since > limits.body_timeout_s);
      if (late) {
        c->cut = true;
        ++cut_slow;
        ::shutdown(c->fd, SHUT_RDWR);
      }
    }
  }

  // Takes what the listening socket holds, each moved above the bench's file
  // numbers, and hands it to libmicrohttpd (which applies its connection limits).
  void accept_clients() {
    for (int i = 0; i < 256; ++i) {
      sockaddr_storage addr{};
      socklen_t len = sizeof addr;
      int fd = ::accept4(listen_fd, reinterpret_cast<sockaddr*>(&addr), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) return;
      if (fd < kFirstClientFd) {
        const int high = ::fcntl(fd, F_DUPFD_CLOEXEC, kFirstClientFd);
        if (high >= 0) {
          ::close(fd);
          fd = high;
        } else if (fd >= kLowClientFdCeiling) {
          ::close(fd);  // the low numbers are the bench's
          continue;
        }
      }
      MHD_add_connection(daemon, fd, reinterpret_cast<sockaddr*>(&addr), len);  // closes it when refused
    }
  }

  void loop() {
    const auto* info = MHD_get_daemon_info(daemon, MHD_DAEMON_INFO_EPOLL_FD);
    const int epoll_fd = info ? info->epoll_fd : -1;
    while (!stopping) {
      MHD_UNSIGNED_LONG_LONG mhd_ms = 0;
      int wait_ms = 250;  // the sweep's period
      if (MHD_get_timeout(daemon, &mhd_ms) == MHD_YES)
        wait_ms = static_cast<int>(std::min<MHD_UNSIGNED_LONG_LONG>(mhd_ms, 250));
      // libmicrohttpd does not watch a suspended connection: the loop watches the
      // waiting streams for a client that has gone (a closed tab), so they end at once.
      std::vector<pollfd> fds = {{epoll_fd, POLLIN, 0}, {wake_fd, POLLIN, 0}, {listen_fd, POLLIN, 0}};
      std::vector<Stream*> watched;
      for (auto* s : streams)
        if (s->waiting && s->fd >= 0) {
          fds.push_back({s->fd, POLLRDHUP, 0});
          watched.push_back(s);
        }
      ::poll(fds.data(), fds.size(), wait_ms);
      if (fds[1].revents & POLLIN) {
        std::uint64_t n = 0;
        (void)!::read(wake_fd, &n, sizeof n);
      }
      if (fds[2].revents & POLLIN) accept_clients();
      for (std::size_t i = 0; i < watched.size(); ++i)
        if (fds[i + 3].revents & (POLLRDHUP | POLLHUP | POLLERR)) {
          watched[i]->gone = true;
          watched[i]->waiting = false;
          MHD_resume_connection(watched[i]->connection);
        }
      std::vector<MHD_Connection*> ready;
      {
        std::lock_guard lock(m);
        ready.swap(answered);
      }
      for (auto* c : ready) MHD_resume_connection(c);
      resume_streams(published.exchange(false));
      const double now = now_s();
      if (now - last_sweep >= 0.25) {
        last_sweep = now;
        sweep();
      }
      MHD_run(daemon);
    }
  }

  static void on_connection(void* cls, MHD_Connection* c, void** socket_context, MHD_ConnectionNotificationCode code) {
    auto& self = *static_cast<Impl*>(cls);
    if (code == MHD_CONNECTION_NOTIFY_STARTED) {
      auto* conn = new Connection();
      conn->since = now_s();
      if (const auto* info = MHD_get_connection_info(c, MHD_CONNECTION_INFO_CONNECTION_FD)) conn->fd = info->connect_fd;
      self.connections.insert(conn);
      ++self.open_connections;
      *socket_context = conn;
    } else if (code == MHD_CONNECTION_NOTIFY_CLOSED) {
      auto* conn = static_cast<Connection*>(*socket_context);
      if (conn) {
        self.connections.erase(conn);
        --self.open_connections;
        delete conn;
      }
      *socket_context = nullptr;
    }
  }

  static void on_completed(void* cls, MHD_Connection*, void** context, MHD_RequestTerminationCode) {
    auto* req = static_cast<Request*>(*context);
    if (!req) return;
    if (req->connection) {  // the connection awaits its next request (keep-alive)
      req->connection->phase = Connection::Phase::awaiting_request;
      req->connection->since = now_s();
    }
    (void)cls;
    delete req;
    *context = nullptr;
  }

  static MHD_Result access(void* cls, MHD_Connection* c, const char* url, const char* method, const char*,
                           const char* upload, std::size_t* upload_size, void** context) {
    return static_cast<Impl*>(cls)->on_request(c, url, method, upload, upload_size, context);
  }

  static void log(void*, const char* fmt_text, va_list ap) {
    char line[512];
    std::vsnprintf(line, sizeof line, fmt_text, ap);
    spdlog::debug("serve: {}", line);
  }
};

EventLoopServer::EventLoopServer(HttpLimits limits, HttpRoutes routes, EventHub& hub)
    : impl_(std::make_unique<Impl>(std::move(limits), std::move(routes), hub)) {
  hub.on_publish([impl = impl_.get()] {
    impl->published = true;
    impl->wake();
  });
}

// After serve() has returned: the workers finish what they hold, every
// suspended connection is resumed (libmicrohttpd stops only without any), then
// the daemon closes them all.
EventLoopServer::~EventLoopServer() {
  auto& d = *impl_;
  stop();
  d.hub.on_publish({});
  for (auto& w : d.workers) w.join();
  if (d.daemon) {
    for (auto* c : d.answered) MHD_resume_connection(c);
    d.answered.clear();
    for (auto* s : d.streams)
      if (s->waiting) {
        s->waiting = false;
        MHD_resume_connection(s->connection);
      }
    MHD_stop_daemon(d.daemon);
  }
  if (impl_->listen_fd >= 0) ::close(impl_->listen_fd);
  if (impl_->wake_fd >= 0) ::close(impl_->wake_fd);
}

Expected<int> EventLoopServer::listen(const std::string& host, int port) {
  auto& d = *impl_;
  // Room for every connection allowed: the soft open-file limit raised toward the hard one.
  rlimit files{};
  if (::getrlimit(RLIMIT_NOFILE, &files) == 0) {
    const rlim_t want = static_cast<rlim_t>(kFirstClientFd + d.limits.max_connections) + 256;
    if (files.rlim_cur < want) {
      files.rlim_cur = std::min(want, files.rlim_max);
      ::setrlimit(RLIMIT_NOFILE, &files);
      ::getrlimit(RLIMIT_NOFILE, &files);
    }
    const auto room = static_cast<long long>(files.rlim_cur) - kFirstClientFd - 64;
    if (room < d.limits.max_connections) {
      const int most = static_cast<int>(std::max<long long>(room, kLowClientFdCeiling - 256));
      spdlog::warn("serve: the open-file limit is {}, so at most {} connections at once (ulimit -n)",
                   static_cast<unsigned long long>(files.rlim_cur), most);
      d.limits.max_connections = most;
    }
  }
  const std::string host_address = host == "localhost" ? "127.0.0.1" : host;
  const bool v6 = host_address.find(':') != std::string::npos;
  const std::string where = v6 ? fmt::format("[{}]:{}", host, port) : fmt::format("{}:{}", host, port);
  sockaddr_storage addr{};
  socklen_t len = 0;
  if (v6) {
    auto* a = reinterpret_cast<sockaddr_in6*>(&addr);
    a->sin6_family = AF_INET6;
    a->sin6_port = htons(static_cast<std::uint16_t>(port));
    if (inet_pton(AF_INET6, host_address.c_str(), &a->sin6_addr) != 1)
      return fail(ErrorKind::invalid_input, fmt::format("cannot listen on {}: not an address", where));
    len = sizeof *a;
  } else {
    auto* a = reinterpret_cast<sockaddr_in*>(&addr);
    a->sin_family = AF_INET;
    a->sin_port = htons(static_cast<std::uint16_t>(port));
    if (inet_pton(AF_INET, host_address.c_str(), &a->sin_addr) != 1)
      return fail(ErrorKind::invalid_input, fmt::format("cannot listen on {}: not an address", where));
    len = sizeof *a;
  }
  d.listen_fd = ::socket(addr.ss_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (d.listen_fd < 0)
    return fail(ErrorKind::connection, fmt::format("cannot listen on {}: {}", where, std::strerror(errno)));
  const int yes = 1;
  ::setsockopt(d.listen_fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  if (v6) ::setsockopt(d.listen_fd, IPPROTO_IPV6, IPV6_V6ONLY, &yes, sizeof yes);
  ::fcntl(d.listen_fd, F_SETFL, ::fcntl(d.listen_fd, F_GETFL) | O_NONBLOCK);
  if (::bind(d.listen_fd, reinterpret_cast<sockaddr*>(&addr), len) != 0 || ::listen(d.listen_fd, 4096) != 0)
    return fail(ErrorKind::connection,
                fmt::format("cannot listen on {}: the port is in use, or the address is not this machine's", where));
  sockaddr_storage bound{};
  socklen_t blen = sizeof bound;
  ::getsockname(d.listen_fd, reinterpret_cast<sockaddr*>(&bound), &blen);
  const int bound_port = ntohs(bound.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port
                                                           : reinterpret_cast<sockaddr_in*>(&bound)->sin_port);
  d.wake_fd = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  d.daemon = MHD_start_daemon(
      MHD_USE_EPOLL | MHD_ALLOW_SUSPEND_RESUME | MHD_USE_ERROR_LOG | MHD_USE_NO_LISTEN_SOCKET | (v6 ? MHD_USE_IPv6 : 0),
      0, nullptr, nullptr, &Impl::access, &d, MHD_OPTION_CONNECTION_LIMIT,
      static_cast<unsigned>(d.limits.max_connections), MHD_OPTION_PER_IP_CONNECTION_LIMIT,
      static_cast<unsigned>(d.limits.max_connections_per_peer), MHD_OPTION_CONNECTION_TIMEOUT,
      static_cast<unsigned>(d.limits.idle_timeout_s), MHD_OPTION_CONNECTION_MEMORY_LIMIT,
      static_cast<std::size_t>(32 * 1024), MHD_OPTION_NOTIFY_CONNECTION, &Impl::on_connection, &d,
      MHD_OPTION_NOTIFY_COMPLETED, &Impl::on_completed, &d, MHD_OPTION_EXTERNAL_LOGGER, &Impl::log, &d, MHD_OPTION_END);
  if (!d.daemon)
    return fail(ErrorKind::connection, fmt::format("cannot serve on {}: libmicrohttpd did not start", where));
  for (int i = 0; i < d.limits.workers; ++i) d.workers.emplace_back([&d] { d.work(); });
  return bound_port;
}

void EventLoopServer::serve() {
  if (impl_->daemon) impl_->loop();
}

void EventLoopServer::stop() {
  auto& d = *impl_;
  if (d.stopping.exchange(true)) return;
  d.wake();
  d.work_cv.notify_all();
}

HttpCounters EventLoopServer::counters() const {
  return HttpCounters{impl_->open_connections.load(), impl_->open_streams.load(), impl_->queued.load(),
                      impl_->cut_slow.load(), impl_->refused_streams.load()};
}

}  // namespace calbench::serve

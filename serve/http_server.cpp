#include "serve/http_server.hpp"

#include <fmt/format.h>
#include <httplib.h>
// httplib.h brings <resolv.h>, whose `_res` macro breaks Eigen's headers (a parameter of that name).
#undef _res
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>

#include "bench/data_files.hpp"
#include "bench/engine/plan.hpp"
#include "bench/node_history.hpp"
#include "bench/report_folder.hpp"
#include "bench/session/session.hpp"
#include "calib/calibration_export.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"
#include "core/sha256.hpp"
#include "reports/report.hpp"
#include "serve/page_assets.hpp"

namespace calbench::serve {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

void send_json(httplib::Response& res, const json& body, int status = 200) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void send_error(httplib::Response& res, int status, const std::string& message) {
  send_json(res, {{"error", message}}, status);
}

// A session's folder, or a path inside it: refused (the reply sent, nullopt
// returned) unless `name` is a session's name and the path resolves inside
// the sessions folder, links followed.
std::optional<fs::path> session_path(httplib::Response& res, const fs::path& sessions, const std::string& name,
                                     const std::string& inside = "") {
  if (!is_session_name(name)) {
    send_error(res, 404, fmt::format("no session '{}'", name));
    return std::nullopt;
  }
  auto path = resolve_inside(sessions, inside.empty() ? name : name + "/" + inside);
  if (!path) {
    send_error(res, inside.empty() ? 404 : 403,
               inside.empty() ? fmt::format("no session '{}'", name) : path.error().message);
    return std::nullopt;
  }
  return *path;
}

// The store the Nodes page reads, or the reply saying why there is none:
// 404 when it is off, 503 when it cannot be opened.
std::optional<bench::OpenedStore> store_for_page(httplib::Response& res, const bench::StoreOptions& o) {
  auto opened = bench::open_store_required(o);
  if (!opened) {
    send_error(res, opened.error().kind == ErrorKind::invalid_input ? 404 : 503, opened.error().message);
    return std::nullopt;
  }
  return std::move(*opened);
}

std::string cookie_value(const std::string& cookies, const std::string& name) {
  std::size_t at = 0;
  while (at < cookies.size()) {
    const auto end = std::min(cookies.find(';', at), cookies.size());
    auto part = cookies.substr(at, end - at);
    part.erase(0, part.find_first_not_of(' '));
    if (part.rfind(name + "=", 0) == 0) return part.substr(name.size() + 1);
    at = end + 1;
  }
  return "";
}

// The sessions folder's sessions, newest first: each with its state and outcome.
json list_sessions(const fs::path& root, const json& station) {
  json out = json::array();
  std::error_code ec;
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(root, ec))
    if (e.is_directory() && fs::exists(e.path() / "manifest.json") && is_session_name(e.path().filename().string()))
      dirs.push_back(e.path());
  std::sort(dirs.begin(), dirs.end(), [](const auto& a, const auto& b) {
    std::error_code e1, e2;
    return fs::last_write_time(a / "manifest.json", e1) > fs::last_write_time(b / "manifest.json", e2);
  });
  for (const auto& d : dirs) {
    const auto name = d.filename().string();
    auto s = bench::Session::open(d);
    json row = {{"name", name}};
    if (!s) {
      row["state"] = "unreadable";
      row["message"] = s.error().message;
      out.push_back(row);
      continue;
    }
    const auto& m = s->manifest();
    row["procedure"] = m.value("procedure", json::object()).value("name", "");
    row["created"] = m.value("created", "");
    row["operator"] = m.value("operator", "");
    json serials = json::array();
    for (const auto& n : m.value("nodes", json::array())) serials.push_back(n.value("serial", ""));
    row["nodes"] = serials;
    const bool running = station.value("running", false) && station.value("session", "") == name;
    row["state"] = running ? "running" : s->finished() ? "finished" : "interrupted";
    if (s->finished())
      if (auto text = core::read_text_file(d / "summary.json")) try {
          json verdicts = json::object();
          for (const auto& n : json::parse(*text).value("nodes", json::array()))
            verdicts[n.value("serial", "")] = n.value("verdict", "");
          row["verdicts"] = verdicts;
        } catch (const json::exception&) {
        }
    out.push_back(row);
  }
  return out;
}

Expected<json> body_of(const httplib::Request& req) {
  try {
    auto j = json::parse(req.body);
    if (!j.is_object()) return fail(ErrorKind::invalid_input, "the request body is not a JSON object");
    return j;
  } catch (const json::exception& e) {
    return fail(ErrorKind::invalid_input, fmt::format("the request body is not JSON: {}", e.what()));
  }
}

}  // namespace

std::optional<std::string> ServeOptions::validate() const {
  if (!bind.loopback() && !token)
    return fmt::format(
        "--bind {}: not a loopback address, so anyone who can reach it could drive the bench; give --token TOKEN "
        "(or --token auto) to require it on every request",
        bind.to_string());
  if (token && token->size() < 16) return "--token: at least 16 characters (or --token auto)";
  if (token)
    for (unsigned char c : *token)
      if (!std::isalnum(c) && c != '-' && c != '_') return "--token: letters, digits, - and _ only";
  return station.validate();
}

struct HttpServer::Routes {
  httplib::Server http;
};

Expected<std::unique_ptr<HttpServer>> HttpServer::create(const ServeOptions& options) {
  if (auto bad = options.validate()) return fail(ErrorKind::invalid_input, *bad);
  std::unique_ptr<HttpServer> s(new HttpServer());
  s->options_ = options;
  s->page_token_ = options.token ? *options.token : random_token();
  s->station_ = std::make_unique<Station>(options.station, s->hub_);
  s->routes_ = std::make_unique<Routes>();
  auto& http = s->routes_->http;
  HttpServer* self = s.get();
  // Each event stream holds a worker while it is open: room for many tabs.
  http.new_task_queue = [] { return new httplib::ThreadPool(32); };
  http.set_keep_alive_timeout(2);
  http.set_payload_max_length(64 * 1024);
  http.set_default_headers({{"Content-Security-Policy", content_security_policy()},
                            {"X-Content-Type-Options", "nosniff"},
                            {"Referrer-Policy", "no-referrer"},
                            {"X-Frame-Options", "DENY"},
                            {"Cache-Control", "no-store"}});

  http.set_pre_routing_handler([self](const httplib::Request& req, httplib::Response& res) {
    const auto& o = self->options_;
    const auto host = req.get_header_value("Host");
    if (!host_is_ours(host, o.bind, self->port_)) {
      send_error(res, 403,
                 fmt::format("this station answers to {} only", BindAddress{o.bind.host, self->port_}.to_string()));
      return httplib::Server::HandlerResponse::Handled;
    }
    if (o.token) {
      std::string given = req.has_param("token") ? req.get_param_value("token") : "";
      const auto auth = req.get_header_value("Authorization");
      if (given.empty() && auth.rfind("Bearer ", 0) == 0) given = auth.substr(7);
      if (given.empty()) given = cookie_value(req.get_header_value("Cookie"), "calbench_token");
      if (!same_secret(given, *o.token)) {
        send_error(res, 401, "this station needs its token: open the address `calbench serve` printed");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (req.has_param("token"))
        res.set_header("Set-Cookie", fmt::format("calbench_token={}; HttpOnly; SameSite=Strict; Path=/", *o.token));
    }
    if (req.method != "GET" && req.method != "HEAD") {
      if (req.method != "POST") {
        send_error(res, 405, "only GET and POST");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (!origin_is_ours(req.get_header_value("Origin"), host)) {
        send_error(res, 403, "a change must come from this station's own page (its Origin)");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (!same_secret(req.get_header_value("X-Calbench-Token"), self->page_token_)) {
        send_error(res, 403, "a change must carry the page's token");
        return httplib::Server::HandlerResponse::Handled;
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });

  http.Get("/", [self](const httplib::Request&, httplib::Response& res) {
    res.set_content(station_page(self->page_token_), "text/html; charset=utf-8");
  });
  http.Get("/favicon.ico", [](const httplib::Request&, httplib::Response& res) { res.status = 204; });
  http.Get("/app.js", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(station_script(), "text/javascript; charset=utf-8");
  });
  http.Get("/app.css", [](const httplib::Request&, httplib::Response& res) {
    res.set_content(station_style(), "text/css; charset=utf-8");
  });
  http.Get("/api/state",
           [self](const httplib::Request&, httplib::Response& res) { send_json(res, self->station_->state()); });
  http.Get("/api/procedures", [](const httplib::Request&, httplib::Response& res) {
    send_json(res, {{"procedures", bench::list_data(bench::DataKind::procedures)}});
  });
  http.Get("/api/plan", [self](const httplib::Request& req, httplib::Response& res) {
    bench::RunRequest r;
    r.procedure = req.get_param_value("procedure");
    // `bench` given, even empty (the simulated bench), is the page's choice; absent, the station's own.
    r.bench_file = req.has_param("bench") ? req.get_param_value("bench") : self->options_.station.bench_file;
    try {
      r.nodes = req.has_param("nodes") ? std::stoi(req.get_param_value("nodes")) : 4;
    } catch (const std::exception&) {
      return send_error(res, 400, "nodes is not a number");
    }
    auto proc = bench::load_procedure(r.procedure);
    if (!proc) return send_error(res, 400, proc.error().message);
    auto assumptions = bench::plan_assumptions(r);
    if (!assumptions) return send_error(res, 400, assumptions.error().message);
    const auto plan = bench::plan_procedure(proc->first, *assumptions);
    send_json(res, {{"procedure", proc->first.name},
                    {"steps", plan.steps.size()},
                    {"bench_s", plan.bench_s},
                    {"placements", plan.placements},
                    {"nodes", assumptions->nodes},
                    {"per_node_s", plan.bench_s / assumptions->nodes}});
  });

  http.Get("/api/events", [self](const httplib::Request& req, httplib::Response& res) {
    std::uint64_t last = 0;
    try {
      if (req.has_header("Last-Event-ID")) last = std::stoull(req.get_header_value("Last-Event-ID"));
    } catch (const std::exception&) {
    }
    auto cursor = std::make_shared<std::uint64_t>(last);
    auto first = std::make_shared<bool>(true);
    res.set_chunked_content_provider("text/event-stream", [self, cursor, first](std::size_t, httplib::DataSink& sink) {
      if (self->hub_.closed()) {
        sink.done();
        return true;
      }
      std::string out;
      if (*first) out = "retry: 1000\n\n";  // a dropped connection comes back within a second
      *first = false;
      const auto events = self->hub_.after(*cursor, 1000);
      for (const auto& e : events) {
        out += fmt::format("id: {}\ndata: {}\n\n", e.id, e.data);
        *cursor = std::max(*cursor, e.id);
      }
      if (out.empty()) out = ": idle\n\n";  // finds a closed connection
      return sink.write(out.data(), out.size());
    });
  });

  http.Get("/api/sessions", [self](const httplib::Request&, httplib::Response& res) {
    send_json(res, {{"sessions", list_sessions(self->options_.station.sessions, self->station_->state())}});
  });
  http.Get(R"(/api/sessions/([^/]+)/files)", [self](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.matches[1];
    const auto dir = session_path(res, self->options_.station.sessions, name);
    if (!dir) return;
    if (!fs::is_directory(*dir)) return send_error(res, 404, fmt::format("no session '{}'", name));
    json files = json::array();
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(*dir, ec))
      if (e.is_regular_file()) {
        const auto f = e.path().filename().string();
        if (!f.ends_with(".json") && !f.ends_with(".jsonl")) continue;
        auto text = core::read_text_file(e.path());
        if (text) files.push_back({{"name", f}, {"bytes", text->size()}, {"sha256", core::sha256_hex(*text)}});
      }
    std::sort(files.begin(), files.end(), [](const json& a, const json& b) { return a["name"] < b["name"]; });
    send_json(res, {{"session", name}, {"files", files}});
  });
  http.Get(R"(/sessions/([^/]+)/report)", [self](const httplib::Request& req, httplib::Response& res) {
    const auto dir = session_path(res, self->options_.station.sessions, req.matches[1]);
    if (!dir) return;
    auto in = bench::load_report_input(*dir);
    if (!in) return send_error(res, 404, in.error().message);
    auto report = reports::build_report_checked(*in, {});
    if (!report) return send_error(res, 500, report.error().message);
    const auto html = reports::render_html(*report);
    // The report's one inline style block is allowed by its hash, nothing else.
    const auto a = html.find("<style>"), b = html.find("</style>");
    if (a != std::string::npos && b != std::string::npos) {
      res.headers.erase("Content-Security-Policy");  // the default one would still forbid it
      res.set_header("Content-Security-Policy", content_security_policy(html.substr(a + 7, b - a - 7)));
    }
    res.set_content(html, "text/html; charset=utf-8");
  });
  http.Get(R"(/sessions/([^/]+)/files/(.+))", [self](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.matches[1], rel = req.matches[2];
    const auto path = session_path(res, self->options_.station.sessions, name, rel);
    if (!path) return;
    if (!fs::is_regular_file(*path)) return send_error(res, 404, fmt::format("no file '{}' in {}", rel, name));
    auto text = core::read_text_file(*path);
    if (!text) return send_error(res, 500, text.error().message);
    res.set_header("Content-Disposition", fmt::format("attachment; filename=\"{}\"", path->filename().string()));
    res.set_content(*text, path->extension() == ".json" ? "application/json" : "application/octet-stream");
  });
  http.Get(R"(/sessions/([^/]+)/export/([^/]+))", [self](const httplib::Request& req, httplib::Response& res) {
    const std::string name = req.matches[1], serial = req.matches[2];
    auto format = calib::parse_export_format(req.has_param("format") ? req.get_param_value("format") : "json");
    if (!format) return send_error(res, 400, format.error().message);
    const auto path = session_path(res, self->options_.station.sessions, name, serial + ".calib.json");
    if (!path) return;
    if (!fs::is_regular_file(*path)) return send_error(res, 404, fmt::format("no calibration of '{}'", serial));
    auto text = core::read_text_file(*path);
    if (!text) return send_error(res, 500, text.error().message);
    auto file = calib::read_calibration(*text, path->string());
    if (!file) return send_error(res, 500, file.error().message);
    const char* ext = *format == calib::ExportFormat::c_header ? ".h"
                      : *format == calib::ExportFormat::yaml   ? ".yaml"
                      : *format == calib::ExportFormat::csv    ? ".csv"
                                                               : ".json";
    res.set_header("Content-Disposition", fmt::format("attachment; filename=\"{}{}\"", serial, ext));
    res.set_content(calib::export_calibration(*file, *format), "application/octet-stream");
  });
  http.Get("/api/nodes", [self](const httplib::Request& req, httplib::Response& res) {
    const auto serial = req.get_param_value("serial");
    if (serial.empty()) return send_error(res, 400, "give a serial");
    auto opened = store_for_page(res, self->options_.station.store);
    if (!opened) return;
    auto history = opened->store->history(serial);
    if (!history) return send_error(res, 500, history.error().message);
    // The same record writer as `calbench history --json`, and the store it came from.
    json answer = bench::history_json(serial, *history);
    answer["store"] = opened->uri;
    send_json(res, answer);
  });
  http.Get(R"(/api/nodes/([^/]+)/export)", [self](const httplib::Request& req, httplib::Response& res) {
    const std::string serial = req.matches[1];
    auto format = calib::parse_export_format(req.has_param("format") ? req.get_param_value("format") : "json");
    if (!format) return send_error(res, 400, format.error().message);
    auto opened = store_for_page(res, self->options_.station.store);
    if (!opened) return;
    // The current calibration: the newest record not withdrawn, its node file.
    auto current = opened->store->calibration_at(serial, "9999-12-31T23:59:59Z", "recommended");
    if (!current) return send_error(res, 500, current.error().message);
    if (*current && !(*current)->files.empty()) {
      const auto& f = (*current)->files.front();
      auto file = calib::read_calibration(f.content, f.name);
      if (!file) return send_error(res, 500, file.error().message);
      res.set_header("Content-Disposition", fmt::format("attachment; filename=\"{}\"", f.name));
      return res.set_content(calib::export_calibration(*file, *format), "application/octet-stream");
    }
    send_error(res, 404, fmt::format("no current calibration of {} in the store", serial));
  });

  http.Post("/api/start", [self](const httplib::Request& req, httplib::Response& res) {
    auto body = body_of(req);
    if (!body) return send_error(res, 400, body.error().message);
    StartRequest r;
    try {
      r.procedure = body->value("procedure", r.procedure);
      r.use_bench_file = body->contains("bench");
      r.bench_file = body->value("bench", r.bench_file);
      r.nodes = body->value("nodes", r.nodes);
      r.seed = body->value("seed", r.seed);
      r.operator_name = body->value("operator", r.operator_name);
    } catch (const json::exception& e) {
      return send_error(res, 400, fmt::format("a field has the wrong type: {}", e.what()));
    }
    auto started = self->station_->start(r);
    if (!started) return send_error(res, started.error().kind == ErrorKind::bench ? 409 : 400, started.error().message);
    send_json(res, {{"session", *started}});
  });
  http.Post("/api/resume", [self](const httplib::Request& req, httplib::Response& res) {
    auto body = body_of(req);
    if (!body) return send_error(res, 400, body.error().message);
    auto started = self->station_->resume(body->value("session", ""));
    if (!started) return send_error(res, started.error().kind == ErrorKind::bench ? 409 : 400, started.error().message);
    send_json(res, {{"session", *started}});
  });
  http.Post("/api/answer", [self](const httplib::Request& req, httplib::Response& res) {
    auto body = body_of(req);
    if (!body) return send_error(res, 400, body.error().message);
    const auto answer = body->value("answer", "");
    if (answer != "done" && answer != "abort") return send_error(res, 400, "answer is \"done\" or \"abort\"");
    auto r = self->station_->answer(body->value("step", ""), answer == "done" ? Answer::done : Answer::abort);
    if (!r) return send_error(res, 409, r.error().message);
    send_json(res, {{"ok", true}});
  });
  http.Post("/api/stop", [self](const httplib::Request&, httplib::Response& res) {
    if (!self->station_->running()) return send_error(res, 409, "no run to stop");
    self->station_->interrupt();
    send_json(res, {{"ok", true}});
  });
  http.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) send_error(res, res.status, res.status == 404 ? "no such page" : "refused");
  });
  http.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr ep) {
    std::string what = "unknown";
    try {
      std::rethrow_exception(ep);
    } catch (const std::exception& e) {
      what = e.what();
    } catch (...) {
    }
    spdlog::error("serve: internal error: {}", what);
    send_error(res, 500, "internal error: " + what);
  });
  return s;
}

HttpServer::~HttpServer() {
  stop();
}

Expected<int> HttpServer::bind() {
  auto& http = routes_->http;
  const auto& b = options_.bind;
  if (b.port == 0) {
    port_ = http.bind_to_any_port(b.host);
    if (port_ < 0) return fail(ErrorKind::connection, fmt::format("cannot listen on {}", b.to_string()));
  } else {
    if (!http.bind_to_port(b.host, b.port))
      return fail(
          ErrorKind::connection,
          fmt::format("cannot listen on {}: the port is in use, or the address is not this machine's", b.to_string()));
    port_ = b.port;
  }
  return port_;
}

void HttpServer::serve() {
  routes_->http.listen_after_bind();
}

void HttpServer::stop() {
  if (!routes_) return;
  station_->stop();
  hub_.close();
  routes_->http.stop();
}

std::string HttpServer::address() const {
  const BindAddress b{options_.bind.host, port_};
  return options_.token ? fmt::format("http://{}/?token={}", b.to_string(), *options_.token)
                        : fmt::format("http://{}/", b.to_string());
}

}  // namespace calbench::serve

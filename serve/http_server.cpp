#include "serve/http_server.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <set>

#include "bench/data_files.hpp"
#include "bench/engine/plan.hpp"
#include "bench/export_sources.hpp"
#include "bench/node_history.hpp"
#include "bench/report_folder.hpp"
#include "bench/session/session.hpp"
#include "calib/calibration_export.hpp"
#include "calib/target_files.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"
#include "core/sha256.hpp"
#include "reports/report.hpp"
#include "serve/page_assets.hpp"

namespace calbench::serve {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

HttpReply send_json(const json& body, int status = 200) {
  return json_reply(status, body.dump());
}

HttpReply send_error(int status, const std::string& message) {
  return error_reply(status, message);
}

// A session's folder, or a path inside it: the refusal unless `name` is a
// session's name and the path resolves inside the sessions folder, links followed.
Expected<fs::path> session_path(const fs::path& sessions, const std::string& name, const std::string& inside,
                                int& status) {
  status = 404;
  if (!is_session_name(name)) return fail(ErrorKind::invalid_input, fmt::format("no session '{}'", name));
  auto path = resolve_inside(sessions, inside.empty() ? name : name + "/" + inside);
  if (!path) {
    if (!inside.empty()) status = 403;
    return fail(ErrorKind::invalid_input, inside.empty() ? fmt::format("no session '{}'", name) : path.error().message);
  }
  std::error_code ec;
  if (!fs::is_directory(sessions / name, ec))
    return fail(ErrorKind::invalid_input, fmt::format("no session '{}'", name));
  return *path;
}

// The store the Nodes page reads, or the reply saying why there is none:
// 404 when it is off, 503 when it cannot be opened.
Expected<bench::OpenedStore> store_for_page(const bench::StoreOptions& o, int& status) {
  auto opened = bench::open_store_required(o);
  if (!opened) {
    status = opened.error().kind == ErrorKind::invalid_input ? 404 : 503;
    return tl::unexpected(opened.error());
  }
  return std::move(*opened);
}

// A store's address as the page may see it: a password in it left out.
std::string without_password(const std::string& uri) {
  std::string out = uri;
  // postgresql://user:secret@host/db
  const auto scheme = out.find("://");
  const auto at = out.find('@', scheme == std::string::npos ? 0 : scheme + 3);
  if (scheme != std::string::npos && at != std::string::npos) {
    const auto colon = out.find(':', scheme + 3);
    if (colon != std::string::npos && colon < at) out.replace(colon + 1, at - colon - 1, "***");
  }
  // key=value form: password=secret
  for (std::size_t p = out.find("password="); p != std::string::npos; p = out.find("password=", p + 1)) {
    const auto end = std::min(out.find_first_of(" &", p), out.size());
    out.replace(p + 9, end - p - 9, "***");
  }
  return out;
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

Expected<json> body_of(const HttpRequest& req) {
  try {
    auto j = json::parse(req.body);
    if (!j.is_object()) return fail(ErrorKind::invalid_input, "the request body is not a JSON object");
    return j;
  } catch (const json::exception& e) {
    return fail(ErrorKind::invalid_input, fmt::format("the request body is not JSON: {}", e.what()));
  }
}

// "/a/b/c" -> {"a", "b", "c"}
std::vector<std::string> segments(const std::string& path) {
  std::vector<std::string> out;
  std::size_t at = 1;
  while (at <= path.size()) {
    const auto end = std::min(path.find('/', at), path.size());
    out.push_back(path.substr(at, end - at));
    at = end + 1;
  }
  return out;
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
  if (auto bad = limits.validate()) return "the server's limits: " + *bad;
  return station.validate();
}

// The station's answers. Each route is answered on the loop when it waits for
// nothing, else by a worker (event_loop_server.hpp).
struct HttpServer::Routes {
  HttpServer& self;
  std::unique_ptr<EventLoopServer> server;

  std::optional<HttpReply> admit(const HttpRequest& req, std::vector<std::pair<std::string, std::string>>& extra) {
    const auto& o = self.options_;
    const auto host = req.header("host");
    if (!host_is_ours(host, o.bind, self.port_))
      return send_error(
          403, fmt::format("this station answers to {} only", BindAddress{o.bind.host, self.port_}.to_string()));
    if (o.token) {
      std::string given = req.param("token");
      const auto auth = req.header("authorization");
      if (given.empty() && auth.rfind("Bearer ", 0) == 0) given = auth.substr(7);
      if (given.empty() && req.cookies.count("calbench_token")) given = req.cookies.at("calbench_token");
      if (!same_secret(given, *o.token))
        return send_error(401, "this station needs its token: open the address `calbench serve` printed");
      if (req.has("token"))
        extra.push_back({"Set-Cookie", fmt::format("calbench_token={}; HttpOnly; SameSite=Strict; Path=/", *o.token)});
    }
    if (req.method != "GET" && req.method != "HEAD") {
      if (req.method != "POST") return send_error(405, "only GET and POST");
      if (!origin_is_ours(req.header("origin"), host))
        return send_error(403, "a change must come from this station's own page (its Origin)");
      if (!same_secret(req.header("x-calbench-token"), self.page_token_))
        return send_error(403, "a change must carry the page's token");
    }
    return std::nullopt;
  }

  static Answering answering(const HttpRequest& req) {
    static const std::set<std::string> at_once = {"/",          "/favicon.ico", "/app.js",
                                                  "/app.css",   "/api/state",   "/api/procedures",
                                                  "/api/files", "/api/answer",  "/api/stop"};
    if (req.path == "/api/events") return Answering::as_a_stream;
    return at_once.count(req.path) ? Answering::on_the_loop : Answering::by_a_worker;
  }

  HttpReply answer(const HttpRequest& req) {
    const auto seg = segments(req.path);
    if (req.method == "POST") return post(req);
    if (req.path == "/") return HttpReply{200, "text/html; charset=utf-8", station_page(self.page_token_), {}};
    if (req.path == "/favicon.ico") return HttpReply{204, "", "", {}};
    if (req.path == "/app.js") return HttpReply{200, "text/javascript; charset=utf-8", station_script(), {}};
    if (req.path == "/app.css") {
      // The page's own style, and each method's marker and colour as the report's plots draw them.
      static const std::string css = station_style() + reports::method_styles_css();
      return HttpReply{200, "text/css; charset=utf-8", css, {}};
    }
    if (req.path == "/api/state") {
      auto state = self.station_->state();
      const auto c = server->counters();
      state["streams"] = {{"open", c.streams}, {"max", self.options_.limits.max_streams}};
      return send_json(state);
    }
    if (req.path == "/api/procedures")
      return send_json({{"procedures", bench::list_data(bench::DataKind::procedures)}});
    if (req.path == "/api/files") return send_json(self.station_->allowed().listing());
    if (req.path == "/api/plan") return plan(req);
    if (req.path == "/api/sessions")
      return send_json({{"sessions", list_sessions(self.options_.station.sessions, self.station_->state())}});
    if (seg.size() == 4 && seg[0] == "api" && seg[1] == "sessions" && seg[3] == "files") return session_files(seg[2]);
    if (seg.size() == 3 && seg[0] == "sessions" && seg[2] == "report") return report(seg[1]);
    if (seg.size() >= 4 && seg[0] == "sessions" && seg[2] == "files") {
      std::string rel = seg[3];
      for (std::size_t i = 4; i < seg.size(); ++i) rel += "/" + seg[i];
      return session_file(seg[1], rel);
    }
    if (seg.size() == 4 && seg[0] == "sessions" && seg[2] == "export") return session_export(req, seg[1], seg[3]);
    if (req.path == "/api/nodes") return node_history(req);
    if (seg.size() == 4 && seg[0] == "api" && seg[1] == "nodes" && seg[3] == "export") return node_export(req, seg[2]);
    return send_error(404, "no such page");
  }

  HttpReply plan(const HttpRequest& req) {
    int nodes = 4;
    try {
      if (req.has("nodes")) nodes = std::stoi(req.param("nodes"));
    } catch (const std::exception&) {
      return send_error(400, "nodes is not a number");
    }
    // `bench` given, even empty (the simulated bench), is the page's choice; absent, the station's own.
    auto p =
        self.station_->plan(req.param("procedure"),
                            req.has("bench") ? std::optional<std::string>(req.param("bench")) : std::nullopt, nodes);
    if (!p) return send_error(400, p.error().message);
    return send_json(*p);
  }

  HttpReply session_files(const std::string& name) {
    int status = 404;
    const auto dir = session_path(self.options_.station.sessions, name, "", status);
    if (!dir) return send_error(status, dir.error().message);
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
    return send_json({{"session", name}, {"files", files}});
  }

  HttpReply report(const std::string& name) {
    int status = 404;
    const auto dir = session_path(self.options_.station.sessions, name, "", status);
    if (!dir) return send_error(status, dir.error().message);
    auto in = bench::load_report_input(*dir);
    if (!in)
      return send_error(404, fmt::format("session '{}' has no report yet: {}", name,
                                         in.error().unquoted.value_or("it has not finished")));
    auto report = reports::build_report_checked(*in, {});
    if (!report) return send_error(500, report.error().message);
    HttpReply r{200, "text/html; charset=utf-8", reports::render_html(*report), {}};
    // The report's one inline style block is allowed by its hash, nothing else.
    const auto a = r.body.find("<style>"), b = r.body.find("</style>");
    if (a != std::string::npos && b != std::string::npos)
      r.headers.push_back({"Content-Security-Policy", content_security_policy(r.body.substr(a + 7, b - a - 7))});
    return r;
  }

  HttpReply session_file(const std::string& name, const std::string& rel) {
    int status = 404;
    const auto path = session_path(self.options_.station.sessions, name, rel, status);
    if (!path) return send_error(status, path.error().message);
    if (!fs::is_regular_file(*path)) return send_error(404, fmt::format("no file '{}' in {}", rel, name));
    auto text = core::read_text_file(*path);
    if (!text) return send_error(500, fmt::format("'{}' in {} cannot be read", rel, name));
    return HttpReply{200,
                     path->extension() == ".json" ? "application/json" : "application/octet-stream",
                     std::move(*text),
                     {{"Content-Disposition", fmt::format("attachment; filename=\"{}\"", path->filename().string())}}};
  }

  // A downstream tool's form (calbench export --format kalibr…): projected with the session's captures.
  HttpReply session_tool_export(const HttpRequest& req, const std::string& name, const std::string& serial,
                                calib::Target target) {
    int status = 404;
    const auto path = session_path(self.options_.station.sessions, name, serial + ".calib.json", status);
    if (!path) return send_error(status, path.error().message);
    if (!fs::is_regular_file(*path)) return send_error(404, fmt::format("no calibration of '{}'", serial));
    auto src = bench::export_source_for_file(*path, nullptr);
    if (!src) return send_error(500, src.error().message);
    calib::ProjectionOptions o = bench::projection_options(*src);
    o.clamp = req.has("clamp") && req.param("clamp") == "1";
    if (req.has("imu_index")) {
      const std::string v = req.param("imu_index");
      if (v.empty() || v.size() > 2 || v.find_first_not_of("0123456789") != std::string::npos)
        return send_error(400, "imu_index is the flight controller's IMU slot: a small number");
      o.imu_index = std::stoi(v);
    }
    auto p = calib::project(src->file, target, o, src->captures ? &*src->captures : nullptr);
    if (!p) return send_error(p.error().kind == ErrorKind::invalid_input ? 422 : 500, p.error().message);
    const auto files = calib::target_files(*p);
    // imu-tk is three files: part=acc (the default), gyro or notes.
    const std::string part = req.has("part") ? req.param("part") : "acc";
    const calib::ExportedFile* chosen = &files.front();
    if (files.size() > 1) {
      chosen = nullptr;
      for (const auto& f : files)
        if ((part == "acc" && f.name.ends_with("_acc.calib")) || (part == "gyro" && f.name.ends_with("_gyro.calib")) ||
            (part == "notes" && f.name.ends_with(".imu-tk.yaml")))
          chosen = &f;
      if (!chosen)
        return send_error(404, fmt::format("no {} part in the {} export of {} (acc, gyro, notes)", part,
                                           calib::to_string(target), serial));
    }
    return HttpReply{200,
                     "application/octet-stream",
                     chosen->text,
                     {{"Content-Disposition", fmt::format("attachment; filename=\"{}\"", chosen->name)}}};
  }

  HttpReply session_export(const HttpRequest& req, const std::string& name, const std::string& serial) {
    if (const auto target = calib::parse_target(req.has("format") ? req.param("format") : "json"))
      return session_tool_export(req, name, serial, *target);
    auto format = calib::parse_export_format(req.has("format") ? req.param("format") : "json");
    if (!format) return send_error(400, format.error().message);
    int status = 404;
    const auto path = session_path(self.options_.station.sessions, name, serial + ".calib.json", status);
    if (!path) return send_error(status, path.error().message);
    if (!fs::is_regular_file(*path)) return send_error(404, fmt::format("no calibration of '{}'", serial));
    auto text = core::read_text_file(*path);
    if (!text) return send_error(500, text.error().message);
    auto file = calib::read_calibration(*text, path->string());
    if (!file) return send_error(500, file.error().message);
    const char* ext = *format == calib::ExportFormat::c_header ? ".h"
                      : *format == calib::ExportFormat::yaml   ? ".yaml"
                      : *format == calib::ExportFormat::csv    ? ".csv"
                                                               : ".json";
    return HttpReply{200,
                     "application/octet-stream",
                     calib::export_calibration(*file, *format),
                     {{"Content-Disposition", fmt::format("attachment; filename=\"{}{}\"", serial, ext)}}};
  }

  HttpReply node_history(const HttpRequest& req) {
    const auto serial = req.param("serial");
    if (serial.empty()) return send_error(400, "give a serial");
    int status = 404;
    auto opened = store_for_page(self.options_.station.store, status);
    if (!opened) return send_error(status, opened.error().message);
    auto history = opened->store->history(serial);
    if (!history) return send_error(500, history.error().message);
    // The same record writer as `calbench history --json`, and the store it came from.
    json answer = bench::history_json(serial, *history);
    answer["store"] = without_password(opened->uri);
    // What the export hands out now, and the warning when a newer calibration was withdrawn.
    auto current = opened->store->calibration_at(serial, "9999-12-31T23:59:59Z", "recommended");
    if (!current) return send_error(500, current.error().message);
    answer["current"] = *current ? json((*current)->session_id) : json(nullptr);
    const auto note =
        *current ? bench::withdrawn_newer_note(serial, *history, **current, "9999-12-31T23:59:59Z") : std::nullopt;
    answer["warning"] = note ? json(*note) : json(nullptr);
    return send_json(answer);
  }

  HttpReply node_export(const HttpRequest& req, const std::string& serial) {
    auto format = calib::parse_export_format(req.has("format") ? req.param("format") : "json");
    if (!format) return send_error(400, format.error().message);
    int status = 404;
    auto opened = store_for_page(self.options_.station.store, status);
    if (!opened) return send_error(status, opened.error().message);
    // The current calibration: the newest record not withdrawn, its node file.
    auto current = opened->store->calibration_at(serial, "9999-12-31T23:59:59Z", "recommended");
    if (!current) return send_error(500, current.error().message);
    if (*current && !(*current)->files.empty()) {
      // Handed out because a newer one was withdrawn: said in a header (the page says it beside the
      // links, from /api/nodes), and refused with ?strict=1, as `calbench calibration --strict`.
      std::optional<std::string> note;
      if (auto history = opened->store->history(serial))
        note = bench::withdrawn_newer_note(serial, *history, **current, "9999-12-31T23:59:59Z");
      if (note && req.has("strict") && req.param("strict") == "1") return send_error(409, *note);
      const auto& f = (*current)->files.front();
      auto file = calib::read_calibration(f.content, f.name);
      if (!file) return send_error(500, file.error().message);
      HttpReply reply{200,
                      "application/octet-stream",
                      calib::export_calibration(*file, *format),
                      {{"Content-Disposition", fmt::format("attachment; filename=\"{}\"", f.name)}}};
      if (note) reply.headers.push_back({"X-Calbench-Warning", *note});
      return reply;
    }
    return send_error(404, fmt::format("no current calibration of {} in the store", serial));
  }

  HttpReply post(const HttpRequest& req) {
    if (req.path == "/api/stop") {
      if (!self.station_->running()) return send_error(409, "no run to stop");
      self.station_->interrupt();
      return send_json({{"ok", true}});
    }
    auto body = body_of(req);
    if (req.path != "/api/start" && req.path != "/api/resume" && req.path != "/api/answer")
      return send_error(404, "no such page");
    if (!body) return send_error(400, body.error().message);
    if (req.path == "/api/answer") {
      const auto answer = body->value("answer", "");
      if (answer != "done" && answer != "abort") return send_error(400, "answer is \"done\" or \"abort\"");
      auto r = self.station_->answer(body->value("step", ""), answer == "done" ? Answer::done : Answer::abort);
      if (!r) return send_error(409, r.error().message);
      return send_json({{"ok", true}});
    }
    Expected<std::string> started = fail(ErrorKind::invalid_input, "");
    if (req.path == "/api/resume") {
      started = self.station_->resume(body->value("session", ""));
    } else {
      StartRequest r;
      try {
        r.procedure = body->value("procedure", r.procedure);
        r.use_bench_file = body->contains("bench");
        r.bench_file = body->value("bench", r.bench_file);
        r.nodes = body->value("nodes", r.nodes);
        r.sim_as = body->value("as", r.sim_as);
        r.seed = body->value("seed", r.seed);
        r.operator_name = body->value("operator", r.operator_name);
      } catch (const json::exception& e) {
        return send_error(400, fmt::format("a field has the wrong type: {}", e.what()));
      }
      started = self.station_->start(r);
    }
    if (!started) return send_error(started.error().kind == ErrorKind::bench ? 409 : 400, started.error().message);
    return send_json({{"session", *started}});
  }
};

Expected<std::unique_ptr<HttpServer>> HttpServer::create(const ServeOptions& options) {
  if (auto bad = options.validate()) return fail(ErrorKind::invalid_input, *bad);
  std::unique_ptr<HttpServer> s(new HttpServer());
  s->options_ = options;
  s->page_token_ = options.token ? *options.token : random_token();
  s->station_ = std::make_unique<Station>(options.station, s->hub_);
  s->routes_ = std::make_unique<Routes>(Routes{*s, nullptr});
  auto* routes = s->routes_.get();
  HttpRoutes r;
  r.admit = [routes](const HttpRequest& req, std::vector<std::pair<std::string, std::string>>& extra) {
    return routes->admit(req, extra);
  };
  r.answering = &Routes::answering;
  r.answer = [routes](const HttpRequest& req) { return routes->answer(req); };
  r.headers = {{"Content-Security-Policy", content_security_policy()},
               {"X-Content-Type-Options", "nosniff"},
               {"Referrer-Policy", "no-referrer"},
               {"X-Frame-Options", "DENY"},
               {"Cache-Control", "no-store"}};
  routes->server = std::make_unique<EventLoopServer>(options.limits, std::move(r), s->hub_);
  return s;
}

HttpServer::~HttpServer() {
  stop();
  routes_.reset();  // the server after serve() has returned
}

Expected<int> HttpServer::bind() {
  auto port = routes_->server->listen(options_.bind.host, options_.bind.port);
  if (!port) return tl::unexpected(port.error());
  port_ = *port;
  return port_;
}

void HttpServer::serve() {
  routes_->server->serve();
}

void HttpServer::stop() {
  if (!routes_) return;
  station_->stop();
  hub_.close();
  routes_->server->stop();
}

HttpCounters HttpServer::counters() const {
  return routes_->server->counters();
}

std::string HttpServer::address() const {
  const BindAddress b{options_.bind.host, port_};
  return options_.token ? fmt::format("http://{}/?token={}", b.to_string(), *options_.token)
                        : fmt::format("http://{}/", b.to_string());
}

}  // namespace calbench::serve

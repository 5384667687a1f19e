#include "bench/store_records.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <chrono>
#include <nlohmann/json.hpp>

#include "bench/engine/run_records.hpp"
#include "bench/session/manifest.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"
#include "core/sha256.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

Expected<json> read_json(const fs::path& p) {
  auto text = core::read_text_file(p);
  if (!text) return tl::unexpected(text.error());
  auto j = json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return fail(ErrorKind::integrity, fmt::format("{} is not a JSON object", p.string()));
  return j;
}

// "2026-12-18T02:31:18Z" (a manifest's, a calibration file's) as the store writes times.
std::string store_time(const std::string& iso) {
  auto t = store::parse_utc(iso);
  return t ? *t : iso;
}

// One node's calibration files, every method's scores without their per-segment lists,
// the verdicts and S, O of eq. 6 (the linear method's), from the node's files in `dir`.
Expected<store::NodeRecord> node_files(const fs::path& dir, const std::string& serial) {
  store::NodeRecord r;
  r.serial = serial;
  json detail = json::object();
  auto cmp = read_json(dir / (serial + ".comparison.json"));
  if (!cmp) return tl::unexpected(cmp.error());
  if (cmp->contains("verdicts")) detail["verdicts"] = (*cmp)["verdicts"];
  if (cmp->contains("recommended")) {
    const json& rec = (*cmp)["recommended"];
    detail["recommended"] = rec;
    r.accel_method = rec.contains("accel") ? rec["accel"].value("method", "") : "";
    r.gyro_method = rec.contains("gyro") ? rec["gyro"].value("method", "") : "";
  }
  json methods = json::array();
  if (cmp->contains("methods") && (*cmp)["methods"].is_array())
    for (auto m : (*cmp)["methods"]) {
      for (const char* sensor : {"accel", "gyro"})
        if (m.contains(sensor) && m[sensor].is_object()) m[sensor].erase("segments");
      methods.push_back(std::move(m));
    }
  detail["methods"] = methods;
  bool failed = false;
  if (cmp->contains("verdicts") && (*cmp)["verdicts"].is_array())
    for (const auto& v : (*cmp)["verdicts"]) failed |= v.value("verdict", "") == "FAIL";
  r.outcome = failed ? "FAIL" : "PASS";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(serial + ".", 0) != 0 || name.size() < 11 || name.substr(name.size() - 11) != ".calib.json")
      continue;
    auto content = core::read_text_file(e.path());
    if (!content) return tl::unexpected(content.error());
    auto j = json::parse(*content, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("method") || !j["method"].is_string())
      return fail(ErrorKind::integrity, fmt::format("{} is not a calibration file (no method)", e.path().string()));
    const std::string method = j["method"];
    // When the node was fitted: its files' own `created`, never the file times (a copy changes those).
    if (const auto created = store_time(j.value("created", "")); created > r.finished_utc) r.finished_utc = created;
    if (method == "linear")
      for (const char* sensor : {"accel", "gyro"})
        if (j.contains(sensor) && j[sensor].contains("model"))
          detail["linear"][sensor] = {{"sensitivity", j[sensor]["model"].value("sensitivity", json::array())},
                                      {"offset", j[sensor]["model"].value("offset", json::array())}};
    if (method == "recommended") {
      r.started_utc = store_time(j.value("created", ""));
      if (j.contains("node")) {
        r.model = j["node"].value("model", "");
        r.firmware = j["node"].value("firmware", "");
      }
      r.session_id = "fit:" + core::sha256_hex(*content);
      if (j.contains("software") && j["software"].is_object()) r.software = j["software"].value("version", "");
    }
    r.files.push_back({name, method, std::move(*content), ""});
  }
  if (ec) return fail(ErrorKind::io, fmt::format("cannot list {}: {}", dir.string(), ec.message()));
  std::sort(r.files.begin(), r.files.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  r.detail = detail.dump();
  return r;
}

// What a session's manifest says of each of its records: the session's id (its
// manifest's SHA-256 for sessions from before ids), the node, who and where,
// the procedure, instruments, software and start.
void from_manifest(store::NodeRecord& r, const SessionManifest& m, const json& mj, const std::string& mtext,
                   const std::string& serial, const RecordContext& ctx) {
  r.session_id = m.id.empty() ? "sha256:" + core::sha256_hex(mtext) : m.id;
  r.serial = serial;
  if (const auto* mn = m.node(serial)) {
    r.model = mn->model;
    r.firmware = mn->firmware;
  }
  r.station = m.station.empty() ? ctx.station : m.station;
  r.operator_name = m.operator_name.empty() ? ctx.operator_name : m.operator_name;
  r.procedure = m.procedure_name;
  r.procedure_sha256 = m.procedure_sha256;
  r.instruments = (m.instruments.empty() ? mj.value("bench", json::object()) : m.instruments).dump();
  r.software = m.software_version;
  r.started_utc = store_time(m.created);
}

Expected<std::vector<store::NodeRecord>> session_records(const fs::path& dir, const RecordContext& ctx) {
  auto mtext = core::read_text_file(dir / "manifest.json");
  if (!mtext) return tl::unexpected(mtext.error());
  auto mj = json::parse(*mtext, nullptr, false);
  auto manifest = manifest_from_json(mj, (dir / "manifest.json").string());
  if (!manifest) return tl::unexpected(manifest.error());
  if (!fs::exists(dir / "summary.json"))
    return fail(ErrorKind::invalid_input,
                fmt::format("{} is not finished (no summary.json): a session is recorded when it finishes; "
                            "`calbench resume {}` first",
                            dir.string(), dir.string()));
  auto sj = read_json(dir / "summary.json");
  if (!sj) return tl::unexpected(sj.error());
  auto summary = run_summary_from_json(*sj, (dir / "summary.json").string());
  if (!summary) return tl::unexpected(summary.error());
  std::vector<store::NodeRecord> out;
  for (const auto& n : summary->nodes) {
    auto r = node_files(dir, n.serial);
    if (!r) return tl::unexpected(r.error());
    const std::string fitted = r->finished_utc;  // the node's calibration files' `created`
    from_manifest(*r, *manifest, mj, *mtext, n.serial, ctx);
    // The session's own record of its end; before summaries kept one, when its
    // calibrations were written; without any, when it began.
    r->finished_utc = summary->finished_utc ? store_time(*summary->finished_utc)
                      : !fitted.empty()     ? fitted
                                            : r->started_utc;
    r->outcome = n.verdict;
    r->accel_method = n.accel;
    r->gyro_method = n.gyro;
    auto detail = json::parse(r->detail);
    detail["held_out"] = json::object();
    if (n.held_out_tilt_rmse_deg) detail["held_out"]["tilt_rmse_deg"] = *n.held_out_tilt_rmse_deg;
    if (n.held_out_worst_rate_pct) detail["held_out"]["worst_rate_pct"] = *n.held_out_worst_rate_pct;
    r->detail = detail.dump();
    out.push_back(std::move(*r));
  }
  return out;
}

Expected<std::vector<store::NodeRecord>> fit_records(const fs::path& dir, const RecordContext& ctx) {
  std::vector<std::string> serials;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    const std::string tail = ".comparison.json";
    if (name.size() > tail.size() && name.substr(name.size() - tail.size()) == tail)
      serials.push_back(name.substr(0, name.size() - tail.size()));
  }
  if (ec) return fail(ErrorKind::io, fmt::format("cannot list {}: {}", dir.string(), ec.message()));
  if (serials.empty())
    return fail(
        ErrorKind::invalid_input,
        fmt::format("{} is neither a session (manifest.json) nor a fit folder (SERIAL.comparison.json)", dir.string()));
  std::sort(serials.begin(), serials.end());
  std::vector<store::NodeRecord> out;
  for (const auto& serial : serials) {
    auto r = node_files(dir, serial);
    if (!r) return tl::unexpected(r.error());
    if (r->session_id.empty())
      return fail(ErrorKind::insufficient,
                  fmt::format("{}: no {}.calib.json, the node's calibration, which the store hands out: the folder "
                              "is from a calbench that did not write it; `calbench fit` its recording again into a "
                              "new --out, and import that",
                              dir.string(), serial));
    r->station = ctx.station;
    r->operator_name = ctx.operator_name;
    r->procedure = "fit";
    r->instruments = "{}";
    if (r->finished_utc.empty())
      return fail(ErrorKind::integrity,
                  fmt::format("{}: {}'s calibration files carry no date (`created`), and file times are not a "
                              "calibration's date",
                              dir.string(), serial));
    if (r->started_utc.empty()) r->started_utc = r->finished_utc;
    out.push_back(std::move(*r));
  }
  return out;
}

}  // namespace

Expected<std::vector<store::NodeRecord>> error_records(const fs::path& dir, const std::string& error,
                                                       const RecordContext& ctx) {
  auto mtext = core::read_text_file(dir / "manifest.json");
  if (!mtext) return tl::unexpected(mtext.error());
  const json mj = json::parse(*mtext, nullptr, false);
  auto manifest = manifest_from_json(mj, (dir / "manifest.json").string());
  if (!manifest) return tl::unexpected(manifest.error());
  std::vector<store::NodeRecord> out;
  for (const auto& n : manifest->nodes) {
    store::NodeRecord r;
    from_manifest(r, *manifest, mj, *mtext, n.serial, ctx);
    r.finished_utc = store::utc_now();
    r.outcome = "ERROR";
    r.detail = json{{"error", error}}.dump();
    out.push_back(std::move(r));
  }
  return out;
}

Expected<std::vector<store::NodeRecord>> records_from_folder(const fs::path& dir, const RecordContext& context) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return fail(ErrorKind::invalid_input, fmt::format("{} is not a folder", dir.string()));
  if (fs::exists(dir / "manifest.json", ec)) return session_records(dir, context);
  return fit_records(dir, context);
}

}  // namespace calbench::bench

#include "bench/node_history.hpp"

#include <fmt/format.h>

namespace calbench::bench {
using nlohmann::json;

// S and O of eq. 6 (the linear method's) of one record, and the change from the one before.
json linear_of(const store::NodeRecord& r) {
  auto d = json::parse(r.detail, nullptr, false);
  return d.is_object() && d.contains("linear") ? d["linear"] : json::object();
}

json linear_change(const json& now, const json& before) {
  json out = json::object();
  for (const char* sensor : {"accel", "gyro"})
    for (const char* what : {"sensitivity", "offset"}) {
      if (!now.contains(sensor) || !before.contains(sensor)) continue;
      const auto& a = now[sensor][what];
      const auto& b = before[sensor][what];
      if (!a.is_array() || !b.is_array() || a.size() != b.size()) continue;
      json d = json::array();
      for (std::size_t i = 0; i < a.size(); ++i) d.push_back(a[i].get<double>() - b[i].get<double>());
      out[sensor][what] = d;
    }
  return out;
}

json history_json(const std::string& serial, const std::vector<store::NodeRecord>& rs) {
  json list = json::array();
  // The change is from the last record that has S and O: an ERROR record between has none.
  json last_linear;
  for (std::size_t i = 0; i < rs.size(); ++i) {
    const auto& r = rs[i];
    const json linear = linear_of(r);
    auto d = json::parse(r.detail, nullptr, false);
    json e = {{"session", r.session_id},
              {"started", r.started_utc},
              {"finished", r.finished_utc},
              {"station", r.station},
              {"operator", r.operator_name},
              {"procedure", r.procedure},
              {"procedure_sha256", r.procedure_sha256},
              {"outcome", r.outcome},
              {"accel", r.accel_method},
              {"gyro", r.gyro_method},
              {"held_out", d.is_object() ? d.value("held_out", json::object()) : json::object()},
              {"linear", linear},
              {"change", last_linear.is_null() || linear.empty() ? json(nullptr) : linear_change(linear, last_linear)},
              {"withdrawn", r.withdrawn ? json(*r.withdrawn) : json(nullptr)}};
    list.push_back(std::move(e));
    if (!linear.empty()) last_linear = linear;
  }
  return {{"serial", serial}, {"calibrations", list}};
}

std::optional<std::string> withdrawn_newer_note(const std::string& serial,
                                                const std::vector<store::NodeRecord>& history,
                                                const store::NodeRecord& r, const std::string& at) {
  const store::NodeRecord* newer = nullptr;
  for (const auto& h : history)
    if (h.withdrawn && h.finished_utc > r.finished_utc && h.finished_utc <= at) newer = &h;
  if (!newer) return std::nullopt;
  return fmt::format(
      "{}'s newer calibration (session {}, finished {}) is withdrawn ({}): this is the one before it, from "
      "session {} (finished {}); calibrate the node again",
      serial, newer->session_id, newer->finished_utc, *newer->withdrawn, r.session_id, r.finished_utc);
}

}  // namespace calbench::bench

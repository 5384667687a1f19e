#include "bench/engine/run_records.hpp"

#include <fmt/format.h>

#include "calib/calibration_file.hpp"
#include "calib/node_decision.hpp"

namespace calbench::bench {
using core::JsonFields;
using nlohmann::json;

namespace {

// A schema field where there is one (files of calbench 0.1.0 have none: 1).
int schema_of(const JsonFields& f, const json& j, int newest) {
  if (!f.has(j, "schema")) return 1;
  const int schema = static_cast<int>(f.integer(j["schema"], "schema", 1, 1000000));
  if (schema > newest)
    f.fail("schema", fmt::format("is {}: written by a newer calbench (this one reads {})", schema, newest));
  return schema;
}

std::string string_field(const JsonFields& f, const json& j, const char* key, const std::string& path) {
  return f.string(f.at(j, key, path), path + key);
}

}  // namespace

json to_json(const NodeOutcome& n) {
  return {{"serial", n.serial},
          {"accel", n.accel},
          {"gyro", n.gyro},
          {"verdict", n.verdict},
          {"calibration", n.calibration},
          {"action", n.action ? calib::action_name(*n.action) : ""},
          {"why", n.why}};
}

std::string closing_line(const NodeOutcome& n) {
  if (!n.action) return n.verdict;  // a summary of schema 1 says no more
  return calib::to_do_line({*n.action, n.why}, n.calibration, calib::methods_summary(n.accel, n.gyro));
}

json to_json(const RunSummary& s) {
  json nodes = json::array();
  for (const auto& n : s.nodes) nodes.push_back(to_json(n));
  return {{"schema", s.schema}, {"nodes", nodes}};
}

json to_json(const SessionTruth& t) {
  json nodes = json::object();
  for (const auto& [serial, steps] : t.nodes) {
    nodes[serial] = json::object();
    for (const auto& [step, truth] : steps) nodes[serial][step] = to_json(truth);
  }
  return {{"schema", t.schema}, {"nodes", nodes}};
}

Expected<RunSummary> run_summary_from_json(const json& j, const std::string& source) {
  return core::read_json_fields(source, ErrorKind::integrity, [&](const JsonFields& f) {
    RunSummary s;
    f.object(j, "");
    s.schema = schema_of(f, j, kRunSummarySchema);
    const auto& nodes = f.array(f.at(j, "nodes", ""), "nodes");
    for (std::size_t i = 0; i < nodes.size(); ++i) {
      const std::string p = fmt::format("nodes[{}]", i);
      const auto& e = f.object(nodes[i], p);
      NodeOutcome n{string_field(f, e, "serial", p + "."),
                    string_field(f, e, "accel", p + "."),
                    string_field(f, e, "gyro", p + "."),
                    string_field(f, e, "verdict", p + "."),
                    "",
                    std::nullopt,
                    ""};
      if (s.schema >= 2) {
        n.calibration = string_field(f, e, "calibration", p + ".");
        const auto action = string_field(f, e, "action", p + ".");
        n.action = calib::node_action(action);
        n.why = string_field(f, e, "why", p + ".");
        if (!n.action) f.fail(p + ".action", fmt::format("is \"{}\"; expected flash, recalibrate or reject", action));
      }
      s.nodes.push_back(std::move(n));
    }
    return s;
  });
}

Expected<SessionTruth> session_truth_from_json(const json& j, const std::string& source) {
  return core::read_json_fields(source, ErrorKind::integrity, [&](const JsonFields& f) {
    SessionTruth t;
    f.object(j, "");
    // calbench 0.1.0: the serials at the top, no schema.
    const bool old = !f.has(j, "schema");
    t.schema = schema_of(f, j, kSessionTruthSchema);
    const auto& nodes = old ? j : f.object(f.at(j, "nodes", ""), "nodes");
    const std::string prefix = old ? "" : "nodes.";
    for (const auto& [serial, steps] : nodes.items()) {
      auto& out = t.nodes[serial];
      for (const auto& [step, truth] : f.object(steps, prefix + serial).items())
        out[step] = step_truth_from(f, truth, prefix + serial + "." + step);
    }
    return t;
  });
}

}  // namespace calbench::bench

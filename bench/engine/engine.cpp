#include "bench/engine/engine.hpp"

#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <sstream>

#include <Eigen/Geometry>
#include <fmt/format.h>

#include "bench/atomic_file.hpp"
#include "calib/calibration_file.hpp"
#include "calib/node_fit.hpp"
#include "calib/recording.hpp"
#include "devices/nodes/capture.hpp"
#include "reports/comparison.hpp"

namespace calbench::bench {
using nlohmann::json;
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

json to_json(const Eigen::Vector3d& v) { return json::array({v[0], v[1], v[2]}); }
Eigen::Vector3d from_json(const json& j) { return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>()); }

// One capture from every node, written into the session under `segment`.
struct Captured {
  std::vector<std::size_t> counts;
  double duration_s = 0;
};

Expected<Captured> capture_all(SimBench& b, Session& s, const std::string& segment, const CaptureSpec& spec) {
  Captured out;
  std::vector<devices::nodes::NodeLink*> links;
  for (auto& l : b.links) links.push_back(l.get());
  std::vector<calib::Recording> recs(links.size());
  double first_t = INFINITY, last_t = -INFINITY;
  double captured = 0;
  const double chunk = spec.target_sem_counts ? std::min(spec.seconds, 0.5) : spec.seconds;
  while (true) {
    devices::nodes::CaptureOptions o;
    o.rate_hz = b.options.rate_hz;
    o.samples = static_cast<std::size_t>(std::llround(chunk * b.options.rate_hz));
    auto caps = devices::nodes::capture(links, o, {}, b.clock);
    for (std::size_t i = 0; i < caps.size(); ++i) {
      if (caps[i].error) return tl::unexpected(*caps[i].error);
      for (std::size_t k = 0; k < caps[i].samples.size(); ++k) {
        calib::RecordingRow row;
        row.segment = segment;
        row.t = caps[i].host_s[k];
        for (int a = 0; a < 3; ++a) {
          row.acc[a] = caps[i].samples[k].raw[static_cast<std::size_t>(a)];
          row.gyr[a] = caps[i].samples[k].raw[static_cast<std::size_t>(3 + a)];
        }
        row.temp_c = caps[i].samples[k].temp_centi_c / 100.0;
        first_t = std::min(first_t, row.t);
        last_t = std::max(last_t, row.t);
        recs[i].rows.push_back(row);
      }
    }
    captured += chunk;
    if (!spec.target_sem_counts || captured >= spec.max_seconds) break;
    if (captured < spec.seconds) continue;
    // Adaptive: stop once every channel's standard error of the mean is small enough.
    bool done = true;
    for (const auto& r : recs) {
      const double n = static_cast<double>(r.rows.size());
      for (int ch = 0; ch < 6 && done; ++ch) {
        double m = 0, v = 0;
        for (const auto& row : r.rows) m += ch < 3 ? row.acc[ch] : row.gyr[ch - 3];
        m /= n;
        for (const auto& row : r.rows) {
          const double x = (ch < 3 ? row.acc[ch] : row.gyr[ch - 3]) - m;
          v += x * x;
        }
        done = std::sqrt(v / (n - 1) / n) <= *spec.target_sem_counts;
      }
    }
    if (done) break;
  }
  for (std::size_t i = 0; i < recs.size(); ++i) {
    recs[i].has_gyro = recs[i].has_temp = true;
    std::ostringstream os;
    calib::write_recording_csv(os, recs[i]);
    const auto id = links[i]->identity();
    if (!id) return tl::unexpected(id.error());
    if (auto w = s.write_file(std::filesystem::path("captures") / segment / (id->serial + ".csv"), os.str()); !w)
      return tl::unexpected(w.error());
    out.counts.push_back(recs[i].rows.size());
  }
  out.duration_s = last_t - first_t;
  return out;
}

Eigen::Vector3d random_direction(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
}

Eigen::Vector3d perturb(const Eigen::Vector3d& g, double sd_deg, std::mt19937_64& rng) {
  if (sd_deg <= 0) return g;
  std::normal_distribution<double> n(0, sd_deg / kDeg);
  const Eigen::Vector3d a = g.unitOrthogonal(), c = g.cross(a);
  return (Eigen::AngleAxisd(n(rng), a) * Eigen::AngleAxisd(n(rng), c) * g).normalized();
}

// Stops the table and waits until it rests: every step starts from rest, so a
// resumed run meets the same world as an uninterrupted one.
Expected<void> stop_table(SimBench& b, const Step& st) {
  if (auto r = b.turntable->stop(); !r) return r;
  devices::SettleOptions so;
  so.tolerance_dps = 0.05;
  so.hold = std::chrono::milliseconds(100);
  so.timeout = std::chrono::milliseconds(static_cast<long>(st.settle.timeout_s * 1000));
  auto s = b.turntable->wait_stable(0, so);
  if (!s) return tl::unexpected(s.error());
  return {};
}

Error step_error(const Step& st, const Error& e) {
  return Error{e.kind, fmt::format("ERROR in step '{}' ({}, line {}): {}", st.name, st.kind_name(), st.line, e.message)};
}

}  // namespace

Expected<void> run_steps_unguarded(const Procedure& p, SimBench& b, Session& s, const EventSink& events,
                                   const std::function<bool()>& stop_requested);

Expected<void> run_steps(const Procedure& p, SimBench& b, Session& s, const EventSink& events,
                         const std::function<bool()>& stop_requested) {
  auto r = run_steps_unguarded(p, b, s, events, stop_requested);
  if (!r) {
    // Whatever failed, the table does not keep turning.
    (void)b.turntable->stop();
    (void)s.append({{"event", "error"}, {"message", r.error().message}, {"clock_s", b.clock->now_s()}});
  }
  return r;
}

Expected<void> run_steps_unguarded(const Procedure& p, SimBench& b, Session& s, const EventSink& events,
                                   const std::function<bool()>& stop_requested) {
  const auto done = s.completed_steps();
  if (const auto& j = s.journal(); !j.empty()) {
    // Resume on the virtual clock where the last finished step left it.
    for (auto it = j.rbegin(); it != j.rend(); ++it)
      if ((*it)["event"] == "step_done" && it->contains("clock_s")) {
        b.clock->advance((*it)["clock_s"].get<double>() - b.clock->now_s());
        break;
      }
  }
  const std::size_t total = p.steps.size();
  for (std::size_t i = 0; i < total; ++i) {
    const Step& st = p.steps[i];
    // A pose or spin and its capture are one unit of work: both done, or neither.
    const bool has_capture = i + 1 < total && std::holds_alternative<CaptureStep>(p.steps[i + 1].kind);
    if (done.count(st.name)) {
      if (has_capture) ++i;
      continue;
    }
    if (stop_requested && stop_requested())
      return fail(ErrorKind::bench, fmt::format("interrupted before step '{}' ({} of {}); nothing is lost", st.name, i + 1, total));
    if (events) events({{"event", "step"}, {"index", i + 1}, {"of", total}, {"step", st.name}, {"kind", st.kind_name()},
                        {"clock_s", b.clock->now_s()}});
    b.reseed(i);
    std::mt19937_64 rng(b.options.seed * 104729ull + i);
    json record = {{"event", "step_done"}, {"step", st.name}, {"kind", st.kind_name()}, {"use", st.use == calib::SegmentUse::verify ? "verify" : "fit"}};
    json truth;
    CaptureSpec capture_spec;
    if (has_capture) capture_spec = std::get<CaptureStep>(p.steps[i + 1].kind).capture;
    if (const auto* pose = std::get_if<PoseStep>(&st.kind)) {
      const Eigen::Vector3d commanded = pose->unknown ? random_direction(rng) : pose->gravity;
      const Eigen::Vector3d placed = perturb(commanded, b.options.placement_error_deg, rng);
      b.place(placed, Eigen::Vector3d::Zero());
      // Settled when the inclinometer's spread over a window stays below the
      // threshold for the hold time (two windows in a row: hysteresis).
      const auto window = std::chrono::milliseconds(50);
      const int samples = std::max(4, static_cast<int>(std::lround(st.settle.still_hold_s / 0.05)));
      const double t_start = b.clock->now_s();
      Expected<devices::StableTilt> tilt = fail(ErrorKind::bench, "not read");
      int still = 0;
      while (true) {
        tilt = b.inclinometer->read_stable(samples, window);
        if (!tilt) return tl::unexpected(step_error(st, tilt.error()));
        const double spread = std::max(tilt->std_dev.x_deg.value_or(0), tilt->std_dev.y_deg.value_or(0));
        still = spread <= st.settle.still_std_deg ? still + 1 : 0;
        if (still >= 2) break;
        if (b.clock->now_s() - t_start > st.settle.timeout_s)
          return tl::unexpected(step_error(
              st, Error{ErrorKind::bench, fmt::format("the inclinometer did not settle within {:.0f} s (spread {:.3f}° "
                                                      "against {:.3f}°)", st.settle.timeout_s, spread, st.settle.still_std_deg)}));
      }
      const Eigen::Vector3d measured = tilt_to_gravity(*tilt->mean.x_deg, tilt->mean.y_deg.value_or(0));
      const double miss = std::acos(std::clamp(measured.dot(commanded), -1.0, 1.0)) * kDeg;
      if (!pose->unknown && miss > pose->tolerance_deg)
        return tl::unexpected(step_error(st, Error{ErrorKind::bench, fmt::format("the pose is {:.2f}° from the commanded one "
                                                                                 "(tolerance {:.2f}°)", miss, pose->tolerance_deg)}));
      record["reference"] = pose->unknown ? json{{"static", "unknown"}} : json{{"static", to_json(Eigen::Vector3d(measured))}};
      truth = {{"acc_g", to_json(Eigen::Vector3d(placed))}, {"rate_dps", to_json(Eigen::Vector3d(Eigen::Vector3d::Zero()))}};
    } else if (const auto* spin = std::get_if<SpinStep>(&st.kind)) {
      const Eigen::Vector3d axis = spin->rate_dps.normalized();
      b.place(axis, axis);  // the axis turned about points up
      if (auto r = b.turntable->set_rate(spin->rate_dps.norm()); !r) return tl::unexpected(step_error(st, r.error()));
      devices::SettleOptions so;
      so.tolerance_dps = st.settle.rate_tolerance_dps;
      so.hold = std::chrono::milliseconds(static_cast<long>(st.settle.hold_s * 1000));
      so.timeout = std::chrono::milliseconds(static_cast<long>(st.settle.timeout_s * 1000));
      auto settled = b.turntable->wait_stable(spin->rate_dps.norm(), so);
      if (!settled) return tl::unexpected(step_error(st, settled.error()));
      record["reference"] = {{"rate_dps", to_json(Eigen::Vector3d(axis * settled->rate_dps))}};
      truth = {{"acc_g", to_json(Eigen::Vector3d(axis))}, {"rate_dps", to_json(Eigen::Vector3d(axis * b.turntable_sim->true_rate_dps()))}};
    } else if (const auto* rot = std::get_if<RotateStep>(&st.kind)) {
      const Eigen::Vector3d axis = rot->rate_dps.normalized();
      const double rate = rot->rate_dps.norm();
      b.place(axis, axis);
      if (auto r = b.turntable->set_rate(rate); !r) return tl::unexpected(step_error(st, r.error()));
      devices::SettleOptions so;
      so.tolerance_dps = st.settle.rate_tolerance_dps;
      so.hold = std::chrono::milliseconds(static_cast<long>(st.settle.hold_s * 1000));
      so.timeout = std::chrono::milliseconds(static_cast<long>(st.settle.timeout_s * 1000));
      auto settled = b.turntable->wait_stable(rate, so);
      if (!settled) return tl::unexpected(step_error(st, settled.error()));
      CaptureSpec turns;
      turns.seconds = rot->turns * 360.0 / rate;
      auto cap = capture_all(b, s, st.name, turns);
      if (!cap) return tl::unexpected(step_error(st, cap.error()));
      // The angle turned during the captured stretch: the settled rate over its duration.
      record["reference"] = {{"rotation_deg", to_json(Eigen::Vector3d(axis * settled->rate_dps * cap->duration_s))}};
      record["samples"] = cap->counts;
      truth = {{"acc_g", to_json(Eigen::Vector3d(axis))}, {"rate_dps", to_json(Eigen::Vector3d(axis * b.turntable_sim->true_rate_dps()))}};
      if (auto r = stop_table(b, st); !r) return tl::unexpected(step_error(st, r.error()));
    } else if (const auto* pr = std::get_if<PromptStep>(&st.kind)) {
      if (events) events({{"event", "prompt"}, {"step", st.name}, {"text", pr->text}, {"answered", "simulated operator"}});
    }
    if (std::holds_alternative<PoseStep>(st.kind) || std::holds_alternative<SpinStep>(st.kind)) {
      if (!has_capture)
        return tl::unexpected(step_error(st, Error{ErrorKind::invalid_input, "a pose or spin without a capture after it records nothing"}));
      auto cap = capture_all(b, s, st.name, capture_spec);
      if (!cap) return tl::unexpected(step_error(st, cap.error()));
      record["samples"] = cap->counts;
      if (std::holds_alternative<SpinStep>(st.kind)) {
        if (auto r = stop_table(b, st); !r) return tl::unexpected(step_error(st, r.error()));
      }
    }
    if (!truth.is_null()) record["truth"] = truth;
    record["clock_s"] = b.clock->now_s();
    if (auto a = s.append(record); !a) return a;
    if (has_capture) ++i;
  }
  return {};
}

Expected<std::pair<calib::Recording, calib::References>> node_recording(const Session& s,
                                                                     const devices::nodes::Identity& id) {
  calib::Recording rec;
  rec.source = fmt::format("{}/captures/*/{}.csv", s.dir().string(), id.serial);
  rec.has_gyro = rec.has_temp = true;
  calib::References refs;
  refs.source = (s.dir() / "journal.jsonl").string();
  refs.node.serial = id.serial;
  refs.node.model = id.model;
  refs.node.firmware = id.firmware;
  refs.node.accel_datasheet = id.accel;
  refs.node.gyro_datasheet = id.gyro;
  for (const auto& r : s.journal()) {
    if (r["event"] != "step_done" || !r.contains("reference")) continue;
    const std::string seg = r["step"];
    const auto path = s.dir() / "captures" / seg / (id.serial + ".csv");
    auto text = read_text_file(path);
    if (!text) return tl::unexpected(text.error());
    std::istringstream in(*text);
    auto part = calib::parse_recording_csv(in, path.string());
    if (!part) return tl::unexpected(part.error());
    for (auto& row : part->rows) rec.rows.push_back(row);
    calib::SegmentReference sr;
    sr.name = seg;
    sr.use = r["use"] == "verify" ? calib::SegmentUse::verify : calib::SegmentUse::fit;
    const auto& ref = r["reference"];
    if (ref.contains("static")) {
      sr.kind = ref["static"].is_string() ? calib::ReferenceKind::static_unknown : calib::ReferenceKind::static_known;
      if (ref["static"].is_array()) sr.value = from_json(ref["static"]);
    } else if (ref.contains("rate_dps")) {
      sr.kind = calib::ReferenceKind::rate;
      sr.value = from_json(ref["rate_dps"]);
    } else {
      sr.kind = calib::ReferenceKind::rotation;
      sr.value = from_json(ref["rotation_deg"]);
    }
    refs.segments.push_back(sr);
  }
  return std::pair{std::move(rec), std::move(refs)};
}

Expected<json> finish_run(const Procedure& p, SimBench& b, Session& s, const EventSink& events) {
  std::map<std::string, const Step*> by_name;
  for (const auto& st : p.steps) by_name[st.name] = &st;
  json summary = {{"nodes", json::array()}};
  json truth = json::object();
  const std::string created = s.manifest().value("created", "");
  for (std::size_t i = 0; i < b.links.size(); ++i) {
    auto id = b.links[i]->identity();
    if (!id) return tl::unexpected(id.error());
    auto assembled = node_recording(s, *id);
    if (!assembled) return tl::unexpected(assembled.error());
    auto& [rec, refs] = *assembled;
    json node_truth = json::object();
    for (const auto& r : s.journal())
      if (r["event"] == "step_done" && r.contains("truth")) node_truth[r["step"].get<std::string>()] = r["truth"];
    truth[id->serial] = node_truth;
    auto obs = calib::observe(rec, refs);
    if (!obs) return tl::unexpected(obs.error());
    const auto fit = calib::fit_node(*obs, refs.node, calib::all_methods());
    for (const auto& m : fit.methods) {
      if (!m.fitted_any()) continue;
      const auto file = calib::make_calibration(fit, m, created, {{"session", s.dir().string()}});
      if (auto w = s.write_file(calib::calibration_file_name(id->serial, m.method), calib::to_text(file)); !w)
        return tl::unexpected(w.error());
    }
    // Verdicts: each limit of a step, measured with the recommended method.
    json verdicts = json::array();
    auto scores_of = [&](calib::Sensor sensor) -> const calib::Scores* {
      const auto& rec_method = sensor == calib::Sensor::accel ? fit.accel.method : fit.gyro.method;
      for (const auto& m : fit.methods)
        if (m.method.name() == rec_method) return &(sensor == calib::Sensor::accel ? m.accel.scores : m.gyro.scores);
      return nullptr;
    };
    const auto* acc = scores_of(calib::Sensor::accel);
    const auto* gyr = scores_of(calib::Sensor::gyro);
    for (const auto& [name, st] : by_name) {
      for (const auto& lim : st->limits) {
        std::optional<double> value;
        if (acc && lim.measurement == "tilt_error_deg")
          for (const auto& a : acc->accel) if (a.segment == name) value = a.tilt_error_deg;
        if (gyr && lim.measurement == "rate_error_pct")
          for (const auto& g : gyr->gyro) if (g.segment == name) value = g.rate_error_pct;
        if (gyr && lim.measurement == "drift_deg")
          for (const auto& g : gyr->gyro) if (g.segment == name) value = g.angle_error_deg;
        const bool pass = value && (!lim.min || *value >= *lim.min) && (!lim.max || *value <= *lim.max);
        verdicts.push_back({{"step", name}, {"measurement", lim.measurement}, {"value", value ? json(*value) : json(nullptr)},
                            {"min", lim.min ? json(*lim.min) : json(nullptr)}, {"max", lim.max ? json(*lim.max) : json(nullptr)},
                            {"verdict", !value ? "NOT MEASURED" : pass ? "PASS" : "FAIL"}});
      }
    }
    auto cmp = reports::comparison_json(fit);
    cmp["verdicts"] = verdicts;
    if (auto w = s.write_file(calib::comparison_file_name(id->serial), cmp.dump(2) + "\n"); !w) return tl::unexpected(w.error());
    bool all_pass = true;
    for (const auto& v : verdicts) all_pass &= v["verdict"] != "FAIL";
    summary["nodes"].push_back({{"serial", id->serial}, {"accel", fit.accel.method}, {"gyro", fit.gyro.method},
                                {"verdict", all_pass ? "PASS" : "FAIL"}});
    if (events) events({{"event", "node_done"}, {"serial", id->serial}, {"accel", fit.accel.method}, {"gyro", fit.gyro.method},
                        {"verdict", all_pass ? "PASS" : "FAIL"}});
  }
  if (auto w = s.write_file("truth.json", truth.dump(2) + "\n"); !w) return tl::unexpected(w.error());
  if (auto w = s.write_file("summary.json", summary.dump(2) + "\n"); !w) return tl::unexpected(w.error());
  if (auto f = s.finish(); !f) return tl::unexpected(f.error());
  return summary;
}

}  // namespace calbench::bench

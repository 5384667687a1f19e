#include "bench/engine/engine.hpp"

#include <cmath>
#include <numbers>
#include <sstream>

#include <fmt/format.h>

#include "bench/engine/measurements.hpp"
#include "bench/node_identity.hpp"
#include "bench/engine/progress.hpp"
#include "calib/calibration_file.hpp"
#include "calib/recording.hpp"
#include "devices/nodes/capture.hpp"

namespace calbench::bench {
using nlohmann::json;
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;


// One capture from every node, written into the session under `segment`.
struct Captured {
  std::vector<std::size_t> counts;
  std::vector<std::pair<std::string, Stillness>> stillness;  // per node
  json stats = json::object();  // per serial: capture_stats
  double duration_s = 0;
};

// Adaptive captures stop once every channel's standard error of the mean is below the target.
bool precise_enough(const std::vector<calib::Recording>& recs, double target_sem) {
  for (const auto& r : recs)
    for (int ch = 0; ch < 6; ++ch)
      if (channel_stats(r, ch).std_dev / std::sqrt(static_cast<double>(r.rows.size())) > target_sem) return false;
  return true;
}

using StopFlag = std::function<bool()>;

Error interrupted(const std::string& what) {
  return Error{ErrorKind::bench, fmt::format("interrupted while {}; nothing finished is lost", what)};
}

Expected<Captured> capture_all(Bench& b, Session& s, const std::string& segment, const CaptureSpec& spec,
                               const EventSink& events, const StopFlag& stop) {
  Captured out;
  const auto links = b.links();
  std::vector<calib::Recording> recs(links.size());
  double first_t = INFINITY, last_t = -INFINITY;
  double captured = 0;
  const double chunk = spec.target_sem_counts ? std::min(spec.seconds, 0.5) : spec.seconds;
  const auto clock = b.clock();
  double next_report = clock->now_s() + 1;
  while (true) {
    if (stop && stop()) return tl::unexpected(interrupted("capturing"));
    devices::nodes::CaptureOptions o;
    o.rate_hz = b.rate_hz();
    o.samples = static_cast<std::size_t>(std::llround(chunk * b.rate_hz()));
    // Live readings: about once a second, the first node's raw channels.
    std::size_t in_chunk = 0;
    auto sink = [&](std::size_t node, const devices::nodes::Sample& smp) {
      if (node == 0) ++in_chunk;
      if (!events || node != 0 || clock->now_s() < next_report) return;
      next_report = clock->now_s() + 1;
      events({{"event", "reading"}, {"step", segment}, {"captured_s", captured + static_cast<double>(in_chunk) / b.rate_hz()}, {"node", 0},
              {"raw", json(std::vector<int>(smp.raw.begin(), smp.raw.end()))}, {"clock_s", clock->now_s()}});
    };
    auto caps = devices::nodes::capture(links, o, sink, clock);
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
    if (captured >= spec.seconds && precise_enough(recs, *spec.target_sem_counts)) break;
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
    out.stats[id->serial] = capture_stats(recs[i]);
    out.stillness.emplace_back(id->serial, stillness(recs[i], to_datasheet(id->accel)));
  }
  out.duration_s = last_t - first_t;
  return out;
}

devices::SettleOptions rate_settle(const Step& st, const StopFlag& stop = {}) {
  devices::SettleOptions so;
  so.cancelled = stop;
  so.tolerance_dps = st.settle.rate_tolerance_dps;
  so.hold = std::chrono::milliseconds(static_cast<long>(st.settle.hold_s * 1000));
  so.timeout = std::chrono::milliseconds(static_cast<long>(st.settle.timeout_s * 1000));
  return so;
}

// Stops the table and waits until it rests: every step starts from rest, so a
// resumed run meets the same world as an uninterrupted one.
Expected<void> stop_table(Bench& b, const Step& st) {
  if (auto r = b.turntable().stop(); !r) return r;
  devices::SettleOptions so = rate_settle(st);
  so.tolerance_dps = 0.05;
  so.hold = std::chrono::milliseconds(100);
  auto s = b.turntable().wait_stable(0, so);
  if (!s) return tl::unexpected(s.error());
  return {};
}

Error step_error(const Step& st, const Error& e) {
  return Error{e.kind, fmt::format("ERROR in step '{}' ({}, line {}): {}", st.name, st.kind_name(), st.line, e.message)};
}

struct MeasuredPose {
  Eigen::Vector3d gravity;  // node axes
  devices::StableTilt tilt;
};

// Settled when the inclinometer's spread over a window stays below the
// threshold for the hold time (two windows in a row: hysteresis).
Expected<MeasuredPose> measure_pose(Bench& b, const Step& st, const StopFlag& stop) {
  const auto window = std::chrono::milliseconds(50);
  const int samples = std::max(4, static_cast<int>(std::lround(st.settle.still_hold_s / 0.05)));
  const double t_start = b.clock()->now_s();
  int still = 0;
  while (true) {
    if (stop && stop()) return tl::unexpected(interrupted("the pose was measured"));
    auto tilt = b.inclinometer().read_stable(samples, window);
    if (!tilt) return tl::unexpected(tilt.error());
    const double spread = std::max(tilt->std_dev.x_deg.value_or(0), tilt->std_dev.y_deg.value_or(0));
    still = spread <= st.settle.still_std_deg ? still + 1 : 0;
    if (still >= 2) {
      const Eigen::Vector3d fixture = tilt_to_gravity(*tilt->mean.x_deg, tilt->mean.y_deg.value_or(0));
      return MeasuredPose{b.node_to_fixture().transpose() * fixture, *tilt};
    }
    if (b.clock()->now_s() - t_start > st.settle.timeout_s)
      return fail(ErrorKind::bench, fmt::format("the inclinometer did not settle within {:.0f} s (spread {:.3f}° against {:.3f}°)",
                                                st.settle.timeout_s, spread, st.settle.still_std_deg));
  }
}

// Checks a verify step's capture measurements now, per node, from the journal.
json check_now(const Procedure& p, std::size_t index, Session& s, const std::vector<std::string>& serials) {
  const json records = step_records(s.journal());
  const auto segments = segments_checked(p, index);
  json out = json::object();
  for (const auto& serial : serials) {
    json checks = json::array();
    for (const auto& lim : p.steps[index].limits)
      if (is_capture_measurement(lim.measurement))
        checks.push_back(to_json(verdict(p.steps[index].name, lim, measure(lim.measurement, segments, serial, records, nullptr, nullptr))));
    out[serial] = checks;
  }
  return out;
}

}  // namespace

Expected<void> run_steps_unguarded(const Procedure& p, Bench& b, Session& s, const EventSink& events,
                                   const std::function<bool()>& stop_requested, const std::function<bool()>& abort_now);

Expected<void> run_steps(const Procedure& p, Bench& b, Session& s, const EventSink& events,
                         const std::function<bool()>& stop_requested, const std::function<bool()>& abort_now) {
  auto r = run_steps_unguarded(p, b, s, events, stop_requested, abort_now);
  if (!r) {
    // Whatever failed, the table does not keep turning.
    (void)b.turntable().stop();
    (void)s.append({{"event", "error"}, {"message", r.error().message}, {"clock_s", b.clock()->now_s()}});
  }
  return r;
}

Expected<void> run_steps_unguarded(const Procedure& p, Bench& b, Session& s, const EventSink& events,
                                   const std::function<bool()>& stop_requested, const std::function<bool()>& abort_now) {
  const auto done = s.completed_steps();
  if (const auto& j = s.journal(); !j.empty()) {
    // Resume where the last finished step left the clock (simulated benches).
    for (auto it = j.rbegin(); it != j.rend(); ++it)
      if ((*it)["event"] == "step_done" && it->contains("clock_s")) {
        b.resume_at((*it)["clock_s"].get<double>());
        break;
      }
  }
  std::vector<std::string> serials;
  for (auto* l : b.links()) {
    auto id = l->identity();
    if (!id) return tl::unexpected(id.error());
    serials.push_back(id->serial);
  }
  const auto clock = b.clock();
  const std::size_t total = p.steps.size();
  Progress progress(p, clock->now_s());
  for (std::size_t i = 0; i < total; ++i)
    if (done.count(p.steps[i].name)) {
      progress.skip(i);
      if (i + 1 < total && std::holds_alternative<CaptureStep>(p.steps[i + 1].kind)) progress.skip(i + 1);
    }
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
    if (events)
      events({{"event", "step"}, {"index", i + 1}, {"of", total}, {"step", st.name}, {"kind", st.kind_name()},
              {"clock_s", clock->now_s()}, {"elapsed_s", progress.elapsed_s(clock->now_s())},
              {"eta_s", progress.eta_s(clock->now_s())}});
    b.begin_step(i);
    // A prompt just before a step that places the bracket is shown with that
    // placement (one question, and asked again on resume if that step is not done).
    const auto places = [](const Step& x) {
      return std::holds_alternative<PoseStep>(x.kind) || std::holds_alternative<SpinStep>(x.kind) ||
             std::holds_alternative<RotateStep>(x.kind);
    };
    const std::string instruction = i > 0 && std::holds_alternative<PromptStep>(p.steps[i - 1].kind)
                                        ? std::get<PromptStep>(p.steps[i - 1].kind).text : "";
    json record = {{"event", "step_done"}, {"step", st.name}, {"kind", st.kind_name()},
                   {"use", st.use == calib::SegmentUse::verify ? "verify" : "fit"}};
    std::optional<json> truth;
    CaptureSpec capture_spec;
    if (has_capture) capture_spec = std::get<CaptureStep>(p.steps[i + 1].kind).capture;
    auto capture_into_record = [&](const CaptureSpec& spec) -> Expected<Captured> {
      auto cap = capture_all(b, s, st.name, spec, events, abort_now);
      if (!cap) return tl::unexpected(step_error(st, cap.error()));
      record["samples"] = cap->counts;
      record["stats"] = cap->stats;
      return cap;
    };
    if (const auto* pose = std::get_if<PoseStep>(&st.kind)) {
      Placement where{st.name, pose->gravity, Eigen::Vector3d::Zero(), pose->unknown, pose->motorised, instruction, ""};
      // A technician may miss a pose: a real bench asks again (three tries); the simulated operator does not.
      const int tries = b.simulated() ? 1 : 3;
      Expected<MeasuredPose> measured = fail(ErrorKind::bench, "not measured");
      for (int attempt = 1;; ++attempt) {
        if (auto r = b.place(where); !r) return tl::unexpected(step_error(st, r.error()));
        measured = measure_pose(b, st, abort_now);
        if (!measured) return tl::unexpected(step_error(st, measured.error()));
        if (events)
          events({{"event", "reading"}, {"step", st.name}, {"inclinometer_x_deg", *measured->tilt.mean.x_deg},
                  {"inclinometer_y_deg", measured->tilt.mean.y_deg.value_or(0)}, {"clock_s", clock->now_s()}});
        const double miss = std::acos(std::clamp(measured->gravity.dot(pose->gravity.normalized()), -1.0, 1.0)) * kDeg;
        if (pose->unknown || miss <= pose->tolerance_deg) break;
        where.correction = fmt::format("the bracket is {:.2f}° from the wanted pose (tolerance {:.2f}°); adjust it", miss,
                                       pose->tolerance_deg);
        if (attempt >= tries) return tl::unexpected(step_error(st, Error{ErrorKind::bench, "the pose is not reached: " + where.correction}));
      }
      if (!has_capture)
        return tl::unexpected(step_error(st, Error{ErrorKind::invalid_input, "a pose without a capture after it records nothing"}));
      // The nodes must keep still through the capture too: a bracket that was
      // bumped is measured and captured again, until the settle timeout.
      const double t_still = clock->now_s();
      int recaptures = 0;
      while (true) {
        auto cap = capture_into_record(capture_spec);
        if (!cap) return tl::unexpected(cap.error());
        const std::pair<std::string, Stillness>* worst = nullptr;
        for (const auto& n : cap->stillness)
          if (n.second.moved_deg > st.settle.still_std_deg + n.second.noise_deg && (!worst || n.second.moved_deg > worst->second.moved_deg))
            worst = &n;
        if (!worst) break;
        if (clock->now_s() - t_still > st.settle.timeout_s)
          return tl::unexpected(step_error(
              st, Error{ErrorKind::bench, fmt::format("node {} did not keep still: its gravity moved {:.3f}° during the capture "
                                                      "(allowed {:.3f}° + {:.3f}° of noise) for {:.0f} s", worst->first,
                                                      worst->second.moved_deg, st.settle.still_std_deg, worst->second.noise_deg,
                                                      st.settle.timeout_s)}));
        if (events) events({{"event", "moved"}, {"step", st.name}, {"serial", worst->first}, {"moved_deg", worst->second.moved_deg}});
        ++recaptures;
        measured = measure_pose(b, st, abort_now);
        if (!measured) return tl::unexpected(step_error(st, measured.error()));
      }
      if (recaptures) record["recaptures"] = recaptures;
      const auto& tilt = measured->tilt;
      record["reference"] = pose->unknown ? json{{"static", "unknown"}} : json{{"static", calib::vector_json(measured->gravity)}};
      record["inclinometer_std_deg"] = std::max(tilt.std_dev.x_deg.value_or(0), tilt.std_dev.y_deg.value_or(0));
      truth = b.truth_now();
    } else if (std::holds_alternative<SpinStep>(st.kind) || std::holds_alternative<RotateStep>(st.kind)) {
      const auto* spin = std::get_if<SpinStep>(&st.kind);
      const auto* rot = std::get_if<RotateStep>(&st.kind);
      const Eigen::Vector3d rate_v = spin ? spin->rate_dps : rot->rate_dps;
      // The node axis turned about points up, its positive end (so a
      // spin and its reverse share one mounting); the table's signed rate
      // gives the direction.
      Eigen::Vector3d axis = rate_v.normalized();
      int major = 0;
      axis.cwiseAbs().maxCoeff(&major);
      if (axis[major] < 0) axis = -axis;
      const double table_rate = rate_v.dot(axis);
      Placement where{st.name, axis, axis, false, false, instruction, ""};
      if (auto r = b.place(where); !r) return tl::unexpected(step_error(st, r.error()));
      if (auto r = b.turntable().set_rate(table_rate); !r) return tl::unexpected(step_error(st, r.error()));
      auto settled = b.turntable().wait_stable(table_rate, rate_settle(st, abort_now));
      if (!settled) return tl::unexpected(step_error(st, settled.error()));
      if (events)
        events({{"event", "reading"}, {"step", st.name}, {"table_dps", settled->rate_dps}, {"clock_s", clock->now_s()}});
      if (spin) {
        if (!has_capture)
          return tl::unexpected(step_error(st, Error{ErrorKind::invalid_input, "a spin without a capture after it records nothing"}));
        record["reference"] = {{"rate_dps", calib::vector_json(Eigen::Vector3d(axis * settled->rate_dps))}};
        if (auto cap = capture_into_record(capture_spec); !cap) return tl::unexpected(cap.error());
      } else {
        CaptureSpec turns;
        turns.seconds = std::abs(rot->turns) * 360.0 / rate_v.norm();
        auto cap = capture_into_record(turns);
        if (!cap) return tl::unexpected(cap.error());
        // The angle turned during the captured stretch: the settled rate over its duration.
        record["reference"] = {{"rotation_deg", calib::vector_json(Eigen::Vector3d(axis * settled->rate_dps * cap->duration_s))}};
      }
      truth = b.truth_now();
      if (auto r = stop_table(b, st); !r) return tl::unexpected(step_error(st, r.error()));
    } else if (const auto* pr = std::get_if<PromptStep>(&st.kind)) {
      if (events) events({{"event", "prompt"}, {"step", st.name}, {"text", pr->text}, {"simulated", b.simulated()}});
      if (i + 1 >= total || !places(p.steps[i + 1]))
        if (auto r = b.prompt(st.name, pr->text); !r) return tl::unexpected(step_error(st, r.error()));
    } else if (std::holds_alternative<VerifyStep>(st.kind)) {
      const json checks = check_now(p, i, s, serials);
      record["checks"] = checks;
      if (events) events({{"event", "verify"}, {"step", st.name}, {"text", std::get<VerifyStep>(st.kind).text}, {"checks", checks}});
    } else if (std::holds_alternative<CaptureStep>(st.kind)) {
      return tl::unexpected(step_error(st, Error{ErrorKind::invalid_input, "a capture must follow a pose or a spin"}));
    }
    if (truth) record["truth"] = *truth;
    record["clock_s"] = clock->now_s();
    if (auto a = s.append(record); !a) return a;
    progress.done(i);
    if (has_capture) progress.done(++i);
  }
  return {};
}

}  // namespace calbench::bench

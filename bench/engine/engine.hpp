#pragma once
// The procedure engine: runs a procedure's steps on a bench (bench.hpp: the
// simulated one or a real one, the engine does not know which) into a session,
// journaling each finished step, and at the end fits every method per node
// and sensor and writes the calibration files, the comparison, the verdicts
// and — on a simulated bench — the truth.
//
// Outcomes are kept apart as in OpenHTF: a node outside a step's limits is a
// FAIL for that node; a bench that cannot do a step (an instrument error, a
// pose not reached, a rate that never settles) is an ERROR that stops the run
// with the turntable stopped, and the session can be resumed.
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "bench/engine/bench.hpp"
#include "bench/engine/run_events.hpp"
#include "bench/engine/run_records.hpp"
#include "bench/procedure/procedure.hpp"
#include "bench/session/manifest.hpp"
#include "bench/session/session.hpp"
#include "calib/recording.hpp"
#include "calib/references.hpp"
#include "devices/nodes/protocol.hpp"

namespace calbench::bench {

// What differs between benches and runs is an option, not a branch.
struct RunOptions {
  // A technician may miss a pose: asked again with how far it missed, this
  // many placements in all before the step is an ERROR.
  int pose_attempts = 3;
  std::optional<std::string> validate() const;
};

// Runs the steps the session's journal does not yet have. When `abort_now`
// turns true (a second Ctrl-C, SIGTERM), the step under way ends at once — its
// waits for the table, the inclinometer and the capture stop — and the run
// ends as below; the step is redone on resume. When `stop_requested`
// turns true (Ctrl-C), the run ends after the current step with the table
// stopped and an `interrupted` error; the session resumes from there.
Expected<void> run_steps(const Procedure& procedure, Bench& bench, Session& session, const EventSink& events,
                         const std::function<bool()>& stop_requested = {}, const std::function<bool()>& abort_now = {},
                         const RunOptions& options = {});
// One node's recording and references, assembled from the session's captures and journal.
Expected<std::pair<calib::Recording, calib::References>> node_recording(const Session& session,
                                                                        const ManifestNode& node);
// Fits, writes calibration files, comparisons with verdicts, summary.json and (simulated) truth.json;
// finishes the session.
Expected<RunSummary> finish_run(const Procedure& procedure, Session& session, const EventSink& events);

}  // namespace calbench::bench

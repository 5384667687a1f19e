#include "serve/station.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <chrono>

#include "bench/engine/engine.hpp"
#include "bench/engine/run_records.hpp"
#include "bench/simulated_nodes.hpp"
#include "core/heap.hpp"
#include "serve/security.hpp"

namespace calbench::serve {
namespace fs = std::filesystem;

std::optional<std::string> StationOptions::validate() const {
  if (sessions.empty()) return "the sessions folder is empty";
  if (auto a = AllowedFiles::make(bench_file, bench_folders); !a) return a.error().message;
  return std::nullopt;
}

namespace {

// What the page may be told of an error: never the text of a file it named.
Error for_page(const Error& e) {
  return Error{e.kind, e.unquoted.value_or(e.message)};
}

}  // namespace

std::optional<std::string> StartRequest::validate() const {
  if (procedure.empty()) return "choose a procedure";
  if (bench_file.size() > 4096) return "the bench file's path is longer than 4096 characters";
  if (nodes < 0 || nodes > bench::kMaxSimulatedNodes)
    return fmt::format("nodes must be 1-{} (0: the bench file's own), not {}", bench::kMaxSimulatedNodes, nodes);
  if (operator_name.size() > 100) return "the operator's name is longer than 100 characters";
  if (sim_as.size() > 200) return "what the simulated nodes are ('as') is longer than 200 characters";
  return std::nullopt;
}

Station::Station(StationOptions options, EventHub& hub)
    : options_(std::move(options)),
      allowed_(AllowedFiles::make(options_.bench_file, options_.bench_folders).value_or(AllowedFiles{})),
      hub_(hub) {}

Station::~Station() {
  stop();
}

Expected<std::shared_ptr<WebOperator>> Station::claim_bench() {
  if (running_)
    return fail(ErrorKind::bench, fmt::format("a run holds the bench: session {} (open it from Sessions)", session_));
  if (thread_.joinable()) thread_.join();  // the last run's thread, which has ended
  return std::make_shared<WebOperator>(hub_);
}

Expected<nlohmann::json> Station::plan(const std::string& procedure, const std::optional<std::string>& bench_file,
                                       int nodes) const {
  auto proc_path = allowed_.procedure(procedure);
  if (!proc_path) return tl::unexpected(proc_path.error());
  auto bench_path = allowed_.bench(bench_file.value_or(options_.bench_file));
  if (!bench_path) return tl::unexpected(bench_path.error());
  bench::RunRequest r;
  r.procedure = *proc_path;
  r.bench_file = *bench_path;
  r.nodes = nodes;
  auto proc = bench::load_procedure(r.procedure);
  if (!proc) return tl::unexpected(for_page(proc.error()));
  auto assumptions = bench::plan_assumptions(r);
  if (!assumptions) return tl::unexpected(for_page(assumptions.error()));
  const auto p = bench::plan_procedure(proc->first, *assumptions);
  return nlohmann::json{{"procedure", proc->first.name},
                        {"steps", p.steps.size()},
                        {"bench_s", p.bench_s},
                        {"operator_s", p.placements * assumptions->operator_placement_s},
                        {"placements", p.placements},
                        {"nodes", assumptions->nodes},
                        {"per_node_s", p.bench_s / assumptions->nodes}};
}

Expected<std::string> Station::start(const StartRequest& request) {
  if (auto bad = request.validate()) return fail(ErrorKind::invalid_input, *bad);
  // Refused before anything is opened: a file the operator did not allow.
  auto proc_path = allowed_.procedure(request.procedure);
  if (!proc_path) return tl::unexpected(proc_path.error());
  auto bench_path = allowed_.bench(request.use_bench_file ? request.bench_file : options_.bench_file);
  if (!bench_path) return tl::unexpected(bench_path.error());
  std::lock_guard starting(starting_);
  auto claimed = claim_bench();
  if (!claimed) return tl::unexpected(claimed.error());
  auto op = *claimed;
  bench::RunRequest r;
  r.procedure = *proc_path;
  r.bench_file = *bench_path;
  r.seed = request.seed;
  r.nodes = r.bench_file.empty() && request.nodes == 0 ? 4 : request.nodes;
  r.sim_as = request.sim_as;
  r.op = op;
  r.attended_sim = true;
  r.operator_name = request.operator_name.empty() ? options_.store.operator_name : request.operator_name;
  // sessions/<procedure>-<UTC time>, as `calbench run` names it; a second start in the same second gets -2.
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  const auto stem = fmt::format("{}-{:%Y%m%d-%H%M%S}", fs::path(request.procedure).stem().string(), fmt::gmtime(now));
  fs::path out = options_.sessions / stem;
  for (int k = 2; fs::exists(out); ++k) out = options_.sessions / fmt::format("{}-{}", stem, k);
  r.out = out.string();
  std::error_code ec;
  fs::create_directories(options_.sessions, ec);
  return launch(bench::start_run(r), op,
                {{"event", "run_started"},
                 {"session", out.filename().string()},
                 {"procedure", request.procedure},
                 {"bench", r.bench_file.empty() ? "simulated" : r.bench_file},
                 {"nodes", r.nodes}});
}

Expected<std::string> Station::resume(const std::string& session_name) {
  if (!is_session_name(session_name))
    return fail(ErrorKind::invalid_input, fmt::format("'{}' is not a session of this station", session_name));
  std::lock_guard starting(starting_);
  auto claimed = claim_bench();
  if (!claimed) return tl::unexpected(claimed.error());
  auto op = *claimed;
  return launch(bench::prepare_resume(options_.sessions / session_name, op, true), op,
                {{"event", "run_started"}, {"session", session_name}, {"resumed", true}});
}

Expected<std::string> Station::launch(Expected<bench::PreparedRun> prepared, std::shared_ptr<WebOperator> op,
                                      const nlohmann::json& started) {
  if (!prepared) return tl::unexpected(for_page(prepared.error()));
  auto run = std::make_shared<bench::PreparedRun>(std::move(*prepared));
  bench::Bench& b = *run->bench;
  // While a pose is asked the page shows how far the bracket is from it: the
  // inclinometer on a real bench; the simulated world's own gravity on the
  // simulated one (reading its inclinometer would draw from its noise stream
  // and change the run).
  std::function<std::optional<Eigen::Vector2d>()> tilt;
  const Eigen::Matrix3d r = b.node_to_fixture();
  if (auto* sim = b.simulation()) {
    tilt = [sim, r]() -> std::optional<Eigen::Vector2d> {
      const auto truth = sim->truth_now();
      if (truth.rate_dps.squaredNorm() > 0 || truth.acc_g.squaredNorm() == 0) return std::nullopt;
      double x = 0, y = 0;
      bench::gravity_to_tilt((r * truth.acc_g).normalized(), x, y);
      return Eigen::Vector2d(x, y);
    };
  } else {
    tilt = [&b]() -> std::optional<Eigen::Vector2d> {
      auto t = b.inclinometer().read_stable(1, std::chrono::milliseconds(0));
      if (!t || !t->mean.x_deg || !t->mean.y_deg) return std::nullopt;
      return Eigen::Vector2d(*t->mean.x_deg, *t->mean.y_deg);
    };
  }
  op->set_bench(r, tilt);
  {
    std::lock_guard lock(m_);
    op_ = op;
    session_ = run->session.dir().filename().string();
    abort_ = false;
    running_ = true;
  }
  hub_.start_run();
  auto first = started;
  first["session"] = session_;
  first["serials"] = run->session.serials();
  if (!run->recovery_note.empty()) first["note"] = run->recovery_note;
  hub_.publish(first);
  thread_ = std::thread([this, run] {
    const auto events = [this](const bench::RunEvent& e) { hub_.publish(bench::to_json(e)); };
    const auto outcome = bench::run_to_end(
        *run, events, [] { return false; }, [this] { return abort_.load(); }, options_.store);
    const char* end = outcome.end == bench::RunOutcome::End::finished      ? "finished"
                      : outcome.end == bench::RunOutcome::End::interrupted ? "interrupted"
                                                                           : "error";
    nlohmann::json done = {{"event", "run_ended"}, {"session", run->session.dir().filename().string()}, {"end", end}};
    if (!outcome.message.empty()) done["message"] = outcome.message;
    // The bench (its ports and the session lock) is let go before anyone may start again.
    run->bench.reset();
    core::give_back_free_memory();  // what the run and its fits took
    hub_.publish(done);
    running_ = false;
  });
  return session_;
}

Expected<void> Station::answer(const std::string& step, Answer a) {
  std::lock_guard lock(m_);
  if (!running_ || !op_ || !op_->answer(step, a))
    return fail(ErrorKind::invalid_input, fmt::format("nothing asks about step '{}' now", step));
  return {};
}

void Station::interrupt() {
  std::lock_guard lock(m_);
  if (!running_) return;
  abort_ = true;
  if (op_) op_->cancel();
}

void Station::stop() {
  std::lock_guard starting(starting_);  // a start under way has launched its run, or failed
  interrupt();
  if (thread_.joinable()) thread_.join();
}

bool Station::running() const {
  return running_;
}

nlohmann::json Station::state() const {
  std::lock_guard lock(m_);
  nlohmann::json s = {{"running", running_.load()},
                      {"session", session_},
                      {"bench", options_.bench_file.empty() ? "simulated" : options_.bench_file}};
  if (op_)
    if (auto w = op_->waiting_on()) s["asking"] = *w;
  return s;
}

}  // namespace calbench::serve

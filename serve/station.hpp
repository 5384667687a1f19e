#pragma once
// One bench's station: at most one run at a time, on its own thread, its
// events into the hub, its questions through the page's operator. The HTTP
// layer (http_server.hpp) only calls these; the run is the engine's, ended
// through bench::run_to_end exactly as `calbench run` ends it, so a run from
// the page and one from the command line give the same files.
//
// Closing or reloading a page never touches the run. `stop()` (Ctrl-C on the
// server) ends the step under way at once, stops the table and waits for the
// run's thread; the session resumes later, from the page or `calbench resume`.
#include <atomic>
#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "bench/run_session.hpp"
#include "bench/store_use.hpp"
#include "serve/allowed_files.hpp"
#include "serve/event_hub.hpp"
#include "serve/web_operator.hpp"

namespace calbench::serve {

struct StationOptions {
  std::string bench_file;  // empty: the simulated bench
  // --benches: folders whose bench and procedure files a page may start with (allowed_files.hpp).
  std::vector<std::string> bench_folders;
  std::filesystem::path sessions = "sessions";
  bench::StoreOptions store;
  std::optional<std::string> validate() const;
};

struct StartRequest {
  std::string procedure = "quick";
  // The bench file when use_bench_file ("": the simulated bench); else the
  // station's own (--bench, or the simulated bench without it).
  bool use_bench_file = false;
  std::string bench_file;
  int nodes = 4;       // the simulated bench's nodes (with a bench file: 0, its own)
  std::string sim_as;  // what they are (bench/simulated_nodes.hpp: "usb:1,mavlink2:1"); "" all USB
  std::uint64_t seed = 1;
  std::string operator_name;
  std::optional<std::string> validate() const;
};

class Station {
 public:
  Station(StationOptions options, EventHub& hub);
  ~Station();  // stops a run under way
  Station(const Station&) = delete;
  Station& operator=(const Station&) = delete;

  // Starts a run; its session's name, or why not (a run holds the bench, a
  // bad procedure, an instrument that does not answer: before anything moves).
  // The files named must be ones the station allows (allowed_files.hpp), and
  // no error quotes their text (Error::unquoted).
  Expected<std::string> start(const StartRequest& request);
  // `run --plan`'s estimate for the page: {procedure, steps, bench_s, placements, nodes, per_node_s}.
  // `bench_file` nullopt: the station's own.
  Expected<nlohmann::json> plan(const std::string& procedure, const std::optional<std::string>& bench_file,
                                int nodes) const;
  const AllowedFiles& allowed() const { return allowed_; }
  // Resumes an interrupted session of the sessions folder.
  Expected<std::string> resume(const std::string& session_name);
  // The page's answer to the question of `step`.
  Expected<void> answer(const std::string& step, Answer a);
  // Ends the step under way at once (the table stopped); the session resumes.
  void interrupt();
  // interrupt(), then waits for the run's thread.
  void stop();
  bool running() const;
  // {"running", "session", "asking", "bench"}; never waits for a start under way.
  nlohmann::json state() const;
  const StationOptions& options() const { return options_; }

 private:
  Expected<std::string> launch(Expected<bench::PreparedRun> prepared, std::shared_ptr<WebOperator> op,
                               const nlohmann::json& started);
  // Under m_: refused while a run holds the bench; else the last run's thread
  // joined and a new operator for the next.
  Expected<std::shared_ptr<WebOperator>> claim_bench();

  StationOptions options_;
  AllowedFiles allowed_;
  EventHub& hub_;
  std::mutex starting_;   // one start or resume at a time (opening a bench may take seconds)
  mutable std::mutex m_;  // the fields below: held only briefly, so state() answers at once
  std::thread thread_;
  std::atomic<bool> running_{false}, abort_{false};
  std::shared_ptr<WebOperator> op_;
  std::string session_;
};

}  // namespace calbench::serve

// calbench run / calbench resume: a procedure on a bench (simulated, or a bench file's), into a session.
#include <fmt/chrono.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>

#include "bench/benchfile/bench_file.hpp"
#include "bench/commands.hpp"
#include "bench/data_files.hpp"
#include "bench/engine/engine.hpp"
#include "bench/engine/operator.hpp"
#include "bench/engine/real_bench.hpp"
#include "bench/engine/sim_bench.hpp"
#include "bench/node_identity.hpp"
#include "bench/session/manifest.hpp"
#include "calib/calibration_file.hpp"
#include "core/atomic_file.hpp"
#include "core/sha256.hpp"
#include "core/text.hpp"
#include "core/version.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

Expected<std::pair<Procedure, std::string>> load_procedure(const std::string& name_or_path) {
  fs::path path = name_or_path;
  if (path.extension() != ".yaml" && name_or_path.find('/') == std::string::npos) {
    auto found = find_data_file(DataKind::procedures, name_or_path);
    if (!found) return tl::unexpected(found.error());
    path = *found;
  }
  auto text = core::read_text_file(path);
  if (!text)
    return fail(ErrorKind::invalid_input, fmt::format("no procedure '{}': {}", name_or_path, text.error().message));
  auto p = parse_procedure(*text, path.string());
  if (!p) return tl::unexpected(p.error());
  return std::pair{*p, core::sha256_hex(*text)};
}

std::string clock_text(double s) {
  const auto t = static_cast<long>(std::lround(std::max(0.0, s)));
  return t >= 3600 ? fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
                   : fmt::format("{}:{:02}", t / 60, t % 60);
}

// Progress for people (a status line on a terminal, plain lines otherwise) or
// one JSON event per line.
EventSink printer(bool as_json, bool simulated) {
  const bool tty = !as_json && isatty(STDOUT_FILENO);
  return [as_json, simulated, tty](const json& e) {
    if (as_json) {
      std::cout << e.dump() << std::endl;
      return;
    }
    const std::string ev = e["event"];
    if (ev == "step") {
      std::cout << fmt::format("{}[{}/{}] {} {} — elapsed {}, ETA {}{}\n", tty ? "\r\033[K" : "", e["index"].get<int>(),
                               e["of"].get<int>(), e["kind"].get<std::string>(), e["step"].get<std::string>(),
                               clock_text(e["elapsed_s"].get<double>()), clock_text(e["eta_s"].get<double>()),
                               simulated ? " (simulated time)" : "");
    } else if (ev == "reading") {
      std::string text;
      if (e.contains("inclinometer_x_deg"))
        text = fmt::format("inclinometer x {:.3f}°, y {:.3f}°", e["inclinometer_x_deg"].get<double>(),
                           e["inclinometer_y_deg"].get<double>());
      else if (e.contains("table_dps"))
        text = fmt::format("turntable {:.3f} °/s, settled", e["table_dps"].get<double>());
      else if (tty)
        text = fmt::format("capturing {:.1f} s — node 1 raw {}", e["captured_s"].get<double>(), e["raw"].dump());
      if (text.empty()) return;
      if (tty)
        std::cout << "\r\033[K    " << text << std::flush;
      else
        std::cout << "    " << text << "\n";
    } else if (ev == "prompt") {
      if (simulated)
        std::cout << fmt::format("{}    operator: {} (the simulated operator does it)\n", tty ? "\r\033[K" : "",
                                 e["text"].get<std::string>());
    } else if (ev == "verify") {
      for (const auto& [serial, checks] : e["checks"].items())
        for (const auto& c : checks)
          std::cout << fmt::format(
              "{}    check {} on {}: {} = {} → {}\n", tty ? "\r\033[K" : "", e["step"].get<std::string>(), serial,
              c["measurement"].get<std::string>(),
              c["value"].is_null() ? "not measured" : fmt::format("{:.4g}", c["value"].get<double>()),
              c["verdict"].get<std::string>());
    } else if (ev == "moved") {
      std::cout << fmt::format(
          "{}    node {} moved {:.3f}° during the capture: measuring the pose and capturing again\n",
          tty ? "\r\033[K" : "", e["serial"].get<std::string>(), e["moved_deg"].get<double>());
    } else if (ev == "node_done") {
      std::cout << fmt::format("{}node {}: {} — accelerometer {}, gyroscope {}\n", tty ? "\r\033[K" : "",
                               e["serial"].get<std::string>(), e["verdict"].get<std::string>(),
                               e["accel"].get<std::string>(), e["gyro"].get<std::string>());
    }
    std::cout << std::flush;
  };
}

// Ctrl-C once: the run ends after the step under way. Ctrl-C again, or
// SIGTERM (a service being stopped): the step under way ends now.
volatile std::sig_atomic_t g_interrupts = 0;
volatile std::sig_atomic_t g_terminated = 0;
extern "C" void on_interrupt(int sig) {
  g_interrupts = g_interrupts + 1;
  if (sig == SIGTERM) g_terminated = 1;
}

int execute(const Procedure& proc, Bench& bench, Session& session, bool as_json) {
  const auto events = printer(as_json, bench.simulation() != nullptr);
  g_interrupts = 0;
  g_terminated = 0;
  struct sigaction sa {
  }, old_int{}, old_term{};
  sa.sa_handler = on_interrupt;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_int);
  sigaction(SIGTERM, &sa, &old_term);
  auto r = run_steps(
      proc, bench, session, events, [] { return g_interrupts != 0; },
      [] { return g_interrupts > 1 || g_terminated != 0; });
  sigaction(SIGINT, &old_int, nullptr);
  sigaction(SIGTERM, &old_term, nullptr);
  if (!r) {
    spdlog::error("{}", r.error().message);
    spdlog::error("the turntable is stopped; continue with `calbench resume {}`", session.dir().string());
    return 1;
  }
  auto summary = finish_run(proc, bench, session, events);
  if (!summary) {
    spdlog::error("{}", summary.error().message);
    return 1;
  }
  if (as_json)
    std::cout << json{{"event", "finished"}, {"session", session.dir().string()}, {"summary", *summary}}.dump() << "\n";
  else
    std::cout << fmt::format(
        "session {0} finished: calibration files per node are in it; see them with "
        "`calbench report {0} --html {0}.report.html`\n",
        session.dir().string());
  return 0;
}

SimBenchOptions sim_options(const SessionManifest& m) {
  SimBenchOptions o;
  o.seed = m.bench.seed;
  o.nodes = m.bench.nodes;
  o.rate_hz = m.bench.rate_hz;
  o.inclinometer = m.bench.inclinometer;
  o.turntable = m.bench.turntable;
  return o;
}

Expected<std::pair<BenchFile, std::string>> load_bench_file(const std::string& path) {
  auto text = core::read_text_file(path);
  if (!text) return fail(ErrorKind::invalid_input, fmt::format("no bench file '{}': {}", path, text.error().message));
  auto b = parse_bench_file(*text, path);
  if (!b) return tl::unexpected(b.error());
  return std::pair{*b, core::sha256_hex(*text)};
}

std::shared_ptr<Operator> make_operator(bool yes, bool as_json) {
  if (yes) return std::make_shared<UnattendedOperator>();
  return std::make_shared<TerminalOperator>(std::cin, std::cout, as_json);
}

Expected<std::vector<ManifestNode>> node_manifest(Bench& bench) {
  std::vector<ManifestNode> nodes;
  for (auto* l : bench.links()) {
    auto id = l->identity();
    if (!id) return tl::unexpected(id.error());
    nodes.push_back({id->serial, id->model, id->firmware, to_datasheet(id->accel), to_datasheet(id->gyro)});
  }
  return nodes;
}

Expected<SessionManifest> read_manifest(const Session& session) {
  return manifest_from_json(session.manifest(), (session.dir() / "manifest.json").string());
}

}  // namespace

Runner add_run_command(CLI::App& app) {
  struct Args {
    std::string procedure = "paper", out, bench_file;
    std::uint64_t seed = 1;
    int nodes = 4, rate = 200;
    bool json = false, yes = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd =
      app.add_subcommand("run", "run a procedure on the simulated bench, or on a real one (--bench), into a session");
  cmd->add_option("procedure", a->procedure, "procedure name (fixtures/procedures) or YAML file")->default_val("paper");
  auto* bench_opt = cmd->add_option("--bench", a->bench_file,
                                    "bench file (docs/bench-file.md): real instruments and USB nodes in real time; "
                                    "without it, the simulated bench");
  cmd->add_option("--out", a->out, "session folder (default: sessions/<procedure>-<time>)");
  // A real bench has no seed and its nodes are the ones connected.
  cmd->add_option("--seed", a->seed, "seed of the simulated world")->default_val(1)->excludes(bench_opt);
  cmd->add_option("--nodes", a->nodes, "simulated nodes in the bracket")
      ->default_val(4)
      ->check(CLI::Range(1, 32))
      ->excludes(bench_opt);
  cmd->add_option("--rate", a->rate, "node sample rate, Hz")->default_val(200)->check(CLI::Range(10, 2000));
  cmd->add_flag("--json", a->json,
                "one JSON event per line (operator questions too; answer each with a line on stdin)");
  cmd->add_flag("--yes", a->yes,
                "answer every operator question at once: unattended motorised benches (the instruments "
                "still check every pose)");
  cmd->footer(
      "The simulated bench runs on simulated time: Modbus instruments on loopback through the real "
      "drivers, simulated nodes in the bracket. With --bench, the bench file's instruments and the USB "
      "nodes run in real time and the operator is asked to place the bracket (Enter when done, a to abort). "
      "Ctrl-C ends the run after the step under way with the turntable stopped (Ctrl-C again, or SIGTERM: at once); "
      "`calbench resume` goes on. "
      "The session folder holds the manifest, the journal, the raw captures, calibration files per node "
      "and method, comparisons (with PASS/FAIL per limit) and, simulated, truth.json.");
  return [a] {
    // Everything is checked before anything moves.
    auto proc = load_procedure(a->procedure);
    if (!proc) {
      spdlog::error("{}", proc.error().message);
      return 1;
    }
    std::unique_ptr<Bench> bench;
    SessionManifest manifest;
    if (!a->bench_file.empty()) {
      auto bf = load_bench_file(a->bench_file);
      if (!bf) {
        spdlog::error("{}", bf.error().message);
        return 1;
      }
      RealBenchOptions ro;
      ro.rate_hz = a->rate;
      auto rb = RealBench::open(bf->first, ro, make_operator(a->yes, a->json), core::real_clock());
      if (!rb) {
        spdlog::error("{}", rb.error().message);
        return 1;
      }
      bench = std::move(*rb);
      manifest.bench.kind = "file";
      manifest.bench.name = bf->first.name;
      manifest.bench.file = fs::absolute(a->bench_file).string();
      manifest.bench.sha256 = bf->second;
      manifest.bench.rate_hz = a->rate;
    } else {
      SimBenchOptions o;
      o.seed = a->seed;
      o.nodes = a->nodes;
      o.rate_hz = a->rate;
      auto sb = SimBench::create(o);
      if (!sb) {
        spdlog::error("{}", sb.error().message);
        return 1;
      }
      bench = std::move(*sb);
      manifest.bench.kind = "simulated";
      manifest.bench.seed = o.seed;
      manifest.bench.nodes = o.nodes;
      manifest.bench.rate_hz = o.rate_hz;
      manifest.bench.inclinometer = o.inclinometer;
      manifest.bench.turntable = o.turntable;
    }
    const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
    const std::string out =
        a->out.empty() ? fmt::format("sessions/{}-{:%Y%m%d-%H%M%S}", proc->first.name, fmt::gmtime(now)) : a->out;
    auto nodes = node_manifest(*bench);
    if (!nodes) {
      spdlog::error("{}", nodes.error().message);
      return 1;
    }
    manifest.software_version = core::software_version();
    manifest.created = fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(now));
    manifest.procedure_name = proc->first.name;
    manifest.procedure_file = proc->first.file;
    manifest.procedure_sha256 = proc->second;
    manifest.nodes = std::move(*nodes);
    auto session = Session::create(out, to_json(manifest));
    if (!session) {
      spdlog::error("{}", session.error().message);
      return 1;
    }
    return execute(proc->first, *bench, *session, a->json);
  };
}

Runner add_export_recording_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto serial = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto* cmd = app.add_subcommand("export-recording", "write a node's captures as a recording CSV and references file");
  cmd->add_option("session", *dir, "session folder")->required();
  cmd->add_option("--node", *serial, "node serial")->required();
  cmd->add_option("--out", *out, "folder for SERIAL.csv and SERIAL.refs.yaml (created)")->required();
  cmd->footer(
      "The files are in the import format of `calbench fit` (docs/recording-format.md, docs/references-format.md).");
  return [dir, serial, out] {
    auto session = Session::open(*dir);
    if (!session) {
      spdlog::error("{}", session.error().message);
      return 1;
    }
    auto manifest = read_manifest(*session);
    if (!manifest) {
      spdlog::error("{}", manifest.error().message);
      return 1;
    }
    const ManifestNode* node = manifest->node(*serial);
    if (!node) {
      spdlog::error("{} has no node {}", *dir, core::quote(*serial));
      return 1;
    }
    devices::nodes::Identity id;
    id.serial = node->serial;
    id.model = node->model;
    id.firmware = node->firmware;
    id.accel = to_node_datasheet(node->accel);
    id.gyro = to_node_datasheet(node->gyro);
    auto assembled = node_recording(*session, id);
    if (!assembled) {
      spdlog::error("{}", assembled.error().message);
      return 1;
    }
    std::error_code ec;
    fs::create_directories(*out, ec);
    if (ec) {
      spdlog::error("cannot create {}: {}", *out, ec.message());
      return 1;
    }
    std::ostringstream csv;
    calib::write_recording_csv(csv, assembled->first);
    for (const auto& [path, text] :
         {std::pair{fs::path(*out) / (*serial + ".csv"), csv.str()},
          std::pair{fs::path(*out) / (*serial + ".refs.yaml"), calib::to_yaml(assembled->second)}}) {
      if (auto w = core::write_file_atomically(path, text); !w) {
        spdlog::error("{}", w.error().message);
        return 1;
      }
      std::cout << "wrote " << path.string() << "\n";
    }
    return 0;
  };
}

Runner add_resume_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  auto yes = std::make_shared<bool>(false);
  auto* cmd = app.add_subcommand("resume", "continue an interrupted session without redoing finished steps");
  cmd->add_option("session", *dir, "session folder")->required();
  cmd->add_flag("--json", *as_json, "one JSON event per line");
  cmd->add_flag("--yes", *yes, "answer every operator question at once (real benches)");
  cmd->footer(
      "A simulated session resumes on the simulated bench it started on (same seed); a real one reopens its "
      "bench file, which must be unchanged, and needs every node it started with.");
  return [dir, as_json, yes] {
    // A finished session needs no lock to say so; one that is not is locked
    // before anything else is read, so two resumes cannot both go on.
    if (auto peek = Session::open(*dir); peek && peek->finished()) {
      spdlog::error("{} is finished; nothing to resume", *dir);
      return 1;
    }
    auto session = Session::resume(*dir);
    if (!session) {
      spdlog::error("{}", session.error().message);
      return 1;
    }
    if (!session->recovery_note().empty()) spdlog::warn("{}", session->recovery_note());
    if (session->finished()) {
      spdlog::error("{} is finished; nothing to resume", *dir);
      return 1;
    }
    auto m = read_manifest(*session);
    if (!m) {
      spdlog::error("{}", m.error().message);
      return 1;
    }
    auto proc = load_procedure(m->procedure_file);
    if (!proc) {
      spdlog::error("{}", proc.error().message);
      return 1;
    }
    if (proc->second != m->procedure_sha256) {
      spdlog::error("{} changed since the session started; a session resumes only the procedure it began",
                    proc->first.file);
      return 1;
    }
    std::unique_ptr<Bench> bench;
    if (m->bench.kind == "file") {
      auto bf = load_bench_file(m->bench.file);
      if (!bf) {
        spdlog::error("{}", bf.error().message);
        return 1;
      }
      if (bf->second != m->bench.sha256) {
        spdlog::error("{} changed since the session started; a session resumes only on the bench it began on",
                      bf->first.file);
        return 1;
      }
      bf->first.serials.clear();
      for (const auto& n : m->nodes) bf->first.serials.push_back(n.serial);
      RealBenchOptions ro;
      ro.rate_hz = m->bench.rate_hz;
      auto rb = RealBench::open(bf->first, ro, make_operator(*yes, *as_json), core::real_clock());
      if (!rb) {
        spdlog::error("{}", rb.error().message);
        return 1;
      }
      bench = std::move(*rb);
    } else {
      auto sb = SimBench::create(sim_options(*m));
      if (!sb) {
        spdlog::error("{}", sb.error().message);
        return 1;
      }
      bench = std::move(*sb);
    }
    return execute(proc->first, *bench, *session, *as_json);
  };
}

}  // namespace calbench::bench

// calbench check: can this bench run this procedure? (bench/bench_check.hpp)
#include <fmt/format.h>

#include <iostream>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "bench/bench_check.hpp"
#include "bench/simulated_nodes.hpp"

namespace calbench::cli {

Runner add_check_command(CLI::App& app) {
  struct Args {
    std::string procedure, bench_file, sim_as;
    int sim = 0, timeout_ms = 300;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand(
      "check", "check a bench file (and a procedure) and probe the instruments and nodes, moving nothing");
  cmd->add_option("procedure", a->procedure, "procedure name (calbench procedures) or YAML file; default: none");
  cmd->add_option("--bench", a->bench_file, "bench file (docs/bench-file.md)")->required();
  cmd->add_option("--sim", a->sim, "rehearse with N simulated nodes, as `run --bench FILE --sim N`")
      ->check(CLI::Range(1, kMaxSimulatedNodes));
  cmd->add_option("--sim-as", a->sim_as, "what the simulated nodes are, as `run --sim N --sim-as KIND`")
      ->needs("--sim");
  cmd->add_option("--timeout-ms", a->timeout_ms, "how long each instrument has to answer, ms")
      ->default_val(300)
      ->check(CLI::Range(10, 60000));
  cmd->add_flag("--json", a->json, "print one JSON object: mistakes, probes, ready");
  cmd->footer(
      "Lists every mistake of the bench file and the procedure (file:line: field), then reads each instrument "
      "once and lists the nodes, one line each. The turntable is only read, never turned; a port another "
      "calbench holds is left alone and named. Exit 0 only when the bench can run the procedure.");
  return [a] {
    BenchCheckRequest request;
    request.procedure = a->procedure;
    request.bench_file = a->bench_file;
    request.simulated_nodes = a->sim;
    request.simulated_as = a->sim_as;
    request.timeout = std::chrono::milliseconds(a->timeout_ms);
    const auto check = check_bench(request);
    if (a->json) {
      nlohmann::json probes = nlohmann::json::array();
      for (const auto& p : check.probes) probes.push_back({{"what", p.what}, {"ok", p.ok}, {"detail", p.detail}});
      std::cout << nlohmann::json{{"mistakes", check.mistakes}, {"probes", probes}, {"ready", check.ready()}}.dump()
                << "\n";
      return check.ready() ? 0 : 1;
    }
    const std::string what = a->procedure.empty() ? "a procedure" : a->procedure;
    if (!check.mistakes.empty()) {
      std::cout << fmt::format("{} mistake{}:\n", check.mistakes.size(), check.mistakes.size() == 1 ? "" : "s");
      for (const auto& m : check.mistakes) std::cout << "  " << m << "\n";
    }
    for (const auto& p : check.probes)
      std::cout << fmt::format("{:<14} {:<4} {}\n", p.what, p.ok ? "ok" : "FAIL", p.detail);
    if (check.ready()) {
      std::cout << fmt::format("the bench {} can run {}\n", a->bench_file, what);
      return 0;
    }
    std::size_t failing = 0;
    for (const auto& p : check.probes) failing += !p.ok;
    std::cout << fmt::format("the bench {} cannot run {} yet: {}{}\n", a->bench_file, what,
                             check.mistakes.empty() ? ""
                                                    : fmt::format("{} mistake{} to mend", check.mistakes.size(),
                                                                  check.mistakes.size() == 1 ? "" : "s"),
                             check.mistakes.empty() ? fmt::format("{} to see to (above)", failing)
                             : check.probes.empty() ? " (the instruments are probed once the bench file reads)"
                                                    : "");
    return 1;
  };
}

}  // namespace calbench::cli

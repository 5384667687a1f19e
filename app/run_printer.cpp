#include "app/run_printer.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <unistd.h>

#include <cmath>
#include <iostream>

#include "bench/engine/bench.hpp"
#include "core/file_name.hpp"

namespace calbench::cli {
using namespace bench;  // the run events it prints
namespace {

std::string clock_text(double s) {
  const auto t = static_cast<long>(std::lround(std::max(0.0, s)));
  return t >= 3600 ? fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60)
                   : fmt::format("{}:{:02}", t / 60, t % 60);
}

struct Lines {
  std::ostream& out;
  bool simulated, tty;
  const char* clear() const { return tty ? "\r\033[K" : ""; }

  // A live reading overwrites itself on a terminal.
  void live(const std::string& text) const {
    if (tty)
      out << "\r\033[K    " << text << std::flush;
    else
      out << "    " << text << "\n";
  }

  void operator()(const StepStarted& e) const {
    out << fmt::format("{}[{}/{}] {} {} — elapsed {}, ETA {}{}\n", clear(), e.index, e.of, e.kind, e.step,
                       clock_text(e.elapsed_s), clock_text(e.eta_s), simulated ? " (simulated time)" : "");
  }
  void operator()(const CaptureReading& e) const {
    if (!tty) return;  // once a second is too much for a log
    out << "\r\033[K    " << fmt::format("capturing {:.1f} s — node 1 raw [{}]", e.captured_s, fmt::join(e.raw, ","))
        << std::flush;
  }
  void operator()(const NodeStreams&) const {}  // the capture line says enough in a terminal
  // The distance to the wanted pose decides, and gravity as a direction has no
  // singularity (the x angle means nothing near y = ±90°); no "-0.000".
  void operator()(const InclinometerReading& e) const {
    const auto direction = [](double x_deg, double y_deg) {
      const Eigen::Vector3d g = bench::tilt_to_gravity(x_deg, y_deg);
      const auto c = [](double v) {
        const double r = std::round(v * 1000) / 1000;
        return r == 0 ? 0.0 : r;
      };
      return fmt::format("[{:.3f}, {:.3f}, {:.3f}]", c(g[0]), c(g[1]), c(g[2]));
    };
    if (!e.off_deg || !e.wanted_x_deg || !e.wanted_y_deg) {
      live(fmt::format("inclinometer: gravity {} in the bracket's axes (a free orientation)",
                       direction(e.x_deg, e.y_deg)));
      return;
    }
    live(fmt::format("inclinometer: {:.2f}° from the wanted pose (tolerance {:.2f}°); gravity {}, wanted {}",
                     *e.off_deg, e.tolerance_deg.value_or(0), direction(e.x_deg, e.y_deg),
                     direction(*e.wanted_x_deg, *e.wanted_y_deg)));
  }
  void operator()(const TableReading& e) const { live(fmt::format("turntable {:.3f} °/s, settled", e.table_dps)); }
  void operator()(const AxesReading& e) const {
    live(fmt::format("positioner: outer {:.3f}°, inner {:.3f}°", e.outer_deg, e.inner_deg));
  }
  void operator()(const ChamberTemperature& e) const {
    const std::string air = e.air_c ? fmt::format(", air {:.2f} °C", *e.air_c) : "";
    if (e.state == "set")
      out << fmt::format("{}    chamber set to {:.2f} °C{}; soaking\n", clear(), e.set_point_c, air);
    else if (e.state == "soaking" && e.air_c)
      live(fmt::format(
          "chamber air {:.2f} °C, {:.2f} °C from {:.2f} °C{}; at most {} left", *e.air_c,
          std::abs(*e.air_c - e.set_point_c), e.set_point_c,
          e.within_s && *e.within_s > 0 ? fmt::format(", within the tolerance for {:.0f} s", *e.within_s) : "",
          clock_text(e.left_s.value_or(0))));
    else if (e.state == "settled")
      out << fmt::format("{}    chamber settled at {:.2f} °C{}\n", clear(), e.set_point_c, air);
    else if (e.state == "soak again")
      out << fmt::format(
          "{}    soaking again at {:.2f} °C before the next capture: the temperature a stopped run left is not "
          "trusted\n",
          clear(), e.set_point_c);
    else
      out << fmt::format("{}chamber back at its safe set point {:.2f} °C{}\n", clear(), e.set_point_c, air);
  }
  // A noise step every live_every_s: the time done and left, and per node each sensor's σ at
  // τ = 1 s and the lowest σ so far (the flat minimum, once the curve turns up).
  void operator()(const NoiseProgress& e) const {
    out << fmt::format("{}    noise {}: {} of {}, {} left\n", clear(), e.step, clock_text(e.elapsed_s),
                       clock_text(e.seconds), clock_text(e.seconds - e.elapsed_s));
    for (const auto& n : e.nodes) {
      std::vector<std::string> parts;
      for (const char* sensor : {"gyro", "accel"}) {
        std::vector<std::string> first;
        double low = INFINITY, low_tau = 0;
        std::string unit;
        for (const auto& a : n.axes) {
          if (a.sensor != sensor || a.adev.empty()) continue;
          unit = a.unit;
          first.push_back(fmt::format("{} {:.3g}", "xyz"[a.axis], a.adev.front()));
          for (std::size_t k = 0; k < a.adev.size(); ++k)
            if (a.adev[k] < low) low = a.adev[k], low_tau = a.tau_s[k];
        }
        if (!first.empty())
          parts.push_back(fmt::format("{} σ(1 s) {} {}, lowest {:.3g} {} at τ {:g} s", sensor, fmt::join(first, " "),
                                      unit, low, unit, low_tau));
      }
      if (parts.empty()) parts.push_back("the curve starts after 20 s");
      out << fmt::format("      {} ({} samples{}): {}\n", n.serial, n.samples,
                         n.temp_c ? fmt::format(", {:.2f} °C", *n.temp_c) : "", fmt::join(parts, "; "));
    }
  }
  void operator()(const NodeMoved& e) const {
    out << fmt::format("{}    node {} moved {:.3f}° during the capture: measuring the pose and capturing again\n",
                       clear(), e.serial, e.moved_deg);
  }
  void operator()(const PromptShown& e) const {
    if (e.simulated) out << fmt::format("{}    operator: {} (the simulated operator does it)\n", clear(), e.text);
  }
  void operator()(const ChecksDone& e) const {
    for (const auto& [serial, checks] : e.checks)
      for (const auto& c : checks)
        out << fmt::format("{}    check {} on {}: {} = {}{} → {}\n", clear(), e.step, serial, c.measurement,
                           c.value ? fmt::format("{:.4g}", *c.value) : "not measured", limits_text(c), c.verdict);
  }
  // The limits a check was held to: " (≤ 10)", " (≥ -0.2)", " (-0.2 to 0.2)".
  static std::string limits_text(const calib::Verdict& c) {
    if (c.min && c.max) return fmt::format(" ({:.4g} to {:.4g})", *c.min, *c.max);
    if (c.max) return fmt::format(" (≤ {:.4g})", *c.max);
    if (c.min) return fmt::format(" (≥ {:.4g})", *c.min);
    return "";
  }
  void operator()(const NodeOutcome& e) const {
    out << fmt::format("{}node {}: {} — {}\n", clear(), e.serial, e.verdict, closing_line(e));
  }
  void operator()(const RunFinished& e) const {
    int flash = 0, recalibrate = 0, reject = 0;
    for (const auto& n : e.summary.nodes) {
      flash += n.action == calib::NodeAction::flash;
      recalibrate += n.action == calib::NodeAction::recalibrate;
      reject += n.action == calib::NodeAction::reject;
    }
    // The report goes beside the session: a finished session is read-only.
    const std::string name = core::folder_path(e.session).string();
    out << fmt::format(
        "{}session {} finished: {} to flash, {} to recalibrate, {} to reject; the report: "
        "`calbench report {} --html {}.report.html`\n",
        clear(), name, flash, recalibrate, reject, name, name);
    if (flash > 0)
      out << fmt::format(
          "into the nodes: `calbench flash {}` (node kit firmware; for other firmware `calbench export {} --format "
          "c-header`)\n",
          name, name);
    for (const auto& line : run_totals_lines(e.summary, simulated)) out << line << "\n";
  }
};

}  // namespace

EventSink run_printer(std::ostream& out, bool as_json, bool simulated) {
  if (as_json) return [&out](const RunEvent& e) { out << to_json(e).dump() << std::endl; };
  const Lines lines{out, simulated, &out == &std::cout && isatty(STDOUT_FILENO)};
  return [lines](const RunEvent& e) {
    std::visit(lines, e);
    lines.out << std::flush;
  };
}

}  // namespace calbench::cli

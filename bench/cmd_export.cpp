// calbench export: a calibration file as JSON, YAML, CSV or a C header for firmware.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <iostream>

#include "bench/commands.hpp"
#include "bench/inputs.hpp"
#include "bench/output.hpp"
#include "calib/calibration_export.hpp"
#include "core/atomic_file.hpp"

namespace calbench::bench {

Runner add_export_command(CLI::App& app) {
  struct Args {
    std::string calfile, format = "json", out;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("export", "write a calibration file as json, yaml, csv or a C header");
  cmd->add_option("calfile", a->calfile, "calibration file (*.calib.json, or a yaml/csv export)")->required();
  cmd->add_option("--format", a->format, "json | yaml | csv | c-header")->default_val("json");
  cmd->add_option("-o,--output", a->out, "output file, written atomically (default, or -: standard output)");
  cmd->footer(
      "yaml and csv read back (`calbench apply` takes them) to the same models; the C header is a "
      "`static const calbench_calibration_t calbench_calibration` with the node serial and the file's "
      "checksum, and `calbench_apply()` computing what `calbench apply` does (CALBENCH_REAL: float unless "
      "defined).");
  return [a] {
    auto format = calib::parse_export_format(a->format);
    if (!format) {
      spdlog::error("{}", format.error().message);
      return 1;
    }
    auto text = core::read_text_file(a->calfile);
    if (!text) {
      spdlog::error("{}", text.error().message);
      return 1;
    }
    auto cal = calib::read_calibration(*text, a->calfile);
    if (!cal) {
      spdlog::error("{}", cal.error().message);
      return 1;
    }
    const std::string out = calib::export_calibration(*cal, *format);
    const std::string target = a->out.empty() ? "-" : a->out;
    if (auto w = write_output(target, out); !w) {
      spdlog::error("{}", w.error().message);
      return 1;
    }
    if (!is_stdout(target)) std::cerr << "wrote " << a->out << "\n";
    return 0;
  };
}

}  // namespace calbench::bench

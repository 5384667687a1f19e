#include "bench/fit_outputs.hpp"

#include "calib/calibration_file.hpp"

namespace calbench::bench {

Expected<FitOutputs> write_fit_outputs(const calib::NodeFit& fit, const calib::Observations& observations,
                                       const FitOutputOptions& o, const OutputWriter& write) {
  FitOutputs out;
  if (const auto node = calib::make_node_calibration(fit, o.created, o.calibration_source)) {
    const std::filesystem::path name = calib::node_calibration_file_name(fit.node.serial);
    if (auto w = write(name, calib::to_text(*node)); !w) return tl::unexpected(w.error());
    out.node_calibration = name;
    out.node_file = *node;
    out.node_methods = calib::methods_summary(*node);
  }
  for (const auto& m : fit.methods) {
    if (!m.fitted_any()) continue;
    const auto file = calib::make_calibration(fit, m, o.created, o.calibration_source);
    const std::filesystem::path name = calib::calibration_file_name(fit.node.serial, m.method);
    if (auto w = write(name, calib::to_text(file)); !w) return tl::unexpected(w.error());
    out.calibrations.push_back(name);
  }
  auto cmp = calib::make_comparison(fit, &observations);
  cmp.source = o.comparison_source;
  cmp.verdicts = o.verdicts;
  out.comparison = calib::comparison_file_name(fit.node.serial);
  if (auto w = write(out.comparison, to_json(cmp).dump(2) + "\n"); !w) return tl::unexpected(w.error());
  out.decision = calib::decide_node(cmp, out.node_calibration.has_value());
  return out;
}

}  // namespace calbench::bench

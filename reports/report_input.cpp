#include "reports/report_input.hpp"

#include <algorithm>

#include <fmt/format.h>

#include "core/atomic_file.hpp"
#include "core/json_fields.hpp"

namespace calbench::reports {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

Expected<std::string> slurp(const fs::path& p) { return core::read_text_file(p, core::kMaxRecordingBytes); }

Expected<json> read_json(const fs::path& p) {
  auto text = slurp(p);
  if (!text) return tl::unexpected(text.error());
  return core::parse_json(*text, p.string(), ErrorKind::invalid_input);
}

bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

std::string NodeReport::recommended(const std::string& sensor) const {
  return comparison["recommended"][sensor].value("method", "");
}

const calib::SensorCalibration* NodeReport::recommended_calibration(const std::string& sensor) const {
  auto it = calibrations.find(recommended(sensor));
  if (it == calibrations.end()) return nullptr;
  const auto& s = sensor == "accel" ? it->second.accel : it->second.gyro;
  return s ? &*s : nullptr;
}

Expected<ReportInput> load_report_input(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    return fail(ErrorKind::invalid_input, fmt::format("{} is not a folder: give a session folder (`calbench run`) or the "
                                                      "--out folder of `calbench fit`", dir.string()));
  ReportInput in;
  in.dir = dir;
  if (fs::exists(dir / "manifest.json", ec)) {
    in.session = true;
    auto m = read_json(dir / "manifest.json");
    if (!m) return tl::unexpected(m.error());
    in.manifest = *m;
    auto journal = slurp(dir / "journal.jsonl");
    if (!journal) return tl::unexpected(journal.error());
    if (journal->find("\"event\":\"finished\"") == std::string::npos)
      return fail(ErrorKind::invalid_input, fmt::format("{} is not finished: its nodes have no calibration yet; continue it "
                                                        "with `calbench resume {}`", dir.string(), dir.string()));
  }
  std::vector<fs::path> comparisons, calibrations;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (ends_with(name, ".comparison.json")) comparisons.push_back(e.path());
    else if (ends_with(name, ".calib.json")) calibrations.push_back(e.path());
  }
  if (ec) return fail(ErrorKind::io, fmt::format("cannot list {}: {}", dir.string(), ec.message()));
  if (comparisons.empty())
    return fail(ErrorKind::invalid_input, fmt::format("{} holds no SERIAL.comparison.json: give a finished session folder or "
                                                      "the --out folder of `calbench fit`", dir.string()));
  std::sort(comparisons.begin(), comparisons.end());
  std::sort(calibrations.begin(), calibrations.end());
  std::map<std::string, std::size_t> by_serial;
  for (const auto& p : comparisons) {
    auto j = read_json(p);
    if (!j) return tl::unexpected(j.error());
    if (!j->contains("node") || !j->contains("methods") || !j->contains("recommended"))
      return fail(ErrorKind::invalid_input, fmt::format("{}: not a comparison (no node, methods or recommended)", p.string()));
    NodeReport n;
    n.comparison = *j;
    n.comparison_file = p.string();
    n.serial = (*j)["node"].value("serial", "");
    n.model = (*j)["node"].value("model", "");
    n.firmware = (*j)["node"].value("firmware", "");
    if ((*j)["node"].contains("datasheet")) {
      n.accel_datasheet = calib::datasheet_from_json((*j)["node"]["datasheet"].value("accel", json()));
      n.gyro_datasheet = calib::datasheet_from_json((*j)["node"]["datasheet"].value("gyro", json()));
    }
    by_serial[n.serial] = in.nodes.size();
    in.nodes.push_back(std::move(n));
  }
  for (const auto& p : calibrations) {
    auto text = slurp(p);
    if (!text) return tl::unexpected(text.error());
    auto c = calib::parse_calibration(*text, p.string());
    if (!c) return tl::unexpected(c.error());  // a file edited by hand or cut short is not reported on
    auto it = by_serial.find(c->serial);
    if (it == by_serial.end()) continue;  // a node without a comparison: nothing to compare it with
    in.nodes[it->second].calibrations[c->method] = *c;
  }
  for (auto& n : in.nodes) {
    // Older comparisons carry no datasheet: the datasheet method's file holds it.
    auto it = n.calibrations.find("datasheet");
    if (it == n.calibrations.end()) continue;
    auto from_file = [](const std::optional<calib::SensorCalibration>& s) -> std::optional<calib::Datasheet> {
      if (!s) return std::nullopt;
      const auto* m = std::get_if<calib::PerAxisLinear>(&s->model);
      if (!m) return std::nullopt;
      return calib::Datasheet{m->sensitivity, m->offset};
    };
    if (!n.accel_datasheet) n.accel_datasheet = from_file(it->second.accel);
    if (!n.gyro_datasheet) n.gyro_datasheet = from_file(it->second.gyro);
  }
  return in;
}

}  // namespace calbench::reports

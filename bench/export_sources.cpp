#include "bench/export_sources.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "bench/engine/engine.hpp"
#include "bench/session/manifest.hpp"
#include "bench/session/session.hpp"
#include "calib/calibration_export.hpp"
#include "calib/target_files.hpp"
#include "core/read_file.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;

namespace {

bool is_session(const fs::path& dir) {
  std::error_code ec;
  return fs::is_regular_file(dir / "manifest.json", ec) && fs::is_regular_file(dir / "journal.jsonl", ec);
}

// A session folder read once: its journal and manifest serve every node's file in it.
struct OpenSession {
  fs::path dir;
  Session session;
  SessionManifest manifest;
};

Expected<OpenSession> open_session(const fs::path& dir) {
  auto session = Session::open(dir);
  if (!session) return tl::unexpected(session.error());
  auto manifest = manifest_from_json(session->manifest(), (dir / "manifest.json").string());
  if (!manifest) return tl::unexpected(manifest.error());
  return OpenSession{dir, std::move(*session), std::move(*manifest)};
}

// The datasheet the session's manifest holds for the node, and its captures.
Expected<void> from_session(const OpenSession& s, ExportSource& src) {
  const auto node = std::find_if(s.manifest.nodes.begin(), s.manifest.nodes.end(),
                                 [&](const ManifestNode& n) { return n.serial == src.file.serial; });
  if (node == s.manifest.nodes.end()) return {};  // not one of this session's nodes: nothing to add
  src.accel_datasheet = node->accel;
  src.gyro_datasheet = node->gyro;
  src.datasheet_from = fmt::format("the node's, as session {} recorded it", s.dir.filename().string());
  auto assembled = node_recording(s.session, *node);
  if (!assembled) return tl::unexpected(assembled.error());
  auto obs = calib::observe(assembled->first, assembled->second);
  if (!obs) return tl::unexpected(obs.error());
  src.captures = std::move(*obs);
  src.captures_from = fmt::format("session {}", s.dir.string());
  return {};
}

// SERIAL.datasheet.calib.json beside the file: the datasheet method's model is the datasheet.
void datasheet_beside(const fs::path& dir, ExportSource& src) {
  const fs::path p = dir / (src.file.serial + ".datasheet.calib.json");
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return;
  auto text = core::read_text_file(p);
  if (!text) return;
  auto ds = calib::read_calibration(*text, p.string());
  if (!ds) return;
  auto to_ds = [](const std::optional<calib::SensorCalibration>& s) -> std::optional<calib::Datasheet> {
    if (!s) return std::nullopt;
    const auto* l = std::get_if<calib::PerAxisLinear>(&s->model);
    if (!l) return std::nullopt;
    return calib::Datasheet{l->sensitivity, l->offset};
  };
  src.accel_datasheet = to_ds(ds->accel);
  src.gyro_datasheet = to_ds(ds->gyro);
  if (src.accel_datasheet || src.gyro_datasheet) src.datasheet_from = p.filename().string();
}

}  // namespace

calib::ProjectionOptions projection_options(const ExportSource& src, calib::ProjectionOptions base) {
  base.accel_datasheet = src.accel_datasheet;
  base.gyro_datasheet = src.gyro_datasheet;
  base.datasheet_source = src.datasheet_from;
  return base;
}

Expected<calib::CalibrationFile> read_any_calibration(const fs::path& path) {
  const std::string name = path.filename().string();
  for (const std::string tail : {"_acc.calib", "_gyro.calib"}) {
    if (!name.ends_with(tail)) continue;
    const std::string prefix = name.substr(0, name.size() - tail.size());
    const fs::path dir = path.parent_path();
    std::optional<std::string> acc, gyr, notes;
    std::error_code ec;
    for (auto [file, into] : {std::pair{prefix + "_acc.calib", &acc}, std::pair{prefix + "_gyro.calib", &gyr},
                              std::pair{prefix + ".imu-tk.yaml", &notes}}) {
      if (!fs::exists(dir / file, ec)) continue;
      auto text = core::read_text_file(dir / file);
      if (!text) return tl::unexpected(text.error());
      *into = std::move(*text);
    }
    if (!acc && !gyr) return fail(ErrorKind::io, fmt::format("cannot read {}: no such file", path.string()));
    auto f = calib::read_imu_tk(acc ? &*acc : nullptr, gyr ? &*gyr : nullptr, notes ? &*notes : nullptr, path.string());
    if (f && f->serial.empty()) f->serial = prefix;
    return f;
  }
  auto text = core::read_text_file(path);
  if (!text) return tl::unexpected(text.error());
  if (calib::is_target_export(*text, path.string())) return calib::read_target_export(*text, path.string());
  return calib::read_calibration(*text, path.string());
}

namespace {

// `session`: the file's folder, already open, when it is a session.
Expected<ExportSource> with_surroundings(ExportSource src, const InputOptions* recording, const OpenSession* session) {
  const fs::path dir = src.path.has_parent_path() ? src.path.parent_path() : fs::path(".");
  std::optional<OpenSession> opened;
  if (!session && is_session(dir)) {
    auto s = open_session(dir);
    if (!s) return tl::unexpected(s.error());
    opened = std::move(*s);
    session = &*opened;
  }
  if (session) {
    if (auto s = from_session(*session, src); !s) return tl::unexpected(s.error());
  } else {
    datasheet_beside(dir, src);
  }
  if (recording) {
    auto in = load_input(*recording);
    if (!in) return tl::unexpected(in.error());
    src.captures = std::move(in->observations);
    src.captures_from = fmt::format("recording {}", recording->recording.path);
    const auto& node = in->references.node;
    if (node.accel_datasheet || node.gyro_datasheet) {
      src.accel_datasheet = node.accel_datasheet;
      src.gyro_datasheet = node.gyro_datasheet;
      src.datasheet_from = in->references.source;
    }
  }
  return src;
}

}  // namespace

Expected<ExportSource> export_source_for_file(const fs::path& path, const InputOptions* recording) {
  ExportSource src;
  src.path = path;
  auto file = read_any_calibration(path);
  if (!file) return tl::unexpected(file.error());
  src.file = std::move(*file);
  return with_surroundings(std::move(src), recording, nullptr);
}

Expected<std::vector<ExportSource>> export_sources_for_folder(const fs::path& dir, bool files_only) {
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.ends_with(".calib.json")) files.push_back(e.path());
  }
  if (ec) return fail(ErrorKind::io, fmt::format("cannot list {}: {}", dir.string(), ec.message()));
  std::sort(files.begin(), files.end());
  std::optional<OpenSession> session;
  if (!files_only && is_session(dir)) {
    auto s = open_session(dir);
    if (!s) return tl::unexpected(s.error());
    session = std::move(*s);
  }
  std::vector<ExportSource> out;
  for (const auto& p : files) {
    auto file = read_any_calibration(p);
    if (!file) return tl::unexpected(file.error());
    if (!calib::is_node_calibration(*file)) continue;  // a method's file, kept for comparison
    ExportSource src;
    src.path = p;
    src.file = std::move(*file);
    if (files_only) {
      out.push_back(std::move(src));
      continue;
    }
    auto full = with_surroundings(std::move(src), nullptr, session ? &*session : nullptr);
    if (!full) return tl::unexpected(full.error());
    out.push_back(std::move(*full));
  }
  if (out.empty())
    return fail(ErrorKind::invalid_input,
                fmt::format("{} holds no node calibration (SERIAL.calib.json): give a finished session or the --out "
                            "folder of `calbench fit` (an older calbench did not write them: fit again)",
                            dir.string()));
  return out;
}

}  // namespace calbench::bench

#include "bench/inputs.hpp"

#include <fmt/format.h>

#include <filesystem>

#include "calib/calibration_file.hpp"
#include "core/atomic_file.hpp"
#include "core/file_name.hpp"
#include "core/read_file.hpp"
#include "core/text_lines.hpp"

namespace calbench::bench {

// The file is parsed as it is read (core::FileLines): its rows plus one block
// in memory, its SHA-256 taken on the way.
Expected<calib::Recording> load_recording(const RecordingOptions& opt, std::string* sha256) {
  auto lines = core::FileLines::open(opt.path, core::kMaxRecordingBytes,
                                     sha256 ? core::FileLines::Digest::sha256 : core::FileLines::Digest::none);
  if (!lines) return tl::unexpected(lines.error());
  std::string format = opt.format;
  if (format == "auto") {
    const auto first = calib::first_content_line(lines->head());
    format = first.find(',') != std::string_view::npos || first.empty() ? "csv" : "xyz";
  }
  Expected<calib::Recording> rec;
  if (format == "xyz") {
    if (!opt.columns.empty() || opt.sample_rate_hz)
      return fail(ErrorKind::invalid_input, "--column and --sample-rate apply to CSV recordings, not to xyz files");
    if (opt.gyro_file.empty()) {
      rec = calib::parse_xyz_columns(*lines, opt.path, nullptr, "");
    } else {
      auto gyr = core::FileLines::open(opt.gyro_file, core::kMaxRecordingBytes);
      if (!gyr) return tl::unexpected(gyr.error());
      rec = calib::parse_xyz_columns(*lines, opt.path, &*gyr, opt.gyro_file);
    }
  } else {
    if (!opt.gyro_file.empty())
      return fail(ErrorKind::invalid_input,
                  "--gyro-file goes with xyz recordings; a CSV recording has gx, gy, gz columns");
    calib::RecordingFormat f;
    for (const auto& c : opt.columns) {
      const auto eq = c.find('=');
      if (eq == std::string::npos)
        return fail(ErrorKind::invalid_input, fmt::format("--column '{}': write it as OURS=THEIRS, e.g. ax=acc_x", c));
      f.columns[c.substr(0, eq)] = c.substr(eq + 1);
    }
    f.sample_rate_hz = opt.sample_rate_hz;
    rec = calib::parse_recording_csv(*lines, opt.path, f);
  }
  if (rec && sha256) *sha256 = lines->sha256_hex();
  return rec;
}

Expected<LoadedInput> load_input(const InputOptions& opt) {
  LoadedInput in;
  auto rec = load_recording(opt.recording, opt.recording_sha256 ? &in.recording_sha256 : nullptr);
  if (!rec) return tl::unexpected(rec.error());
  in.recording = std::move(*rec);
  if (!opt.refs.empty()) {
    auto text = core::read_text_file(opt.refs);
    if (!text) return tl::unexpected(text.error());
    auto refs = calib::parse_references(*text, opt.refs);
    if (!refs) return tl::unexpected(refs.error());
    in.references = std::move(*refs);
  } else if (opt.detect_static) {
    in.references.source = "(no references file)";
    in.references.node.serial =
        opt.serial.empty() ? std::filesystem::path(opt.recording.path).stem().string() : opt.serial;
    if (auto ok = core::check_file_name(in.references.node.serial,
                                        opt.serial.empty() ? "the serial taken from the file name" : "--serial");
        !ok)
      return fail(ErrorKind::invalid_input, ok.error().message + (opt.serial.empty() ? "; give --serial SERIAL" : ""));
  } else {
    return fail(ErrorKind::invalid_input,
                "give --refs REFS.yaml (what each segment was), or --detect-static for an "
                "unlabelled recording");
  }
  if (opt.detect_static) {
    if (!in.references.segments.empty())
      return fail(
          ErrorKind::invalid_input,
          fmt::format("{} lists segments, and --detect-static would replace them; use one or the other", opt.refs));
    auto intervals = calib::detect_static(in.recording, opt.detection);
    if (!intervals) return tl::unexpected(intervals.error());
    calib::label_static(in.recording, in.references, *intervals);
  } else if (in.references.segments.empty()) {
    return fail(ErrorKind::invalid_input,
                fmt::format("{} has no segments; list them, or use --detect-static", opt.refs));
  }
  auto obs = calib::observe(in.recording, in.references);
  if (!obs) return tl::unexpected(obs.error());
  in.observations = std::move(*obs);
  return in;
}

}  // namespace calbench::bench

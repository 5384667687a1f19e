#include "bench/node_calibrations.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>

#include "bench/node_record.hpp"
#include "calib/calibration_file.hpp"
#include "core/read_file.hpp"
#include "devices/nodes/calibration_record.hpp"
#include "devices/nodes/node_calibration.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
namespace nodes = devices::nodes;

std::optional<std::string> FlashOptions::validate() const {
  if (source.empty()) return "give a session folder or a calibration file to flash";
  if (verify_rate_hz < 1 || verify_rate_hz > 10000) return fmt::format("verify rate {} Hz: 1-10000 Hz", verify_rate_hz);
  if (!(verify_seconds >= 0.1 && verify_seconds <= 60)) return fmt::format("verify for {} s: 0.1-60 s", verify_seconds);
  return std::nullopt;
}

Eigen::Vector3d value_per_count(const calib::SensorCalibration& section, const Eigen::Vector3d& raw, double temp_c,
                                const Eigen::Vector3d& value) {
  Eigen::Vector3d per = Eigen::Vector3d::Zero();
  for (int j = 0; j < 3; ++j) {
    Eigen::Vector3d r = raw;
    r[j] += 1;
    per = per.cwiseMax((calib::apply_section(section, r, temp_c) - value).cwiseAbs());
  }
  return per;
}

Eigen::Vector3d kit_tolerance(const Eigen::Vector3d& raw, const Eigen::Vector3d& value,
                              const Eigen::Vector3d& per_count) {
  const double counts = std::max(4096.0, raw.cwiseAbs().maxCoeff());
  return kVerifyCountsRelative * counts * per_count + kVerifyRelative * value.cwiseAbs();
}

namespace {

// A session id as a line shows it: its first 8 digits (after a "sha256:" or "fit:" prefix, kept).
std::string short_session(const std::string& id) {
  const auto colon = id.find(':');
  const std::size_t from = colon == std::string::npos ? 0 : colon + 1;
  return id.substr(0, std::min(id.size(), from + 8));
}

// The session id of the folder a file is in (its manifest's), or "".
std::string session_id_of(const fs::path& folder) {
  auto text = core::read_text_file(folder / "manifest.json");
  if (!text) return "";
  auto j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("id") || !j["id"].is_string()) return "";
  const auto id = j["id"].get<std::string>();
  return id.size() == 32 && std::all_of(id.begin(), id.end(), [](char c) { return std::isxdigit(c) != 0; }) ? id : "";
}

std::string cannot_hold(const nodes::Identity& id) {
  return fmt::format(
      "cannot hold a calibration (identity version {}, firmware '{}': no calibration requests); build its "
      "calibration into the firmware with `calbench export SESSION --format c-header`",
      id.version, id.firmware);
}

// The node's calibrated stream against the file applied on the host to the same counts.
std::optional<std::string> verify_stream(nodes::NodeLink& link, const calib::CalibrationFile& cal,
                                         const FlashOptions& o, FlashedNode& f) {
  auto cap = nodes::capture_calibrated(link, o.verify_rate_hz,
                                       std::chrono::milliseconds(static_cast<long>(o.verify_seconds * 1000)));
  if (!cap) return cap.error().message;
  f.stale_dropped = cap->stale_dropped;
  if (cap->samples.empty()) return "its calibrated stream sent no frame";
  for (const auto& c : cap->samples) {
    const double temp_c = c.sample.temp_centi_c / 100.0;
    for (int s = 0; s < 2; ++s) {
      const auto& section = s == 0 ? cal.accel : cal.gyro;
      if (!section) continue;
      const Eigen::Vector3d raw(c.sample.raw[3 * s], c.sample.raw[3 * s + 1], c.sample.raw[3 * s + 2]);
      const Eigen::Vector3d host = calib::apply_section(*section, raw, temp_c);
      const Eigen::Vector3d per = value_per_count(*section, raw, temp_c, host);
      const Eigen::Vector3d tolerance = kit_tolerance(raw, host, per);
      for (int k = 0; k < 3; ++k) {
        double d = std::abs(static_cast<double>(c.value[static_cast<std::size_t>(3 * s + k)]) - host[k]);
        if (std::isnan(d)) d = INFINITY;
        double& worst = s == 0 ? f.accel_max_diff_g : f.gyro_max_diff_dps;
        worst = std::max(worst, d);
        if (per[k] > 0) f.max_diff_counts = std::max(f.max_diff_counts, d / per[k]);
        const double limit = tolerance[k];
        if (!(d <= limit))
          return fmt::format("its calibrated value {} {} of sample {} is {:.9g}, the file gives {:.9g} (limit {:.2g})",
                             s == 0 ? "accel" : "gyro", "xyz"[k], c.sample.seq,
                             c.value[static_cast<std::size_t>(3 * s + k)], host[k], limit);
      }
    }
    ++f.verified_samples;
  }
  return std::nullopt;
}

Expected<calib::CalibrationFile> load_calibration(const fs::path& file) {
  auto text = core::read_text_file(file);
  if (!text) return tl::unexpected(text.error());
  return calib::parse_calibration(*text, file.string());
}

FlashedNode not_flashed(const nodes::Identity& id, const fs::path& file, std::string why) {
  FlashedNode f;
  f.serial = id.serial;
  f.file = file;
  f.problem = std::move(why);
  return f;
}

// A node that holds calibrations, and the file (read) for it.
FlashedNode flash_one(nodes::NodeLink& link, const nodes::Identity& id, const fs::path& file,
                      const calib::CalibrationFile& cal, const FlashOptions& o) {
  FlashedNode f;
  f.serial = id.serial;
  f.file = file;
  if (cal.serial != id.serial && !o.any_serial) {
    f.problem = fmt::format("{} is the calibration of {}, not of this node ({}); --any-serial writes it even so",
                            file.string(), cal.serial, id.serial);
    return f;
  }
  auto record = node_record_of(cal, session_id_of(file.parent_path()));
  if (!record) {
    f.problem = record.error().message;
    return f;
  }
  f.record_bytes = record->size();
  if (auto w = nodes::write_calibration(link, *record); !w) {
    f.problem = w.error().message;
    return f;
  }
  f.written = true;
  auto back = nodes::read_calibration(link);
  if (!back) {
    f.problem = back.error().message;
    return f;
  }
  if (!*back || **back != *record) {
    f.problem = *back ? fmt::format("the record read back ({} bytes) differs from the one written ({} bytes)",
                                    (*back)->size(), record->size())
                      : "the node holds no calibration after the commit";
    return f;
  }
  auto now = link.identity();
  if (!now) {
    f.problem = now.error().message;
    return f;
  }
  f.checksum = calib::checksum(cal);
  if (!now->calibration_checksum || nodes::checksum_text(*now->calibration_checksum) != f.checksum) {
    f.problem =
        fmt::format("its identity names {} after the write, the file {}",
                    now->calibration_checksum ? nodes::checksum_text(*now->calibration_checksum) : "none", f.checksum);
    return f;
  }
  if (now->capabilities & nodes::kCapCalibratedStream) f.problem = verify_stream(link, cal, o, f);
  return f;
}

}  // namespace

Expected<std::vector<FlashedNode>> flash_nodes(const std::vector<nodes::NodeLink*>& links, const FlashOptions& o) {
  if (auto p = o.validate()) return fail(ErrorKind::invalid_input, *p);
  std::error_code ec;
  const bool folder = fs::is_directory(o.source, ec);
  if (!folder && !fs::is_regular_file(o.source, ec))
    return fail(ErrorKind::invalid_input,
                fmt::format("{}: no such session folder or calibration file", o.source.string()));
  std::vector<std::pair<nodes::NodeLink*, nodes::Identity>> found;
  for (auto* l : links) {
    auto id = l->identity();
    if (!id) return tl::unexpected(id.error());
    found.emplace_back(l, *id);
  }
  if (found.empty()) return fail(ErrorKind::connection, "no nodes to flash: none found on the bus");
  std::vector<FlashedNode> out;
  if (folder) {
    for (auto& [l, id] : found) {
      const fs::path file = o.source / calib::node_calibration_file_name(id.serial);
      if (!id.holds_calibrations()) {
        out.push_back(not_flashed(id, file, cannot_hold(id)));
      } else if (!fs::exists(file, ec)) {
        out.push_back(not_flashed(
            id, file, fmt::format("the session has no {} (was the node in it?)", file.filename().string())));
      } else {
        const auto cal = load_calibration(file);
        out.push_back(cal ? flash_one(*l, id, file, *cal, o) : not_flashed(id, file, cal.error().message));
      }
    }
    return out;
  }
  // One file: the node it is for, or the one node given (--node) when it is another's.
  const auto cal = load_calibration(o.source);
  if (!cal) return tl::unexpected(cal.error());
  std::vector<std::string> there;
  for (auto& [l, id] : found) {
    there.push_back(id.serial);
    if (id.serial == cal->serial || found.size() == 1)
      out.push_back(id.holds_calibrations() ? flash_one(*l, id, o.source, *cal, o)
                                            : not_flashed(id, o.source, cannot_hold(id)));
  }
  if (out.empty())
    return fail(ErrorKind::invalid_input,
                fmt::format("{} is the calibration of {}, and no node {} is here (there: {}); --node SERIAL "
                            "--any-serial writes it into another",
                            o.source.string(), cal->serial, cal->serial, fmt::format("{}", fmt::join(there, ", "))));
  return out;
}

std::string CarriedCalibration::line() const {
  if (!can_hold) return "calibration: none it can hold (firmware without the kit's calibration requests)";
  if (!checksum) return "calibration: none";
  std::string s = fmt::format("calibration {}", checksum->substr(0, 19));
  if (!session_id.empty()) s += fmt::format(" (session {})", short_session(session_id));
  return s + ", " + against_store;
}

Expected<CarriedCalibration> carried_calibration(nodes::NodeLink& link, const nodes::Identity& id,
                                                 store::Store* store) {
  CarriedCalibration c;
  c.can_hold = id.holds_calibrations();
  if (!c.can_hold) return c;
  auto rec = nodes::read_calibration(link);
  if (!rec) return tl::unexpected(rec.error());
  if (!*rec) return c;
  auto h = nodes::decode_record_header(**rec);
  if (!h) return fail(h.error().kind, fmt::format("{}: {}", link.describe(), h.error().message));
  c.checksum = nodes::checksum_text(h->checksum);
  c.for_serial = h->serial;
  c.session_id = h->session_id;
  if (h->serial != id.serial) {
    c.against_store = fmt::format("the calibration of {}, not of this node: flash its own", h->serial);
    return c;
  }
  if (!store) {
    c.against_store = "no store to compare with";
    return c;
  }
  auto rec_at =
      store->calibration_at(id.serial, store::utc_text(std::chrono::system_clock::now()), calib::kRecommendedMethod);
  if (!rec_at) return tl::unexpected(rec_at.error());
  if (!*rec_at) {
    c.against_store = fmt::format("the store has no calibration of {}", id.serial);
    return c;
  }
  for (const auto& f : (*rec_at)->files) {
    if (f.name != calib::node_calibration_file_name(id.serial)) continue;
    auto cal = calib::parse_calibration(f.content, f.name);
    if (!cal) return tl::unexpected(cal.error());
    const auto current = calib::checksum(*cal);
    c.current = current == *c.checksum;
    c.against_store = c.current ? fmt::format("the store's current (session {})", short_session((*rec_at)->session_id))
                                : fmt::format("not the store's current: that is {} (session {}); flash it",
                                              current.substr(0, 19), short_session((*rec_at)->session_id));
    return c;
  }
  c.against_store =
      fmt::format("the store's record of {} has no {}", id.serial, calib::node_calibration_file_name(id.serial));
  return c;
}

}  // namespace calbench::bench

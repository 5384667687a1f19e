#include "calib/references.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <set>

#include "core/file_name.hpp"
#include "core/text.hpp"
#include "core/yaml_fields.hpp"

namespace calbench::calib {

const char* to_string(Sensor s) {
  return s == Sensor::accel ? "accel" : "gyro";
}

const char* to_string(ReferenceKind k) {
  switch (k) {
    case ReferenceKind::static_known:
      return "static";
    case ReferenceKind::static_unknown:
      return "static (unknown orientation)";
    case ReferenceKind::rate:
      return "rate";
    case ReferenceKind::rotation:
      return "rotation";
    case ReferenceKind::transition:
      return "transition";
  }
  return "?";
}

const SegmentReference* References::find(const std::string& name) const {
  for (const auto& s : segments)
    if (s.name == name) return &s;
  return nullptr;
}

namespace {

struct Ctx {
  const std::string& source;
  std::string at(const YAML::Node& n) const { return fmt::format("{}:{}", source, n.Mark().line + 1); }
};

Error bad(const Ctx& c, const YAML::Node& n, const std::string& what) {
  return Error{ErrorKind::invalid_input, fmt::format("{}: {}", c.at(n), what)};
}

Expected<double> number(const Ctx& c, const YAML::Node& n, const std::string& field) {
  if (!n.IsScalar()) return tl::unexpected(bad(c, n, fmt::format("{} must be a number", field)));
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) return tl::unexpected(bad(c, n, fmt::format("{} must be a finite number", field)));
    return v;
  } catch (const YAML::Exception&) {
    return tl::unexpected(bad(c, n, fmt::format("{} must be a number, not {}", field, core::quote(n.Scalar()))));
  }
}

// A number for all three axes, or [x, y, z].
Expected<Eigen::Vector3d> vec3(const Ctx& c, const YAML::Node& n, const std::string& field, bool allow_scalar) {
  Eigen::Vector3d v;
  if (allow_scalar && n.IsScalar()) {
    auto x = number(c, n, field);
    if (!x) return tl::unexpected(x.error());
    v.setConstant(*x);
    return v;
  }
  if (!n.IsSequence() || n.size() != 3)
    return tl::unexpected(bad(c, n, fmt::format("{} must be {}[x, y, z]", field, allow_scalar ? "a number or " : "")));
  for (std::size_t i = 0; i < 3; ++i) {
    auto x = number(c, n[i], field);
    if (!x) return tl::unexpected(x.error());
    v[static_cast<int>(i)] = *x;
  }
  return v;
}

std::optional<Error> only_keys(const Ctx& c, const YAML::Node& map, const std::set<std::string>& allowed,
                               const std::string& what) {
  for (const auto& kv : map) {
    const auto key = kv.first.as<std::string>();
    if (!allowed.count(key)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      return bad(c, kv.first, fmt::format("unknown field {} in {} (allowed: {})", core::quote(key), what, list));
    }
  }
  return std::nullopt;
}

Expected<Datasheet> datasheet(const Ctx& c, const YAML::Node& n, const std::string& what) {
  if (!n.IsMap()) return tl::unexpected(bad(c, n, what + " must be a map {sensitivity: ..., offset: ...}"));
  if (auto e = only_keys(c, n, {"sensitivity", "offset", "noise_density"}, what)) return tl::unexpected(*e);
  if (!n["sensitivity"]) return tl::unexpected(bad(c, n, what + " has no 'sensitivity'"));
  if (!n["offset"]) return tl::unexpected(bad(c, n, what + " has no 'offset'"));
  Datasheet d;
  auto s = vec3(c, n["sensitivity"], what + ".sensitivity", true);
  if (!s) return tl::unexpected(s.error());
  auto o = vec3(c, n["offset"], what + ".offset", true);
  if (!o) return tl::unexpected(o.error());
  for (int i = 0; i < 3; ++i)
    if ((*s)[i] == 0) return tl::unexpected(bad(c, n["sensitivity"], what + ".sensitivity must not be 0"));
  d.sensitivity = *s;
  d.offset = *o;
  return d;
}

Expected<NodeInfo> node_info(const Ctx& c, const YAML::Node& n) {
  NodeInfo info;
  if (!n.IsMap()) return tl::unexpected(bad(c, n, "'node' must be a map"));
  if (auto e = only_keys(c, n, {"serial", "model", "firmware", "datasheet", "adc"}, "node")) return tl::unexpected(*e);
  if (!n["serial"] || !n["serial"].IsScalar() || n["serial"].Scalar().empty())
    return tl::unexpected(bad(c, n, "node has no 'serial'"));
  info.serial = n["serial"].Scalar();
  if (auto ok = core::check_file_name(info.serial, "node.serial"); !ok)
    return tl::unexpected(bad(c, n["serial"], ok.error().message));
  if (n["model"]) info.model = n["model"].Scalar();
  if (n["firmware"]) info.firmware = n["firmware"].Scalar();
  if (const auto ds = n["datasheet"]) {
    if (!ds.IsMap()) return tl::unexpected(bad(c, ds, "node.datasheet must be a map {accel: ..., gyro: ...}"));
    if (auto e = only_keys(c, ds, {"accel", "gyro"}, "node.datasheet")) return tl::unexpected(*e);
    if (ds["accel"]) {
      auto d = datasheet(c, ds["accel"], "node.datasheet.accel");
      if (!d) return tl::unexpected(d.error());
      info.accel_datasheet = *d;
    }
    if (ds["gyro"]) {
      auto d = datasheet(c, ds["gyro"], "node.datasheet.gyro");
      if (!d) return tl::unexpected(d.error());
      info.gyro_datasheet = *d;
    }
    for (auto [key, into] :
         {std::pair{"accel", &info.accel_noise_density}, std::pair{"gyro", &info.gyro_noise_density}})
      if (ds[key] && ds[key]["noise_density"]) {
        const std::string field = fmt::format("node.datasheet.{}.noise_density", key);
        auto v = vec3(c, ds[key]["noise_density"], field, true);
        if (!v) return tl::unexpected(v.error());
        if (!((*v).array() > 0).all() || !v->allFinite())
          return tl::unexpected(
              bad(c, ds[key]["noise_density"],
                  field + fmt::format(" must be above 0 ({}/√Hz)", key == std::string("accel") ? "g" : "°/s")));
        *into = *v;
      }
  }
  if (const auto adc = n["adc"]) {
    if (!adc.IsMap())
      return tl::unexpected(bad(c, adc, "node.adc must be {bits: N, signed: BOOL} or {min: A, max: B}"));
    if (auto e = only_keys(c, adc, {"bits", "signed", "min", "max"}, "node.adc")) return tl::unexpected(*e);
    AdcRange r;
    if (adc["bits"]) {
      auto b = number(c, adc["bits"], "node.adc.bits");
      if (!b) return tl::unexpected(b.error());
      if (*b < 2 || *b > 32 || std::floor(*b) != *b)
        return tl::unexpected(bad(c, adc["bits"], "node.adc.bits must be a whole number from 2 to 32"));
      const bool is_signed = adc["signed"] && adc["signed"].as<std::string>() == "true";
      const double span = std::ldexp(1.0, static_cast<int>(*b));
      r.min = is_signed ? -span / 2 : 0;
      r.max = is_signed ? span / 2 - 1 : span - 1;
    } else if (adc["min"] && adc["max"]) {
      auto lo = number(c, adc["min"], "node.adc.min");
      auto hi = number(c, adc["max"], "node.adc.max");
      if (!lo) return tl::unexpected(lo.error());
      if (!hi) return tl::unexpected(hi.error());
      if (*hi <= *lo) return tl::unexpected(bad(c, adc, "node.adc.max must be above node.adc.min"));
      r.min = *lo;
      r.max = *hi;
    } else {
      return tl::unexpected(bad(c, adc, "node.adc needs 'bits' or both 'min' and 'max'"));
    }
    info.adc = r;
  }
  return info;
}

Expected<SegmentReference> segment(const Ctx& c, const std::string& name, const YAML::Node& key, const YAML::Node& n) {
  SegmentReference s;
  s.name = name;
  s.line = key.Mark().line + 1;
  const std::string what = fmt::format("segment '{}'", name);
  if (!n.IsMap())
    return tl::unexpected(bad(c, key, what + " must be a map such as {static: [0, 0, 1]} or {rate_dps: [0, 0, 200]}"));
  if (auto e = only_keys(c, n, {"static", "rate_dps", "rotation_deg", "between", "use", "axis"}, what))
    return tl::unexpected(*e);
  const int kinds =
      (n["static"] ? 1 : 0) + (n["rate_dps"] ? 1 : 0) + (n["rotation_deg"] ? 1 : 0) + (n["between"] ? 1 : 0);
  if (kinds != 1)
    return tl::unexpected(bad(c, key, what + " needs exactly one of 'static', 'rate_dps', 'rotation_deg', 'between'"));
  if (const auto bt = n["between"]) {
    if (!bt.IsSequence() || bt.size() != 2 || !bt[0].IsScalar() || !bt[1].IsScalar())
      return tl::unexpected(bad(c, bt, what + ".between must be [static_before, static_after]"));
    s.kind = ReferenceKind::transition;
    s.from = bt[0].Scalar();
    s.to = bt[1].Scalar();
  } else if (const auto st = n["static"]) {
    if (st.IsScalar() && st.Scalar() == "unknown") {
      s.kind = ReferenceKind::static_unknown;
    } else {
      auto v = vec3(c, st, what + ".static", false);
      if (!v) return tl::unexpected(bad(c, st, what + ".static must be [x, y, z] in g or 'unknown'"));
      const double norm = v->norm();
      if (norm < 0.95 || norm > 1.05)
        return tl::unexpected(bad(c, st,
                                  fmt::format("{}.static [{}, {}, {}] has magnitude {:.3f} g; a static "
                                              "accelerometer reads 1 g",
                                              what, (*v)[0], (*v)[1], (*v)[2], norm)));
      s.kind = ReferenceKind::static_known;
      s.value = *v / norm;  // 3-digit cosines in files: make the direction exact
    }
  } else if (const auto r = n["rate_dps"]) {
    auto v = vec3(c, r, what + ".rate_dps", false);
    if (!v) return tl::unexpected(v.error());
    s.kind = ReferenceKind::rate;
    s.value = *v;
  } else {
    const auto rot = n["rotation_deg"];
    auto v = vec3(c, rot, what + ".rotation_deg", false);
    if (!v) return tl::unexpected(v.error());
    if (v->norm() == 0) return tl::unexpected(bad(c, rot, what + ".rotation_deg must not be [0, 0, 0]; use static"));
    s.kind = ReferenceKind::rotation;
    s.value = *v;
  }
  if (const auto u = n["use"]) {
    const auto t = u.Scalar();
    if (t == "fit")
      s.use = SegmentUse::fit;
    else if (t == "verify")
      s.use = SegmentUse::verify;
    else
      return tl::unexpected(bad(c, u, fmt::format("{}.use must be 'fit' or 'verify', not {}", what, core::quote(t))));
  }
  if (const auto a = n["axis"]) {
    const auto t = a.Scalar();
    if (t == "x")
      s.tilt_axis = 0;
    else if (t == "y")
      s.tilt_axis = 1;
    else if (t == "z")
      s.tilt_axis = 2;
    else
      return tl::unexpected(bad(c, a, fmt::format("{}.axis must be x, y or z, not {}", what, core::quote(t))));
  }
  return s;
}

}  // namespace

namespace {
Expected<References> parse_references_root(const YAML::Node& root, const std::string& source);
}  // namespace

Expected<References> parse_references(const std::string& yaml_text, const std::string& source) {
  if (auto utf8 = core::check_utf8_file(yaml_text, source); !utf8) return tl::unexpected(utf8.error());
  try {
    return parse_references_root(YAML::Load(yaml_text), source);
  } catch (const YAML::Exception& e) {
    // A key that is not text, a conversion yaml-cpp refuses: named with its line.
    return tl::unexpected(core::yaml_error(e, source));
  }
}

namespace {

Expected<References> parse_references_root(const YAML::Node& root, const std::string& source) {
  const Ctx c{source};
  if (!root.IsMap())
    return fail(ErrorKind::invalid_input, fmt::format("{}: expected a map with 'node' and 'segments'", source));
  if (auto e = only_keys(c, root, {"node", "segments"}, "the references file")) return tl::unexpected(*e);
  References refs;
  refs.source = source;
  if (!root["node"])
    return fail(ErrorKind::invalid_input, fmt::format("{}: no 'node' section (serial, datasheet)", source));
  auto node = node_info(c, root["node"]);
  if (!node) return tl::unexpected(node.error());
  refs.node = std::move(*node);
  if (const auto segs = root["segments"]) {
    if (!segs.IsMap() && !segs.IsNull())
      return tl::unexpected(bad(c, segs, "'segments' must be a map of segment name to reference"));
    std::set<std::string> seen;
    for (const auto& kv : segs) {
      const auto name = kv.first.as<std::string>();
      if (auto ok = core::check_file_name(name, "segment name"); !ok)
        return tl::unexpected(bad(c, kv.first, ok.error().message));
      if (!seen.insert(name).second)
        return tl::unexpected(bad(c, kv.first, fmt::format("segment '{}' is given twice", name)));
      auto s = segment(c, name, kv.first, kv.second);
      if (!s) return tl::unexpected(s.error());
      refs.segments.push_back(std::move(*s));
    }
    for (const auto& s : refs.segments) {
      if (s.kind != ReferenceKind::transition) continue;
      for (const auto& end : {s.from, s.to}) {
        const auto* e = refs.find(end);
        if (!e || !e->is_static())
          return fail(ErrorKind::invalid_input,
                      fmt::format("{}:{}: segment '{}'.between names {}, which is not a static segment of this file",
                                  source, s.line, s.name, core::quote(end)));
      }
    }
  }
  return refs;
}

}  // namespace

std::string to_yaml(const References& refs) {
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "node" << YAML::Value << YAML::Flow << YAML::BeginMap;
  out << YAML::Key << "serial" << YAML::Value << YAML::DoubleQuoted << refs.node.serial;
  if (!refs.node.model.empty()) out << YAML::Key << "model" << YAML::Value << refs.node.model;
  if (!refs.node.firmware.empty()) out << YAML::Key << "firmware" << YAML::Value << refs.node.firmware;
  auto ds = [&](const char* key, const Datasheet& d) {
    out << YAML::Key << key << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "sensitivity" << YAML::Value << YAML::BeginSeq << d.sensitivity[0] << d.sensitivity[1]
        << d.sensitivity[2] << YAML::EndSeq;
    out << YAML::Key << "offset" << YAML::Value << YAML::BeginSeq << d.offset[0] << d.offset[1] << d.offset[2]
        << YAML::EndSeq << YAML::EndMap;
  };
  if (refs.node.accel_datasheet || refs.node.gyro_datasheet) {
    out << YAML::Key << "datasheet" << YAML::Value << YAML::BeginMap;
    if (refs.node.accel_datasheet) ds("accel", *refs.node.accel_datasheet);
    if (refs.node.gyro_datasheet) ds("gyro", *refs.node.gyro_datasheet);
    out << YAML::EndMap;
  }
  if (refs.node.adc)
    out << YAML::Key << "adc" << YAML::Value << YAML::BeginMap << YAML::Key << "min" << YAML::Value
        << refs.node.adc->min << YAML::Key << "max" << YAML::Value << refs.node.adc->max << YAML::EndMap;
  out << YAML::EndMap;
  out << YAML::Key << "segments" << YAML::Value << YAML::BeginMap;
  for (const auto& s : refs.segments) {
    out << YAML::Key << s.name << YAML::Value << YAML::Flow << YAML::BeginMap;
    const char* key = s.kind == ReferenceKind::rate         ? "rate_dps"
                      : s.kind == ReferenceKind::rotation   ? "rotation_deg"
                      : s.kind == ReferenceKind::transition ? "between"
                                                            : "static";
    out << YAML::Key << key << YAML::Value;
    if (s.kind == ReferenceKind::static_unknown)
      out << "unknown";
    else if (s.kind == ReferenceKind::transition)
      out << YAML::BeginSeq << s.from << s.to << YAML::EndSeq;
    else
      out << YAML::BeginSeq << s.value[0] << s.value[1] << s.value[2] << YAML::EndSeq;
    if (s.use == SegmentUse::verify) out << YAML::Key << "use" << YAML::Value << "verify";
    if (s.tilt_axis != 0)
      out << YAML::Key << "axis" << YAML::Value << std::string(1, static_cast<char>('x' + s.tilt_axis));
    out << YAML::EndMap;
  }
  out << YAML::EndMap << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace calbench::calib

#include "bench/node_record.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "devices/nodes/calibration_record.hpp"

namespace calbench::bench {
namespace nodes = devices::nodes;

std::uint32_t unix_seconds(const std::string& utc) {
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, s = 0;
  if (std::sscanf(utc.c_str(), "%d-%d-%dT%d:%d:%d", &y, &mo, &d, &h, &mi, &s) != 6) return 0;
  const std::chrono::year_month_day ymd{std::chrono::year(y), std::chrono::month(static_cast<unsigned>(mo)),
                                        std::chrono::day(static_cast<unsigned>(d))};
  if (!ymd.ok()) return 0;
  const auto days = std::chrono::sys_days(ymd).time_since_epoch().count();
  const long long t = static_cast<long long>(days) * 86400 + h * 3600 + mi * 60 + s;
  return t < 0 || t > 0xFFFFFFFFLL ? 0 : static_cast<std::uint32_t>(t);
}

namespace {

Expected<nodes::RecordModel> model_of(const std::optional<calib::SensorCalibration>& section, const char* sensor) {
  nodes::RecordModel r;
  if (!section) return r;
  const auto& m = section->model;
  auto& p = r.parameters;
  if (const auto* l = std::get_if<calib::PerAxisLinear>(&m)) {
    r.kind = 1;
    for (int i = 0; i < 3; ++i) p.push_back(l->sensitivity[i]);
    for (int i = 0; i < 3; ++i) p.push_back(l->offset[i]);
  } else if (const auto* pw = std::get_if<calib::Piecewise>(&m)) {
    r.kind = 2;
    for (std::size_t a = 0; a < 3; ++a) {
      const auto& axis = pw->axes[a];
      if (axis.counts.size() > 255)
        return fail(
            ErrorKind::invalid_input,
            fmt::format("the {} section has {} knots an axis; a record holds up to 255", sensor, axis.counts.size()));
      r.knots[a] = static_cast<std::uint8_t>(axis.counts.size());
      p.insert(p.end(), axis.counts.begin(), axis.counts.end());
      p.insert(p.end(), axis.values.begin(), axis.values.end());
    }
  } else {
    const auto& x = std::get<calib::MatrixModel>(m);
    r.kind = 3;
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 3; ++col) p.push_back(x.matrix(row, col));
    for (const auto* v : {&x.bias, &x.normaliser, &x.quadratic, &x.cubic})
      for (int i = 0; i < 3; ++i) p.push_back((*v)[i]);
  }
  if (section->thermal) {
    const auto& t = *section->thermal;
    for (const auto& a : t.axes)
      if (a.bias.order() > 3 || a.scale.order() > 3)
        return fail(ErrorKind::invalid_input,
                    fmt::format("the {} section's thermal polynomials are of order {}; a node kit holds up to 3",
                                sensor, std::max(a.bias.order(), a.scale.order())));
    r.thermal = true;
    p.insert(p.end(), {t.reference_c, t.min_c, t.max_c, t.pivot[0], t.pivot[1], t.pivot[2]});
    for (bool scale : {false, true})
      for (const auto& a : t.axes) {
        const auto& c = (scale ? a.scale : a.bias).coefficients;
        for (std::size_t k = 0; k < 3; ++k) p.push_back(k < c.size() ? c[k] : 0.0);
      }
  }
  return r;
}

}  // namespace

Expected<std::vector<std::uint8_t>> node_record_of(const calib::CalibrationFile& file, const std::string& session_id) {
  nodes::RecordContent c;
  auto sum = nodes::parse_checksum(calib::checksum(file));
  if (!sum) return tl::unexpected(sum.error());
  c.checksum = *sum;
  c.serial = file.serial;
  c.session_id = session_id;
  c.created_s = unix_seconds(file.created_utc);
  auto accel = model_of(file.accel, "accel");
  if (!accel) return tl::unexpected(accel.error());
  auto gyro = model_of(file.gyro, "gyro");
  if (!gyro) return tl::unexpected(gyro.error());
  c.accel = std::move(*accel);
  c.gyro = std::move(*gyro);
  return nodes::encode_record(c);
}

}  // namespace calbench::bench

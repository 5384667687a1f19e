#pragma once
// Units shared by every library: angles are degrees at the edges (files, the
// page, instruments) and radians inside the maths.
#include <numbers>

namespace calbench::core {

inline constexpr double kDeg = 180.0 / std::numbers::pi;  // degrees per radian
inline constexpr double kRad = std::numbers::pi / 180.0;  // radians per degree

}  // namespace calbench::core

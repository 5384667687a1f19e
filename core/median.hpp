#pragma once
// The median of a copy of the values (the upper one of an even count): nth_element, O(n).
#include <algorithm>
#include <cstddef>
#include <vector>

namespace calbench::core {

inline double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace calbench::core

// imu_tk's whitespace 't x y z' layout: the input split into an accelerometer
// and a gyroscope file at the first NUL byte.
#include <string_view>

#include "calib/recording.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::string input = fuzz::text(data, size);
  const auto cut = input.find('\0');
  const std::string_view text(input);
  if (cut == std::string::npos) {
    (void)calib::parse_xyz_columns(text, "acc.mat", std::nullopt, "");
    return 0;
  }
  auto rec = calib::parse_xyz_columns(text.substr(0, cut), "acc.mat", text.substr(cut + 1), "gyr.mat");
  if (rec && !rec->has_gyro) fuzz::broken("a pair of files read without its gyroscope");
  return 0;
}

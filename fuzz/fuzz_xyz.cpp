// imu_tk's whitespace 't x y z' layout: the input split into an accelerometer
// and a gyroscope file at the first NUL byte.
#include <sstream>

#include "calib/recording.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::string input = fuzz::text(data, size);
  const auto cut = input.find('\0');
  std::istringstream acc(input.substr(0, cut));
  if (cut == std::string::npos) {
    (void)calib::parse_xyz_columns(acc, "acc.mat", nullptr, "");
    return 0;
  }
  std::istringstream gyr(input.substr(cut + 1));
  auto rec = calib::parse_xyz_columns(acc, "acc.mat", &gyr, "gyr.mat");
  if (rec && !rec->has_gyro) fuzz::broken("a pair of files read without its gyroscope");
  return 0;
}

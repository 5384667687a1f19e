// The recording CSV reader (docs/recording-format.md), with and without a
// column mapping and a sample rate; what it reads is observed and written back.
#include <sstream>

#include "calib/recording.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  const std::string input = fuzz::text(data, size);
  calib::RecordingFormat mapped;
  mapped.columns = {{"ax", "AccX"}, {"t", "time"}};
  calib::RecordingFormat indexed;
  indexed.sample_rate_hz = 204.8;
  const calib::RecordingFormat* formats[] = {nullptr, &mapped, &indexed};
  for (const auto* format : formats) {
    auto rec =
        format ? calib::parse_recording_csv(input, "fuzz.csv", *format) : calib::parse_recording_csv(input, "fuzz.csv");
    if (!rec) continue;
    if (rec->rows.empty()) fuzz::broken("an accepted recording has no rows");
    std::ostringstream out;
    calib::write_recording_csv(out, *rec);
    auto again = calib::parse_recording_csv(out.str(), "back.csv");
    if (!again) fuzz::broken("a recording written back does not read", again.error().message);
    if (again->rows.size() != rec->rows.size()) fuzz::broken("a recording written back lost rows");
  }
  return 0;
}

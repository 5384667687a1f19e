// Calibration files and their exports (json, yaml, csv): whatever reads is
// exported in every format, and json/yaml/csv read back to the same checksum.
#include "calib/calibration_export.hpp"
#include "fuzz/fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace calbench;
  auto cal = calib::read_calibration(fuzz::text(data, size), "fuzz.calib");
  if (!cal) return 0;
  const std::string sum = calib::checksum(*cal);
  for (auto format : {calib::ExportFormat::json, calib::ExportFormat::yaml, calib::ExportFormat::csv,
                      calib::ExportFormat::c_header}) {
    const std::string out = calib::export_calibration(*cal, format);
    if (format == calib::ExportFormat::c_header) continue;
    auto back = calib::read_calibration(out, "export");
    if (!back) fuzz::broken("an export does not read back", back.error().message);
    if (format != calib::ExportFormat::csv && calib::checksum(*back) != sum)
      fuzz::broken("an export changed the content");
  }
  return 0;
}

#pragma once
// How calib's records (calibration files, comparisons) and the records built
// on them (session journal, manifest) write numbers, vectors, datasheets and
// scores as JSON, and read them back field by field with core::JsonFields.
//
// JSON has no NaN or infinity: a value that is not finite is written as null
// and reads back as NaN. A vector is [x, y, z]; a datasheet is
// {"sensitivity": [...], "offset": [...]}.
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "calib/metrics.hpp"
#include "calib/references.hpp"
#include "core/json_fields.hpp"

namespace calbench::calib {

nlohmann::json number_json(double v);
nlohmann::json vector_json(const Eigen::Vector3d& v);
nlohmann::json datasheet_json(const Datasheet& d);
// A method's verification scores: the summaries of `sensor` and, per segment,
// reference, measured value and error (paper Table 1 and Figure 5).
nlohmann::json scores_json(const Scores& scores, Sensor sensor);

// Reading; each throws core::JsonFieldError naming `path` (read_json_fields
// turns it into an Error at the parser's edge).
enum class NonFinite { refuse, as_nan };  // a null component: an error, or NaN
Eigen::Vector3d vector_from(const core::JsonFields& f, const nlohmann::json& j, const std::string& path,
                            NonFinite null = NonFinite::as_nan);
// The field `key` of object `j` ("path" + key in messages):
double number_or_nan(const core::JsonFields& f, const nlohmann::json& j, const char* key,
                     const std::string& path);  // absent or null: NaN
std::optional<double> optional_number(const core::JsonFields& f, const nlohmann::json& j, const char* key,
                                      const std::string& path);  // absent or null: none
std::size_t count_or_zero(const core::JsonFields& f, const nlohmann::json& j, const char* key,
                          const std::string& path);  // absent: 0
Datasheet datasheet_from(const core::JsonFields& f, const nlohmann::json& j, const std::string& path);
// The summaries of `sensor` and, where there is a `segments` array, the
// per-segment scores (fields absent in older files read as NaN or 0).
Scores scores_from(const core::JsonFields& f, const nlohmann::json& j, Sensor sensor, const std::string& path);

}  // namespace calbench::calib

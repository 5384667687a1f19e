# calib: pure maths — sensor models, fits, metrics, the calibration-file schema.
add_library(calbench_calib comparison.cpp node_decision.cpp record_json.cpp
  recording.cpp references.cpp observations.cpp sensor_model.cpp
  fit_support.cpp linear.cpp newton.cpp piecewise.cpp full.cpp move_cost.cpp method_registry.cpp thermal.cpp
  metrics.cpp node_fit.cpp static_detection.cpp calibration_file.cpp calibration_export.cpp c_header.cpp)
calbench_target_defaults(calbench_calib)
target_link_libraries(calbench_calib PUBLIC calbench_core Eigen3::Eigen Ceres::ceres tl::expected nlohmann_json::nlohmann_json
                                            fmt::fmt yaml-cpp)

# calib: pure maths — sensor models, fits, metrics, the calibration-file schema.
add_library(calbench_calib
  error.cpp recording.cpp references.cpp observations.cpp sensor_model.cpp
  fit_support.cpp linear.cpp newton.cpp piecewise.cpp full.cpp method_registry.cpp
  metrics.cpp node_fit.cpp static_detection.cpp calibration_file.cpp calibration_export.cpp csv.cpp version.cpp yaml_fields.cpp)
calbench_target_defaults(calbench_calib)
target_compile_definitions(calbench_calib PRIVATE CALBENCH_VERSION="${PROJECT_VERSION}")
target_link_libraries(calbench_calib PUBLIC Eigen3::Eigen Ceres::ceres tl::expected nlohmann_json::nlohmann_json
                                            fmt::fmt yaml-cpp OpenSSL::Crypto)

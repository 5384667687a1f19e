# Speed is shown here, never asserted in tests.
add_executable(bench_methods bench_methods.cpp)
calbench_target_defaults(bench_methods)
target_link_libraries(bench_methods PRIVATE calbench_calib calbench_devices benchmark::benchmark)

if(TARGET calbench_usb_mock)
  add_executable(bench_nodes bench_nodes.cpp)
  calbench_target_defaults(bench_nodes)
  target_link_libraries(bench_nodes PRIVATE calbench_devices calbench_usb_mock benchmark::benchmark)
endif()

# Loading recordings, and imu_tk's recording as `calbench compare` fits it.
add_executable(bench_loading bench_loading.cpp)
calbench_target_defaults(bench_loading)
target_link_libraries(bench_loading PRIVATE calbench_bench benchmark::benchmark)
add_executable(bench_imu_tk bench_imu_tk.cpp)
calbench_target_defaults(bench_imu_tk)
target_compile_definitions(bench_imu_tk PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(bench_imu_tk PRIVATE calbench_bench benchmark::benchmark)

# The calibration store: history among 100 000 records, recording a 32-node session.
add_executable(bench_store bench_store.cpp)
calbench_target_defaults(bench_store)
target_link_libraries(bench_store PRIVATE calbench_store fmt::fmt benchmark::benchmark)

# The station page's cost per event: published, streamed to open pages.
add_executable(bench_station bench_station.cpp)
calbench_target_defaults(bench_station)
target_link_libraries(bench_station PRIVATE calbench_serve benchmark::benchmark PkgConfig::HTTPLIB)

# The station's cost end to end: a real-time rehearsal run with 8 simulated
# nodes, by `calbench run` and from `calbench serve` (minutes: not in CI's smoke pass).
if(TARGET calbench_test_support)
  add_executable(bench_station_run bench_station_run.cpp)
  calbench_target_defaults(bench_station_run)
  target_link_libraries(bench_station_run PRIVATE calbench_test_browser calbench_bench PkgConfig::HTTPLIB CLI11::CLI11)
  add_dependencies(bench_station_run calbench)
  # The station under load: idle connections, slow senders and event streams held while runs go on.
  add_executable(bench_station_load bench_station_load.cpp)
  calbench_target_defaults(bench_station_load)
  target_link_libraries(bench_station_load PRIVATE calbench_test_support CLI11::CLI11 nlohmann_json::nlohmann_json)
  add_dependencies(bench_station_load calbench)
endif()

# Every benchmark that fits may load the full model's solver (core/module.hpp).
foreach(b bench_methods bench_loading bench_imu_tk bench_station bench_station_run)
  if(TARGET ${b})
    add_dependencies(${b} calbench_full)
  endif()
endforeach()

# Decoding a serial node's stream, per format (docs/notes/serial-nodes.md).
add_executable(bench_serial_nodes bench_serial_nodes.cpp)
calbench_target_defaults(bench_serial_nodes)
target_link_libraries(bench_serial_nodes PRIVATE calbench_bench benchmark::benchmark)

# calbench noise's analysis of a 3 h, 1 kHz, 6-axis still capture.
add_executable(bench_noise bench_noise.cpp)
calbench_target_defaults(bench_noise)
target_link_libraries(bench_noise PRIVATE calbench_calib calbench_devices benchmark::benchmark)

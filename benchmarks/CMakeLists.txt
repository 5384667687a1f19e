# Speed is shown here, never asserted in tests.
add_executable(bench_methods bench_methods.cpp)
calbench_target_defaults(bench_methods)
target_link_libraries(bench_methods PRIVATE calbench_calib calbench_devices benchmark::benchmark)

if(TARGET calbench_usb_mock)
  add_executable(bench_nodes bench_nodes.cpp)
  calbench_target_defaults(bench_nodes)
  target_link_libraries(bench_nodes PRIVATE calbench_devices calbench_usb_mock benchmark::benchmark)
endif()

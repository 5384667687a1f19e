# Speed is shown here, never asserted in tests.
add_executable(bench_methods bench_methods.cpp)
calbench_target_defaults(bench_methods)
target_link_libraries(bench_methods PRIVATE calbench_calib calbench_devices benchmark::benchmark)

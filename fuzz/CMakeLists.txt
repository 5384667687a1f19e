# libFuzzer harnesses, one per parser (clang only: -DCALBENCH_FUZZ=ON). The
# libraries are built with -fsanitize=fuzzer-no-link (coverage) by
# calbench_target_defaults; each harness links libFuzzer's main. Seed corpora:
# fixtures/fuzz/<harness>/. scripts/fuzz runs them.
set(CALBENCH_FUZZ_HARNESSES recording_csv xyz references calibration procedure bench_file profile node_stream
    modbus_rtu modbus_tcp journal manifest serial_nodes node_kit)
foreach(name IN LISTS CALBENCH_FUZZ_HARNESSES)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  calbench_target_defaults(fuzz_${name})
  target_link_libraries(fuzz_${name} PRIVATE calbench_bench)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_node_kit PRIVATE calbench_node_kit)

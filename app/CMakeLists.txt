# app: the calbench command line. One file per command (cmd_*.cpp), the option
# parsing and printers they share, and main.cpp, the shim. The library is what
# the tests link; no other library includes it (scripts/check-includes).
add_library(calbench_cli cli.cpp options.cpp output.cpp instrument_options.cpp run_printer.cpp
  cmd_apply.cpp cmd_check.cpp cmd_data.cpp cmd_export.cpp cmd_noise.cpp cmd_sync.cpp cmd_fit.cpp cmd_instruments.cpp cmd_nodes.cpp cmd_flash.cpp
  cmd_report.cpp cmd_run.cpp cmd_serve.cpp cmd_store.cpp cmd_synth.cpp)
calbench_target_defaults(calbench_cli)
target_link_libraries(calbench_cli PUBLIC calbench_bench CLI11::CLI11)

add_executable(calbench main.cpp)
calbench_target_defaults(calbench)
target_link_libraries(calbench PRIVATE calbench_cli)
set_target_properties(calbench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# The modules it loads (core/module.hpp) are built with it.
get_property(modules GLOBAL PROPERTY CALBENCH_MODULES)
add_dependencies(calbench ${modules})

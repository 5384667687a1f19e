# bench: the command line, the procedure engine, sessions and benches.
add_library(calbench_bench inputs.cpp output.cpp stream.cpp data_files.cpp cmd_data.cpp report_folder.cpp cmd_fit.cpp cmd_apply.cpp cmd_synth.cpp
  instrument_options.cpp cmd_instruments.cpp node_sources.cpp cmd_nodes.cpp cmd_run.cpp run_session.cpp run_printer.cpp cmd_report.cpp cmd_export.cpp cmd_check.cpp bench_check.cpp cli.cpp
  procedure/procedure.cpp session/session.cpp session/journal_records.cpp session/manifest.cpp benchfile/bench_file.cpp engine/bench.cpp engine/sim_bench.cpp engine/real_bench.cpp engine/rehearsal.cpp engine/operator.cpp fit_outputs.cpp
  engine/measurements.cpp engine/progress.cpp engine/engine.cpp engine/finish.cpp engine/run_events.cpp
  engine/run_records.cpp engine/plan.cpp store_records.cpp store_use.cpp cmd_store.cpp stop_signals.cpp)
calbench_target_defaults(calbench_bench)
target_compile_definitions(calbench_bench PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(calbench_bench PUBLIC calbench_calib calbench_devices calbench_reports calbench_store CLI11::CLI11 spdlog::spdlog)


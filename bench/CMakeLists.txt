# bench: the procedure engine, sessions, procedures, the bench file, and the
# services the command line and the station call. Nothing here knows of a
# command line (that is app/).
add_library(calbench_bench inputs.cpp stream.cpp session_noise.cpp session_sync.cpp session_positioner.cpp data_files.cpp profiles.cpp report_folder.cpp export_sources.cpp node_sources.cpp node_calibrations.cpp node_record.cpp
  run_session.cpp bench_check.cpp fit_outputs.cpp store_records.cpp store_use.cpp node_history.cpp stop_signals.cpp
  procedure/procedure.cpp session/session.cpp session/journal_records.cpp session/manifest.cpp benchfile/bench_file.cpp
  engine/bench.cpp engine/sim_bench.cpp engine/real_bench.cpp engine/rehearsal.cpp engine/operator.cpp
  engine/measurements.cpp engine/progress.cpp engine/engine.cpp engine/finish.cpp engine/run_events.cpp
  engine/run_records.cpp engine/live_allan.cpp engine/plan.cpp engine/needs.cpp who_answers.cpp serial_nodes.cpp simulated_nodes.cpp
  engine/positioner.cpp engine/positioner_plan.cpp)
calbench_target_defaults(calbench_bench)
target_compile_definitions(calbench_bench PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(calbench_bench PUBLIC calbench_calib calbench_devices calbench_reports calbench_store spdlog::spdlog)

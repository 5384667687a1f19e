#include "app/options.hpp"

#include "app/commands.hpp"
#include "bench/simulated_nodes.hpp"

namespace calbench::cli {

void add_recording_options(CLI::App& app, bench::RecordingOptions& o) {
  app.add_option("--format", o.format,
                 "recording format: csv (segment,t,ax,...), xyz (whitespace 't x y z', "
                 "accelerometer; gyroscope in --gyro-file) or auto (by the first line)")
      ->check(CLI::IsMember({"auto", "csv", "xyz"}))
      ->default_val("auto");
  app.add_option("--gyro-file", o.gyro_file, "xyz format: the gyroscope's 't x y z' file, same time stamps");
  app.add_option("--column", o.columns,
                 "map one of our columns to the file's: OURS=THEIRS, e.g. --column ax=AccX "
                 "(ours: segment, t, ax..az, gx..gz, temp_c, index)");
  app.add_option("--sample-rate", o.sample_rate_hz, "Hz; turns a sample-index column into t when the file has no t")
      ->check(CLI::PositiveNumber);
}

void add_input_options(CLI::App& app, bench::InputOptions& o) {
  add_recording_options(app, o.recording);
  app.add_option("--refs", o.refs, "references file (YAML): node identity, datasheet, what each segment was");
  app.add_option("--serial", o.serial, "node serial when no references file is given (default: the file name)");
  app.add_flag("--detect-static", o.detect_static,
               "segment an unlabelled recording into static intervals of unknown orientation");
  app.add_option("--min-static", o.detection.min_duration_s, "seconds: shortest static interval --detect-static uses")
      ->default_val(1.0);
  app.add_option("--static-window", o.detection.window_s, "seconds: variance window of --detect-static")
      ->default_val(0.5);
}

void add_node_source_options(CLI::App& app, bench::NodeSourceOptions& o) {
  app.add_option("--sim", o.sim, "use N simulated nodes instead of the USB bus")
      ->check(CLI::Range(1, bench::kMaxSimulatedNodes));
  app.add_option("--sim-as", o.sim_as,
                 "what the simulated nodes are: usb (the default), text-lines, witmotion-0x55, mavlink2 or a node "
                 "profile, for all of them, or KIND:COUNT,… adding up to --sim (usb:2,mavlink2:2,text-lines:2; the "
                 "USB nodes first)");
  app.add_option("--seed", o.seed, "seed of the simulated nodes")->default_val(1);
  app.add_option("--vid-pid", o.vid_pid, "USB vendor:product id of the nodes, hexadecimal")->default_val("1209:0001");
  app.add_option("--node", o.serials, "only the node with this serial (repeat for several)");
  add_deprecated_option(&app, "--serial", "--node", o.serials);
}

void add_store_options(CLI::App* cmd, bench::StoreOptions& o, bool with_operator) {
  cmd->add_option("--store", o.store,
                  "calibration store: sqlite:PATH, postgresql://… (or a libpq connection string such as "
                  "'service=NAME'), or none; default $CALBENCH_STORE, else "
                  "sqlite:$XDG_DATA_HOME/calbench/calbench.db");
  if (with_operator)
    cmd->add_option("--operator", o.operator_name, "who does this, as the store records it (default: the login name)");
}

}  // namespace calbench::cli

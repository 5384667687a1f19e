#pragma once
// The command-line options of the services commands share: which recording
// (fit, compare, apply), which nodes (nodes, stream) and which store. The
// option structs are bench's; only their spelling on the command line is here.
#include <CLI/CLI.hpp>

#include "bench/inputs.hpp"
#include "bench/node_sources.hpp"
#include "bench/store_use.hpp"

namespace calbench::cli {

void add_recording_options(CLI::App& app, bench::RecordingOptions& o);
void add_input_options(CLI::App& app, bench::InputOptions& o);  // the recording's options and the references'
void add_node_source_options(CLI::App& app, bench::NodeSourceOptions& o);
void add_store_options(CLI::App* cmd, bench::StoreOptions& o, bool with_operator);

}  // namespace calbench::cli

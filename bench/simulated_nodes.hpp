#pragma once
// The simulated nodes a bench may hold, wherever they are asked for: `--sim N` (and `--sim-as`)
// of run, check, nodes and stream, a bench file's nodes.simulated (and `as:`), the station's Start.
// One limit, one reading of the mix and one way to build its serial nodes, so no command takes
// what another refuses or builds another bracket from the same words.
#include <memory>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "devices/nodes/node_stream.hpp"
#include "devices/sim/sim_serial_node.hpp"

namespace calbench::bench {

constexpr int kMaxSimulatedNodes = 32;

// What each simulated node is, in the bracket's order: "" a USB node (calbench's protocol), else
// the node profile a serial node streams by (docs/node-profiles.md).
using SimulatedNodeMix = std::vector<std::string>;

// `--sim-as` / `as:`: a kind for all `total` nodes ("mavlink2"), or kinds with counts that add up
// to it ("usb:2,mavlink2:2,text-lines:2"). A kind is `usb`, a serial format (its shipped profile:
// text-lines is csv-imu, witmotion-0x55 witmotion-wt901-0x55, mavlink2 mavlink-raw-imu) or a node
// profile's name. Empty text: every node USB.
Expected<SimulatedNodeMix> parse_simulated_mix(const std::string& text, int total);
// The same mix said back ("usb:2,mavlink-raw-imu:2"), for the session's manifest and messages.
std::string to_string(const SimulatedNodeMix& mix);
// How many of the mix are USB nodes (they come first: SIM0001 on).
int usb_nodes(const SimulatedNodeMix& mix);

// The mix's serial nodes, powered up, each numbered after the USB ones (bench_serial_node), on
// `clock`, feeling `world` and `temperature` (none: still and at its truth's reference).
Expected<std::vector<std::unique_ptr<devices::sim::SimSerialNode>>> make_serial_nodes(
    const SimulatedNodeMix& mix, std::uint64_t seed, const devices::sim::HostClock& clock,
    const decltype(devices::sim::SimSerialNodeOptions::world)& world = {},
    const decltype(devices::sim::SimSerialNodeOptions::temperature)& temperature = {});
// One of them as a capture reads it: in process, through its profile's decoder.
std::unique_ptr<devices::nodes::NodeStream> stream_of(devices::sim::SimSerialNode& node,
                                                      const devices::sim::HostClock& clock);

}  // namespace calbench::bench

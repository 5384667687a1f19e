#pragma once
// The simulated nodes a bench may hold, wherever they are asked for: `--sim N` (and `--sim-as`)
// of run, check, nodes and stream, a bench file's nodes.simulated (and `as:`), the station's Start.
// One limit and one reading of the mix, so no command takes what another refuses.
#include <string>
#include <vector>

#include "core/error.hpp"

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

}  // namespace calbench::bench

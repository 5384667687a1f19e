#pragma once
// The most simulated nodes a bench may hold, wherever they are asked for:
// `--sim` of run, check, nodes and stream, a bench file's nodes.simulated,
// the station's Start. One number, so no command takes what another refuses.
namespace calbench::bench {

constexpr int kMaxSimulatedNodes = 32;

}  // namespace calbench::bench

#pragma once
// A simulated serial node on a pseudo-terminal, in real time: a SimSerialNode on the steady clock,
// whose bytes a thread writes to the pty's master as they come off its line, so that a program
// opens the slave (`/dev/pts/N`) as it would a node's USB CDC-ACM port. `calbench sim` and the
// tests serve serial nodes this way; the simulated bench uses SimSerialNode in process instead
// (its clock is virtual). unplug() closes the master: a reader's port reads as gone, and opening
// it again fails (its number stays taken until the node is destroyed). While nobody reads,
// at most 8 KiB wait for a reader (a line's adapter drops the rest).
#include <atomic>
#include <memory>
#include <string>
#include <thread>

#include "core/error.hpp"
#include "devices/sim/sim_serial_node.hpp"

namespace calbench::devices::sim {

class PtySerialNode {
 public:
  static Expected<std::unique_ptr<PtySerialNode>> open(SimSerialNodeOptions options);
  ~PtySerialNode();
  PtySerialNode(const PtySerialNode&) = delete;
  PtySerialNode& operator=(const PtySerialNode&) = delete;

  const std::string& port() const { return slave_name_; }
  // Starts streaming (a node streams from power-up; this is the power-up).
  void start();
  void unplug();
  // What it sent so far (read after stop() or unplug(): the thread owns it while it runs).
  const SimSerialNode& node() const { return *node_; }
  void stop();

 private:
  PtySerialNode() = default;
  std::unique_ptr<SimSerialNode> node_;
  int master_ = -1, slave_ = -1;
  std::string slave_name_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace calbench::devices::sim

#include "bench/node_sources.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>

#include "bench/benchfile/bench_file.hpp"
#include "bench/serial_nodes.hpp"
#include "bench/simulated_nodes.hpp"
#include "core/read_file.hpp"
#include "devices/nodes/usb_link.hpp"

namespace calbench::bench {

std::vector<devices::nodes::NodeStream*> NodeSet::streams() const {
  std::vector<devices::nodes::NodeStream*> out;
  for (const auto& s : owned) out.push_back(s.get());
  return out;
}

namespace {

bool wanted(const NodeSourceOptions& o, const std::string& serial) {
  return o.serials.empty() || std::find(o.serials.begin(), o.serials.end(), serial) != o.serials.end();
}

Expected<NodeSet> simulated(const NodeSourceOptions& o) {
  NodeSet set;
  auto mix = parse_simulated_mix(o.sim_as, o.sim);
  if (!mix) return tl::unexpected(mix.error());
  const auto clock = devices::sim::steady_host_clock();
  set.sim = devices::sim::make_sim_nodes(usb_nodes(*mix), o.seed, clock);
  auto serial = make_serial_nodes(*mix, o.seed, clock);
  if (!serial) return tl::unexpected(serial.error());
  set.sim_serial = std::move(*serial);
  std::vector<std::string> there;
  for (auto& n : set.sim) there.push_back(n->options().truth.serial);
  for (auto& n : set.sim_serial) there.push_back(n->options().truth.serial);
  // A serial asked for that is not there is named with the ones that are.
  for (const auto& s : o.serials)
    if (std::find(there.begin(), there.end(), s) == there.end())
      return fail(ErrorKind::invalid_input, fmt::format("--node {}: no such simulated node; the {} there are {}", s,
                                                        there.size(), fmt::join(there, ", ")));
  for (auto& n : set.sim)
    if (wanted(o, n->options().truth.serial)) {
      set.links.push_back(n->link());
      set.owned.push_back(std::make_unique<devices::nodes::UsbNodeStream>(*set.links.back()));
    }
  for (auto& n : set.sim_serial)
    if (wanted(o, n->options().truth.serial)) set.owned.push_back(stream_of(*n, clock));
  return set;
}

Expected<void> open_usb(const NodeSourceOptions& o, const std::string& vid_pid, const std::vector<std::string>& serials,
                        NodeSet& set) {
  auto vp = devices::nodes::parse_vid_pid(vid_pid);
  if (!vp) return tl::unexpected(vp.error());
  devices::nodes::UsbOptions u;
  u.vid = vp->first;
  u.pid = vp->second;
  u.serials = serials;
  auto usb = devices::nodes::open_usb_nodes(u);
  if (!usb) return tl::unexpected(usb.error());
  set.usb = usb->context;
  for (auto& l : usb->links) {
    auto id = l->identity();
    if (id && !wanted(o, id->serial)) continue;
    set.links.push_back(std::move(l));
    set.owned.push_back(std::make_unique<devices::nodes::UsbNodeStream>(*set.links.back()));
  }
  return {};
}

Expected<NodeSet> of_bench_file(const NodeSourceOptions& o) {
  auto text = core::read_text_file(o.bench_file);
  if (!text) return tl::unexpected(text.error());
  auto file = parse_bench_file_nodes(*text, o.bench_file);
  if (!file) return tl::unexpected(file.error());
  NodeSet set;
  for (const auto& n : file->serial_nodes) {
    if (!wanted(o, n.serial)) continue;
    auto opened = open_serial_node(file->file, n, devices::sim::steady_host_clock());
    if (!opened) return tl::unexpected(opened.error());
    set.port_locks.push_back(std::move(opened->lock));
    set.owned.push_back(std::move(opened->stream));
  }
  if (file->wants_usb_nodes())
    if (auto u = open_usb(o, fmt::format("{:04x}:{:04x}", file->vid, file->pid), file->serials, set); !u)
      return tl::unexpected(u.error());
  return set;
}

}  // namespace

Expected<NodeSet> open_nodes(const NodeSourceOptions& o) {
  if (o.sim > 0) return simulated(o);
  if (!o.sim_as.empty())
    return fail(ErrorKind::invalid_input, "--sim-as names the kinds of --sim N's nodes: give --sim");
  if (!o.bench_file.empty()) return of_bench_file(o);
  NodeSet set;
  if (auto u = open_usb(o, o.vid_pid, o.serials, set); !u) return tl::unexpected(u.error());
  return set;
}

}  // namespace calbench::bench

#include "bench/node_sources.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>

#include "devices/nodes/usb_link.hpp"

namespace calbench::bench {

Expected<NodeSet> open_nodes(const NodeSourceOptions& o) {
  NodeSet set;
  if (o.sim > 0) {
    set.sim = devices::sim::make_sim_nodes(o.sim, o.seed, devices::sim::steady_host_clock());
    std::vector<std::string> there;
    for (auto& n : set.sim) there.push_back(n->options().truth.serial);
    // A serial asked for that is not there is named with the ones that are.
    for (const auto& s : o.serials)
      if (std::find(there.begin(), there.end(), s) == there.end())
        return fail(ErrorKind::invalid_input, fmt::format("--node {}: no such simulated node; the {} there are {}", s,
                                                          there.size(), fmt::join(there, ", ")));
    for (auto& n : set.sim)
      if (o.serials.empty() ||
          std::find(o.serials.begin(), o.serials.end(), n->options().truth.serial) != o.serials.end())
        set.links.push_back(n->link());
    return set;
  }
  auto vp = devices::nodes::parse_vid_pid(o.vid_pid);
  if (!vp) return tl::unexpected(vp.error());
  devices::nodes::UsbOptions u;
  u.vid = vp->first;
  u.pid = vp->second;
  u.serials = o.serials;
  auto usb = devices::nodes::open_usb_nodes(u);
  if (!usb) return tl::unexpected(usb.error());
  set.usb = usb->context;
  set.links = std::move(usb->links);
  return set;
}

}  // namespace calbench::bench

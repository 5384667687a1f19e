#include "bench/node_sources.hpp"

#include <algorithm>

#include "devices/nodes/usb_link.hpp"

namespace calbench::bench {

Expected<NodeSet> open_nodes(const NodeSourceOptions& o) {
  NodeSet set;
  if (o.sim > 0) {
    set.sim = devices::sim::make_sim_nodes(o.sim, o.seed, devices::sim::steady_host_clock());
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

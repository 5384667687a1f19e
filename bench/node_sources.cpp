#include "bench/node_sources.hpp"

#include "bench/commands.hpp"
#include "devices/nodes/usb_link.hpp"

namespace calbench::bench {

void NodeSourceOptions::add_to(CLI::App& app) {
  app.add_option("--sim", sim, "use N simulated nodes instead of the USB bus")->check(CLI::Range(0, 64));
  app.add_option("--seed", seed, "seed of the simulated nodes")->default_val(1);
  app.add_option("--vid-pid", vid_pid, "USB vendor:product id of the nodes, hexadecimal")->default_val("1209:0001");
  app.add_option("--node", serials, "only the node with this serial (repeat for several)");
  add_deprecated_option(&app, "--serial", "--node", serials);
}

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

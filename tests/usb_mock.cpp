#include "tests/usb_mock.hpp"

#include <fmt/format.h>
#include <linux/usbdevice_fs.h>
#include <sys/ioctl.h>
#include <umockdev.h>

#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <list>
#include <stdexcept>

#include "devices/nodes/protocol.hpp"

extern "C" {
#include "calbench/node.h"
}

namespace calbench::test {
using namespace devices::nodes;

// The kit behind a node: its state as a firmware holds it, and the parser that takes the simulated
// node's frames apart into the samples its "ADC" hands the kit.
struct KitDevice {
  calbench_identity_t identity{};
  std::vector<calbench_sample_t> ring;
  calbench_node_t node{};
  StreamParser from_sensor;
  std::vector<MockUsbBus::KitGiven> given;
  std::vector<std::uint8_t> stored;   // the calibration record the kit's store callback kept
  std::chrono::milliseconds hold{0};  // a pause to make, once streaming
  std::optional<std::chrono::steady_clock::time_point> held_until;
};

struct MockUsbBus::Node {
  std::shared_ptr<devices::sim::SimNode> sim;
  std::unique_ptr<KitDevice> kit;
  std::unique_ptr<NodeLink> link;
  UMockdevIoctlBase* handler = nullptr;
  std::string devname, syspath;
  std::mutex m;
  MockNodeFaults faults;
  bool unplugged = false;
  // URBs in flight: bulk IN waiting for data; control answered at once but reaped later.
  std::list<UMockdevIoctlData*> flying, done, discarded, retired;
  std::deque<std::uint8_t> fifo;
  std::uint64_t bulk_bytes = 0;

  static gboolean on_ioctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self) {
    return static_cast<Node*>(self)->handle(client);
  }

  // Answers a control transfer into the URB's buffer; returns the status.
  int control(struct usbdevfs_urb* urb) {
    auto* setup = static_cast<std::uint8_t*>(urb->buffer);
    const std::uint8_t type = setup[0], req = setup[1];
    const std::uint16_t value = static_cast<std::uint16_t>(setup[2] | (setup[3] << 8));
    const std::uint16_t length = static_cast<std::uint16_t>(setup[6] | (setup[7] << 8));
    std::uint8_t* data = setup + 8;
    std::vector<std::uint8_t> reply;
    if (type == 0x80 && req == 0x06 && (value >> 8) == 3) {  // GET_DESCRIPTOR(string)
      const int index = value & 0xFF;
      if (index == 0) {
        reply = {4, 3, 0x09, 0x04};  // LANGID en-US
      } else {
        const std::string s = index == 3 ? sim->options().truth.serial : index == 1 ? "calbench" : "sensor node";
        reply = {static_cast<std::uint8_t>(2 + 2 * s.size()), 3};
        for (char c : s) {
          reply.push_back(static_cast<std::uint8_t>(c));
          reply.push_back(0);
        }
      }
    } else if (kit && (type == 0xC1 || type == 0x41)) {
      // The kit answers its vendor requests itself.
      // IN: into a buffer of wLength; OUT: the host's data stage, as the setup packet's wLength gives it.
      std::vector<std::uint8_t> buf(type == 0xC1 ? length : 0);
      const int r = type == 0xC1 ? calbench_node_control(&kit->node, req, value, buf.data(), length)
                                 : calbench_node_control(&kit->node, req, value, data, length);
      if (r == CALBENCH_STALL) return -EPIPE;
      reply.assign(buf.begin(), buf.begin() + r);
    } else if (type == 0xC1 && req == static_cast<int>(Request::get_identity)) {
      auto id = link->identity();
      if (!id) return -EPIPE;
      reply = encode_identity(*id);
    } else if (type == 0xC1 && req == static_cast<int>(Request::get_clock)) {
      const double node_s = sim->options().clock.node_time(
          std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count());
      const auto ticks = static_cast<std::uint32_t>(static_cast<std::uint64_t>(node_s * 1e6));
      reply = {static_cast<std::uint8_t>(ticks), static_cast<std::uint8_t>(ticks >> 8),
               static_cast<std::uint8_t>(ticks >> 16), static_cast<std::uint8_t>(ticks >> 24)};
    } else if (type == 0x41 && req == static_cast<int>(Request::start)) {
      if (value == 0 || !link->start(value)) return -EPIPE;
    } else if (type == 0x41 && req == static_cast<int>(Request::stop)) {
      (void)link->stop();
    } else {
      return -EPIPE;  // unknown request: STALL
    }
    const std::size_t n = std::min<std::size_t>(reply.size(), length);
    if (n) std::memcpy(data, reply.data(), n);
    urb->actual_length = static_cast<int>(n);
    return 0;
  }

  void refill() {
    auto bytes = link->receive(std::chrono::milliseconds(0));
    if (!kit) {
      if (bytes) fifo.insert(fifo.end(), bytes->begin(), bytes->end());
      return;
    }
    // The sensor's samples into the kit, as its sampling interrupt would push them; then what the
    // kit has to send (unless held: its ring fills and drops).
    if (bytes)
      for (const auto& s : kit->from_sensor.push(*bytes)) {
        Sample given = s;
        given.seq = kit->node.sequence;
        const int r = calbench_node_push(&kit->node, s.node_ticks, s.raw.data(), s.temp_centi_c);
        if (r >= 0) kit->given.push_back({given, r == 1});
      }
    const auto now = std::chrono::steady_clock::now();
    if (kit->hold.count() > 0 && kit->node.streaming && calbench_node_pending(&kit->node) > 0) {
      kit->held_until = now + kit->hold;
      kit->hold = std::chrono::milliseconds(0);
    }
    if (kit->held_until && now < *kit->held_until) return;
    std::uint8_t out[4096];
    while (const std::size_t n = calbench_node_read(&kit->node, out, sizeof out)) fifo.insert(fifo.end(), out, out + n);
  }

  gboolean handle(UMockdevIoctlClient* client) {
    const gulong request = umockdev_ioctl_client_get_request(client);
    UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
    std::lock_guard lock(m);
    switch (request) {
      case USBDEVFS_GET_CAPABILITIES: {
        UMockdevIoctlData* d = umockdev_ioctl_data_resolve(arg, 0, sizeof(guint32), nullptr);
        *reinterpret_cast<guint32*>(d->data) = USBDEVFS_CAP_BULK_CONTINUATION | USBDEVFS_CAP_NO_PACKET_SIZE_LIM |
                                               USBDEVFS_CAP_REAP_AFTER_DISCONNECT | USBDEVFS_CAP_ZERO_PACKET;
        umockdev_ioctl_data_unref(d);
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      }
      case USBDEVFS_CLAIMINTERFACE:
      case USBDEVFS_RELEASEINTERFACE:
      case USBDEVFS_CLEAR_HALT:
      case USBDEVFS_RESET:
      case USBDEVFS_RESETEP:
      case USBDEVFS_SETCONFIGURATION:
      case USBDEVFS_SETINTERFACE:
        umockdev_ioctl_client_complete(client, unplugged ? -1 : 0, unplugged ? ENODEV : 0);
        return TRUE;
      case USBDEVFS_SUBMITURB: {
        if (unplugged) {
          umockdev_ioctl_client_complete(client, -1, ENODEV);
          return TRUE;
        }
        UMockdevIoctlData* urb_data = umockdev_ioctl_data_resolve(arg, 0, sizeof(struct usbdevfs_urb), nullptr);
        auto* urb = reinterpret_cast<struct usbdevfs_urb*>(urb_data->data);
        UMockdevIoctlData* buf = umockdev_ioctl_data_resolve(urb_data, G_STRUCT_OFFSET(struct usbdevfs_urb, buffer),
                                                             static_cast<gsize>(urb->buffer_length), nullptr);
        if (urb->type == USBDEVFS_URB_TYPE_CONTROL) {
          const int req = static_cast<std::uint8_t*>(urb->buffer)[1];
          if (faults.silent_request && *faults.silent_request == req) {
            flying.push_back(urb_data);  // never answered: only a discard ends it
          } else {
            urb->status = faults.stall_request && *faults.stall_request == req ? -EPIPE : control(urb);
            done.push_back(urb_data);
          }
        } else {
          urb->actual_length = 0;
          flying.push_back(urb_data);
        }
        umockdev_ioctl_data_unref(buf);
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      }
      case USBDEVFS_REAPURB:
      case USBDEVFS_REAPURBNDELAY: {
        UMockdevIoctlData* reaped = nullptr;
        if (!discarded.empty()) {
          reaped = discarded.front();
          discarded.pop_front();
          reinterpret_cast<struct usbdevfs_urb*>(reaped->data)->status = -ENOENT;
        } else if (!done.empty()) {
          reaped = done.front();
          done.pop_front();
        } else {
          refill();
          for (auto it = flying.begin(); it != flying.end(); ++it) {
            auto* urb = reinterpret_cast<struct usbdevfs_urb*>((*it)->data);
            if (urb->type != USBDEVFS_URB_TYPE_BULK) continue;
            if (unplugged) {
              urb->status = -ENODEV;
            } else if (faults.stall_bulk > 0) {
              --faults.stall_bulk;
              urb->status = -EPIPE;
            } else if (!fifo.empty()) {
              const auto n = std::min<std::size_t>(fifo.size(), static_cast<std::size_t>(urb->buffer_length));
              std::copy_n(fifo.begin(), n, static_cast<std::uint8_t*>(urb->buffer));
              fifo.erase(fifo.begin(), fifo.begin() + static_cast<std::ptrdiff_t>(n));
              urb->actual_length = static_cast<int>(n);
              urb->status = 0;
              bulk_bytes += n;
            } else {
              continue;
            }
            reaped = *it;
            flying.erase(it);
            break;
          }
        }
        if (!reaped) {
          umockdev_ioctl_client_complete(client, -1, unplugged ? ENODEV : EAGAIN);
          return TRUE;
        }
        UMockdevIoctlData* ptr = umockdev_ioctl_data_resolve(arg, 0, sizeof(gpointer), nullptr);
        umockdev_ioctl_data_set_ptr(ptr, 0, reaped);
        umockdev_ioctl_data_unref(ptr);
        retired.push_back(reaped);  // freed with the node: the client may still sync it
        umockdev_ioctl_client_complete(client, 0, 0);
        return TRUE;
      }
      case USBDEVFS_DISCARDURB: {
        const auto addr = *reinterpret_cast<gulong*>(arg->data);
        for (auto it = flying.begin(); it != flying.end(); ++it)
          if ((*it)->client_addr == addr) {
            discarded.push_back(*it);
            flying.erase(it);
            umockdev_ioctl_client_complete(client, 0, 0);
            return TRUE;
          }
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return TRUE;
      }
      default:
        if (std::getenv("CALBENCH_USB_MOCK_DEBUG")) fmt::print(stderr, "usb mock: unhandled ioctl 0x{:X}\n", request);
        return FALSE;
    }
  }
};

struct MockUsbBus::Impl {
  UMockdevTestbed* testbed = nullptr;
  std::vector<std::unique_ptr<Node>> nodes;
};

MockUsbBus::MockUsbBus() : impl_(std::make_unique<Impl>()) {
  impl_->testbed = umockdev_testbed_new();
}

MockUsbBus::~MockUsbBus() {
  for (auto& n : impl_->nodes) {
    std::lock_guard lock(n->m);
    for (auto* l : {&n->flying, &n->done, &n->discarded, &n->retired})
      for (auto* d : *l) umockdev_ioctl_data_unref(d);
    n->flying.clear();
    n->done.clear();
    n->discarded.clear();
    n->retired.clear();
  }
  g_clear_object(&impl_->testbed);
  for (auto& n : impl_->nodes) g_clear_object(&n->handler);
}

bool MockUsbBus::in_mock_environment() {
  const char* p = std::getenv("LD_PRELOAD");
  return p && std::strstr(p, "umockdev");
}

std::size_t MockUsbBus::add_node(std::shared_ptr<devices::sim::SimNode> sim, std::uint16_t vid, std::uint16_t pid) {
  auto n = std::make_unique<Node>();
  n->sim = std::move(sim);
  n->link = n->sim->link();
  const std::size_t index = impl_->nodes.size();
  const int devnum = static_cast<int>(index) + 2;
  n->devname = fmt::format("/dev/bus/usb/001/{:03}", devnum);
  n->handler = umockdev_ioctl_base_new();
  g_signal_connect(n->handler, "handle-ioctl", G_CALLBACK(&Node::on_ioctl), n.get());
  umockdev_testbed_attach_ioctl(impl_->testbed, n->devname.c_str(), n->handler, nullptr);
  // Device, configuration, interface 0 (vendor class) and bulk IN endpoint 0x81.
  const std::string descriptors = fmt::format(
      "12010002000000{:02X}{:02X}{:02X}{:02X}{:02X}000101020301"
      "0902190001010080320904000001FF00000007058102000200",
      0x40, vid & 0xFF, vid >> 8, pid & 0xFF, pid >> 8);
  const std::string text = fmt::format(
      "P: /devices/pci0000:00/usb1/1-{0}\nN: bus/usb/001/{1:03}\nE: SUBSYSTEM=usb\nE: DEVNAME={2}\n"
      "E: DEVTYPE=usb_device\nE: BUSNUM=001\nE: DEVNUM={1:03}\nA: busnum=1\\n\nA: devnum={1}\\n\nA: speed=480\\n\n"
      "A: bConfigurationValue=1\\n\nH: descriptors={3}\n",
      index + 1, devnum, n->devname, descriptors);
  GError* err = nullptr;
  if (!umockdev_testbed_add_from_string(impl_->testbed, text.c_str(), &err)) {
    std::string msg = err ? err->message : "unknown";
    g_clear_error(&err);
    throw std::runtime_error("umockdev: " + msg);
  }
  impl_->nodes.push_back(std::move(n));
  return index;
}

std::size_t MockUsbBus::add_kit_node(std::shared_ptr<devices::sim::SimNode> sim, std::uint16_t ring_frames,
                                     std::uint16_t vid, std::uint16_t pid) {
  const std::size_t index = add_node(sim, vid, pid);
  Node& n = *impl_->nodes[index];
  std::lock_guard lock(n.m);
  auto kit = std::make_unique<KitDevice>();
  // The node's datasheet and model, as its maker writes them into the firmware.
  const auto id = n.link->identity();
  if (!id) throw std::runtime_error("the simulated node has no identity: " + id.error().message);
  kit->identity.adc_bits = static_cast<std::uint8_t>(id->adc_bits);
  for (int k = 0; k < 3; ++k) {
    kit->identity.accel_sensitivity[k] = static_cast<float>(id->accel.sensitivity[k]);
    kit->identity.accel_offset[k] = static_cast<float>(id->accel.offset[k]);
    kit->identity.gyro_sensitivity[k] = static_cast<float>(id->gyro.sensitivity[k]);
    kit->identity.gyro_offset[k] = static_cast<float>(id->gyro.offset[k]);
  }
  std::strncpy(kit->identity.model, id->model.c_str(), sizeof kit->identity.model);
  std::strncpy(kit->identity.firmware, "kit-" CALBENCH_KIT_VERSION_STRING, sizeof kit->identity.firmware);
  kit->ring.resize(ring_frames);
  calbench_node_config_t c{};
  c.identity = &kit->identity;
  c.user = &n;
  c.clock_us = [](void* user) {
    auto* self = static_cast<Node*>(user);
    const double node_s = self->sim->options().clock.node_time(
        std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count());
    return static_cast<std::uint32_t>(static_cast<std::uint64_t>(node_s * 1e6));
  };
  c.start = [](void* user, std::uint16_t hz) { return static_cast<Node*>(user)->link->start(hz) ? 0 : 1; };
  c.stop = [](void* user) { (void)static_cast<Node*>(user)->link->stop(); };
  c.ring = kit->ring.data();
  c.ring_frames = ring_frames;
  // The node's flash: what the kit stores is kept with it.
  c.store_calibration = [](void* user, const std::uint8_t* record, std::uint16_t length) {
    static_cast<Node*>(user)->kit->stored.assign(record, record + length);
    return 0;
  };
  if (calbench_node_init(&kit->node, &c) != 0) throw std::runtime_error("the kit refused its configuration");
  n.kit = std::move(kit);
  return index;
}

std::vector<MockUsbBus::KitGiven> MockUsbBus::kit_given(std::size_t node) const {
  std::lock_guard lock(impl_->nodes.at(node)->m);
  return impl_->nodes[node]->kit->given;
}

void MockUsbBus::hold_kit(std::size_t node, std::chrono::milliseconds pause) {
  std::lock_guard lock(impl_->nodes.at(node)->m);
  impl_->nodes[node]->kit->hold = pause;
}

void MockUsbBus::set_kit_sequence(std::size_t node, std::uint16_t next) {
  std::lock_guard lock(impl_->nodes.at(node)->m);
  impl_->nodes[node]->kit->node.sequence = next;
}

void MockUsbBus::set_faults(std::size_t node, const MockNodeFaults& f) {
  std::lock_guard lock(impl_->nodes.at(node)->m);
  impl_->nodes[node]->faults = f;
}

void MockUsbBus::unplug(std::size_t node) {
  std::lock_guard lock(impl_->nodes.at(node)->m);
  impl_->nodes[node]->unplugged = true;
}

std::uint64_t MockUsbBus::bulk_bytes(std::size_t node) const {
  std::lock_guard lock(impl_->nodes.at(node)->m);
  return impl_->nodes[node]->bulk_bytes;
}

}  // namespace calbench::test

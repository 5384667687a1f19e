#include "devices/nodes/usb_link.hpp"

#include <fmt/format.h>
#include <libusb.h>

#include <atomic>
#include <charconv>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>

#include "core/file_name.hpp"
#include "core/text.hpp"

namespace calbench::devices::nodes {

std::optional<std::string> UsbOptions::validate() const {
  if (transfers_in_flight < 1 || transfers_in_flight > 64) return "transfers in flight must be 1-64";
  if (transfer_bytes < 64 || transfer_bytes > 65536) return "transfer size must be 64-65536 bytes";
  return std::nullopt;
}

Expected<std::pair<std::uint16_t, std::uint16_t>> parse_vid_pid(const std::string& text) {
  const auto colon = text.find(':');
  unsigned vid = 0, pid = 0;
  auto ok = [&](const std::string& s, unsigned& v) {
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v, 16);
    return ec == std::errc() && p == s.data() + s.size() && !s.empty() && v <= 0xFFFF;
  };
  if (colon == std::string::npos || !ok(text.substr(0, colon), vid) || !ok(text.substr(colon + 1), pid))
    return fail(ErrorKind::invalid_input, fmt::format("'{}' is not VID:PID in hexadecimal, e.g. 1209:0001", text));
  return std::pair{static_cast<std::uint16_t>(vid), static_cast<std::uint16_t>(pid)};
}

// One libusb context and the thread that handles its events for every node.
class UsbContext {
 public:
  libusb_context* ctx = nullptr;
  std::atomic<bool> running{true};
  std::thread events;
  std::atomic<int> left{0};  // departures seen by hot-plug
  libusb_hotplug_callback_handle hotplug = 0;
  bool has_hotplug = false;

  ~UsbContext() {
    running = false;
    if (has_hotplug) libusb_hotplug_deregister_callback(ctx, hotplug);
    if (events.joinable()) events.join();
    if (ctx) libusb_exit(ctx);
  }
};

namespace {

// bmRequestType: vendor request to interface 0 (0xC1 in, 0x41 out).
constexpr std::uint8_t kIn = 0x80 | 0x40 | 0x01;
constexpr std::uint8_t kOut = 0x40 | 0x01;

double host_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

ErrorKind kind_of(int rc) {
  switch (rc) {
    case LIBUSB_ERROR_TIMEOUT:
      return ErrorKind::timeout;
    case LIBUSB_ERROR_NO_DEVICE:
      return ErrorKind::connection;
    case LIBUSB_ERROR_PIPE:
      return ErrorKind::device_exception;
    default:
      return ErrorKind::connection;
  }
}

class UsbNodeLink : public NodeLink {
 public:
  UsbNodeLink(std::shared_ptr<UsbContext> c, libusb_device_handle* h, std::string serial, const UsbOptions& o)
      : ctx_(std::move(c)), h_(h), serial_(std::move(serial)), o_(o) {}
  ~UsbNodeLink() override {
    cancel_transfers();
    libusb_release_interface(h_, 0);
    libusb_close(h_);
  }

  std::string describe() const override { return fmt::format("node {} (USB)", serial_); }

  Expected<Identity> identity() override {
    std::vector<std::uint8_t> buf(kIdentityLengthV2 + 16);
    const int n = libusb_control_transfer(h_, kIn, static_cast<std::uint8_t>(Request::get_identity), 0, 0, buf.data(),
                                          static_cast<std::uint16_t>(buf.size()),
                                          static_cast<unsigned>(o_.control_timeout.count()));
    if (n < 0) return error("GET_IDENTITY", n);
    auto id = decode_identity(std::span(buf.data(), static_cast<std::size_t>(n)));
    if (!id) return fail(id.error().kind, fmt::format("{}: {}", describe(), id.error().message));
    id->serial = serial_;
    return id;
  }

  Expected<ClockExchange> exchange_clock() override {
    std::uint8_t b[4] = {0};
    ClockExchange x;
    x.host_send_s = host_now();
    const int n = libusb_control_transfer(h_, kIn, static_cast<std::uint8_t>(Request::get_clock), 0, 0, b, 4,
                                          static_cast<unsigned>(o_.control_timeout.count()));
    x.host_receive_s = host_now();
    if (n < 0) return error("GET_CLOCK", n);
    if (n != 4)
      return fail(ErrorKind::protocol, fmt::format("{}: GET_CLOCK returned {} bytes, 4 expected", describe(), n));
    x.node_s = static_cast<double>(unwrap_.unwrap(*decode_clock(b))) * 1e-6;
    return x;
  }

  Expected<void> start(int rate_hz) override { return begin_stream(Request::start, rate_hz); }
  Expected<void> start_calibrated(int rate_hz) override { return begin_stream(Request::start_calibrated, rate_hz); }

  Expected<std::vector<std::uint8_t>> request_in(Request r, std::uint16_t value, std::uint16_t length) override {
    std::vector<std::uint8_t> buf(length);
    const int n = libusb_control_transfer(h_, kIn, static_cast<std::uint8_t>(r), value, 0, buf.data(), length,
                                          static_cast<unsigned>(o_.control_timeout.count()));
    if (n < 0) return error(request_name(r), n);
    buf.resize(static_cast<std::size_t>(n));
    return buf;
  }

  Expected<void> request_out(Request r, std::uint16_t value, std::span<const std::uint8_t> data) override {
    std::vector<std::uint8_t> buf(data.begin(), data.end());  // libusb's buffer is not const
    const int rc = libusb_control_transfer(h_, kOut, static_cast<std::uint8_t>(r), value, 0,
                                           buf.empty() ? nullptr : buf.data(), static_cast<std::uint16_t>(buf.size()),
                                           static_cast<unsigned>(o_.control_timeout.count()));
    if (rc < 0) return error(request_name(r), rc);
    return {};
  }

 private:
  Expected<void> begin_stream(Request r, int rate_hz) {
    const int rc = libusb_control_transfer(h_, kOut, static_cast<std::uint8_t>(r), static_cast<std::uint16_t>(rate_hz),
                                           0, nullptr, 0, static_cast<unsigned>(o_.control_timeout.count()));
    if (rc < 0) return error(request_name(r), rc);
    stopping_ = false;
    for (int i = 0; i < o_.transfers_in_flight; ++i) {
      auto* t = libusb_alloc_transfer(0);
      buffers_.emplace_back(static_cast<std::size_t>(o_.transfer_bytes));
      libusb_fill_bulk_transfer(t, h_, kBulkEndpoint, buffers_.back().data(), o_.transfer_bytes, &UsbNodeLink::done,
                                this, 1000);
      transfers_.push_back(t);
      if (libusb_submit_transfer(t) == 0) ++pending_;
    }
    return {};
  }

 public:
  Expected<void> stop() override {
    cancel_transfers();
    const int rc = libusb_control_transfer(h_, kOut, static_cast<std::uint8_t>(Request::stop), 0, 0, nullptr, 0,
                                           static_cast<unsigned>(o_.control_timeout.count()));
    if (rc < 0) return error("STOP", rc);
    return {};
  }

  Expected<std::vector<std::uint8_t>> receive(std::chrono::milliseconds timeout) override {
    std::unique_lock lock(m_);
    cv_.wait_for(lock, timeout, [&] { return !queue_.empty() || failure_; });
    std::vector<std::uint8_t> out(queue_.begin(), queue_.end());
    queue_.clear();
    if (out.empty() && failure_) return tl::unexpected(*failure_);
    return out;
  }

 private:
  template <typename T = void>
  tl::unexpected<Error> error(const char* what, int rc) const {
    return tl::unexpected(Error{kind_of(rc), fmt::format("{}: {} failed: {}{}", describe(), what, libusb_error_name(rc),
                                                         rc == LIBUSB_ERROR_NO_DEVICE ? " (unplugged)" : "")});
  }

  static void LIBUSB_CALL done(libusb_transfer* t) {
    auto* self = static_cast<UsbNodeLink*>(t->user_data);
    std::unique_lock lock(self->m_);
    bool resubmit = !self->stopping_;
    switch (t->status) {
      case LIBUSB_TRANSFER_COMPLETED:
        self->queue_.insert(self->queue_.end(), t->buffer, t->buffer + t->actual_length);
        break;
      case LIBUSB_TRANSFER_TIMED_OUT:
        self->queue_.insert(self->queue_.end(), t->buffer, t->buffer + t->actual_length);
        break;  // no data in the window: ask again
      case LIBUSB_TRANSFER_STALL:
        lock.unlock();
        libusb_clear_halt(self->h_, kBulkEndpoint);  // a stalled endpoint is cleared and read on
        lock.lock();
        break;
      case LIBUSB_TRANSFER_NO_DEVICE:
        self->failure_ = Error{ErrorKind::connection, fmt::format("{}: unplugged while streaming", self->describe())};
        resubmit = false;
        break;
      case LIBUSB_TRANSFER_CANCELLED:
        resubmit = false;
        break;
      default:
        self->failure_ = Error{ErrorKind::connection, fmt::format("{}: bulk transfer failed (status {})",
                                                                  self->describe(), static_cast<int>(t->status))};
        resubmit = false;
        break;
    }
    if (resubmit && libusb_submit_transfer(t) == 0) {
      self->cv_.notify_all();
      return;
    }
    --self->pending_;
    self->cv_.notify_all();
  }

  void cancel_transfers() {
    {
      std::lock_guard lock(m_);
      stopping_ = true;
    }
    for (auto* t : transfers_) libusb_cancel_transfer(t);
    // The event thread completes the cancellations.
    std::unique_lock lock(m_);
    cv_.wait_for(lock, std::chrono::seconds(2), [&] { return pending_ == 0; });
    lock.unlock();
    if (pending_ == 0) {
      for (auto* t : transfers_) libusb_free_transfer(t);
      transfers_.clear();
      buffers_.clear();
    }
  }

  std::shared_ptr<UsbContext> ctx_;
  libusb_device_handle* h_;
  std::string serial_;
  UsbOptions o_;
  TickUnwrapper unwrap_;
  std::mutex m_;
  std::condition_variable cv_;
  std::deque<std::uint8_t> queue_;
  std::optional<Error> failure_;
  bool stopping_ = false;
  int pending_ = 0;
  std::vector<libusb_transfer*> transfers_;
  std::deque<std::vector<std::uint8_t>> buffers_;
};

int LIBUSB_CALL on_hotplug(libusb_context*, libusb_device*, libusb_hotplug_event, void* user) {
  ++static_cast<UsbContext*>(user)->left;
  return 0;
}

}  // namespace

Expected<UsbNodes> open_usb_nodes(const UsbOptions& o) {
  if (auto bad = o.validate()) return fail(ErrorKind::invalid_input, *bad);
  UsbNodes out;
  out.context = std::make_shared<UsbContext>();
  if (int rc = libusb_init(&out.context->ctx); rc != 0)
    return fail(ErrorKind::connection, fmt::format("libusb: cannot initialise: {}", libusb_error_name(rc)));
  if (libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
    out.context->has_hotplug =
        libusb_hotplug_register_callback(out.context->ctx, LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT, LIBUSB_HOTPLUG_NO_FLAGS,
                                         o.vid, o.pid, LIBUSB_HOTPLUG_MATCH_ANY, on_hotplug, out.context.get(),
                                         &out.context->hotplug) == LIBUSB_SUCCESS;
  }
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(out.context->ctx, &list);
  if (n < 0)
    return fail(ErrorKind::connection,
                fmt::format("libusb: cannot list devices: {}", libusb_error_name(static_cast<int>(n))));
  std::vector<std::string> denied;
  for (ssize_t i = 0; i < n; ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(list[i], &d) != 0 || d.idVendor != o.vid || d.idProduct != o.pid) continue;
    libusb_device_handle* h = nullptr;
    if (int rc = libusb_open(list[i], &h); rc != 0) {
      denied.push_back(fmt::format("bus {} device {}: {}", libusb_get_bus_number(list[i]),
                                   libusb_get_device_address(list[i]), libusb_error_name(rc)));
      continue;
    }
    unsigned char serial[128] = {0};
    if (d.iSerialNumber == 0 || libusb_get_string_descriptor_ascii(h, d.iSerialNumber, serial, sizeof serial) < 0) {
      libusb_close(h);
      denied.push_back(fmt::format("bus {} device {}: no serial number", libusb_get_bus_number(list[i]),
                                   libusb_get_device_address(list[i])));
      continue;
    }
    const std::string s(reinterpret_cast<char*>(serial));
    // The serial names the node's files: one that cannot be a file name is refused, never rewritten.
    if (const auto bad = core::file_name_problem(s); !bad.empty()) {
      const auto where =
          fmt::format("bus {} device {}", libusb_get_bus_number(list[i]), libusb_get_device_address(list[i]));
      libusb_close(h);
      libusb_free_device_list(list, 1);
      return fail(ErrorKind::invalid_input,
                  fmt::format("the node on {} reports serial {}, which cannot be a file name: {}; give it a serial of "
                              "letters, digits, '-' and '_'",
                              where, core::quote(s), bad));
    }
    if (!o.serials.empty() && std::find(o.serials.begin(), o.serials.end(), s) == o.serials.end()) {
      libusb_close(h);
      continue;
    }
    if (int rc = libusb_claim_interface(h, 0); rc != 0) {
      libusb_close(h);
      denied.push_back(fmt::format("node {}: cannot claim interface 0: {}", s, libusb_error_name(rc)));
      continue;
    }
    out.links.push_back(std::make_unique<UsbNodeLink>(out.context, h, s, o));
  }
  libusb_free_device_list(list, 1);
  if (out.links.empty() && !denied.empty())
    return fail(ErrorKind::connection,
                fmt::format("no node could be opened: {}; see docs/node-protocol.md for the udev "
                            "rule that gives non-root access",
                            fmt::join(denied, "; ")));
  auto* c = out.context.get();
  c->events = std::thread([c] {
    while (c->running) {
      timeval tv{0, 50000};
      libusb_handle_events_timeout_completed(c->ctx, &tv, nullptr);
    }
  });
  return out;
}

}  // namespace calbench::devices::nodes

#pragma once
// A calbench-uart node (the node kit's UART transport, docs/node-protocol.md "Over a serial line")
// as a NodeLink: the control requests as one-byte commands and their replies, so what a USB node kit
// does over its control pipe (`calbench flash`, the calibrated stream) goes over the serial line too.
// Each command waits for its own reply (3 s); a stall is a device_exception naming the request.
#include <memory>
#include <string>

#include "devices/nodes/link.hpp"
#include "devices/nodes/serial/calbench_uart.hpp"
#include "devices/nodes/serial/serial_node_stream.hpp"

namespace calbench::devices::nodes::serial {

class UartNodeLink final : public NodeLink {
 public:
  UartNodeLink(std::unique_ptr<SerialByteSource> source, std::string serial)
      : source_(std::move(source)), serial_(std::move(serial)) {}
  Expected<Identity> identity() override;
  Expected<ClockExchange> exchange_clock() override;
  Expected<void> start(int rate_hz) override;
  Expected<void> start_calibrated(int rate_hz) override;
  Expected<void> stop() override;
  Expected<std::vector<std::uint8_t>> receive(std::chrono::milliseconds timeout) override;
  std::string describe() const override;
  Expected<std::vector<std::uint8_t>> request_in(Request r, std::uint16_t value, std::uint16_t length) override;
  Expected<void> request_out(Request r, std::uint16_t value, std::span<const std::uint8_t> data) override;

 private:
  Expected<UartReply> exchange(Request r, std::uint16_t value, std::span<const std::uint8_t> data,
                               std::uint16_t length);
  std::unique_ptr<SerialByteSource> source_;
  std::string serial_;
  CalbenchUartDecoder replies_;
  TickUnwrapper unwrap_;
};

}  // namespace calbench::devices::nodes::serial

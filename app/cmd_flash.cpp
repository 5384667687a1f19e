// calbench flash: each node its calibration, written, read back and verified (bench/node_calibrations.hpp).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "app/commands.hpp"
#include "app/options.hpp"
#include "bench/benchfile/bench_file.hpp"
#include "bench/node_calibrations.hpp"
#include "bench/node_sources.hpp"
#include "bench/serial_nodes.hpp"
#include "core/read_file.hpp"

namespace calbench::cli {

Runner add_flash_command(CLI::App& app) {
  struct Args {
    bench::NodeSourceOptions src;
    bench::FlashOptions flash;
    std::string source;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  auto* cmd = app.add_subcommand(
      "flash", "write each node its calibration (a node kit's firmware), read it back and check its calibrated output");
  cmd->add_option("source", a->source,
                  "a session folder (each node gets its SERIAL.calib.json) or one calibration file (the node it is "
                  "for, or the one --node names)")
      ->required();
  add_node_source_options(*cmd, a->src);
  cmd->add_option("--bench", a->src.bench_file,
                  "a bench file: its calbench-uart nodes (the node kit over a UART) and its USB nodes");
  cmd->add_flag("--any-serial", a->flash.any_serial,
                "write a file made for another node's serial even so (`calbench nodes` will name it)");
  cmd->add_option("--verify-seconds", a->flash.verify_seconds,
                  "how long the node's calibrated stream is read and compared with the file applied here")
      ->default_val(1.0);
  cmd->add_option("--verify-rate", a->flash.verify_rate_hz, "the calibrated stream's rate, Hz")->default_val(100);
  cmd->add_flag("--json", a->json, "print {\"nodes\":[{serial, file, checksum, record_bytes, verified_samples, ...}]}");
  cmd->footer(
      "Only nodes running the node kit (firmware/, identity version 2) hold a calibration; for the others, "
      "`calbench export SESSION --format c-header` builds it into their firmware. Each node is proven three ways: "
      "the record read back byte for byte, its identity naming the file's checksum, and its own calibrated stream "
      "equal to the file applied to the same counts here (to the float precision the kit computes in). Exit status "
      "1 when any node was not flashed or failed its proof.");
  return [a] {
    a->flash.source = a->source;
    if (auto p = a->flash.validate()) {
      spdlog::error("{}", *p);
      return 2;
    }
    // The nodes: a bench file's (its calbench-uart nodes as links, the other serial nodes named, its USB
    // nodes), or the USB bus's, or simulated ones.
    std::vector<bench::FlashedNode> refused;
    std::vector<bench::OpenUartLink> uart;
    bench::NodeSourceOptions usb = a->src;
    bool want_usb = true;
    if (!a->src.bench_file.empty()) {
      auto text = core::read_text_file(a->src.bench_file);
      if (!text) {
        spdlog::error("{}", text.error().message);
        return 1;
      }
      auto file = bench::parse_bench_file_nodes(*text, a->src.bench_file);
      if (!file) {
        spdlog::error("{}", file.error().message);
        return 1;
      }
      for (const auto& sn : file->serial_nodes) {
        if (!a->src.serials.empty() &&
            std::find(a->src.serials.begin(), a->src.serials.end(), sn.serial) == a->src.serials.end())
          continue;
        auto l = bench::open_uart_link(a->src.bench_file, sn);
        if (l) {
          uart.push_back(std::move(*l));
          continue;
        }
        bench::FlashedNode f;
        f.serial = sn.serial;
        f.problem = l.error().message;
        if (sn.profile.format != devices::nodes::serial::SerialFormat::calbench_uart)
          f.problem = fmt::format(
              "a {} node: its protocol carries no calibration requests; build its calibration into its firmware "
              "with `calbench export SESSION --format c-header`",
              devices::nodes::serial::to_string(sn.profile.format));
        refused.push_back(f);
      }
      want_usb = file->wants_usb_nodes();
      usb.bench_file.clear();
      usb.vid_pid = fmt::format("{:04x}:{:04x}", file->vid, file->pid);
      if (!file->serials.empty()) usb.serials = file->serials;
    }
    std::optional<bench::NodeSet> nodes;
    if (want_usb) {
      auto n = bench::open_nodes(usb);
      if (!n) {
        spdlog::error("{}", n.error().message);
        return 1;
      }
      nodes = std::move(*n);
    }
    std::vector<devices::nodes::NodeLink*> links;
    for (auto& u : uart) links.push_back(u.link.get());
    if (nodes)
      for (auto& l : nodes->links) links.push_back(l.get());
    if (links.empty() && nodes && !nodes->owned.empty()) {
      spdlog::error(
          "these nodes are serial nodes: their profiles carry no calibration requests; use `calbench export "
          "SESSION --format c-header`");
      return 1;
    }
    std::vector<bench::FlashedNode> flashed;
    if (!links.empty() || refused.empty()) {
      auto done = bench::flash_nodes(links, a->flash);
      if (!done) {
        spdlog::error("{}", done.error().message);
        return 1;
      }
      flashed = std::move(*done);
    }
    flashed.insert(flashed.end(), refused.begin(), refused.end());
    const auto* done = &flashed;
    int rc = 0;
    nlohmann::json j = {{"nodes", nlohmann::json::array()}};
    for (const auto& f : *done) {
      if (!f.ok()) rc = 1;
      j["nodes"].push_back({{"serial", f.serial},
                            {"file", f.file.string()},
                            {"checksum", f.checksum},
                            {"record_bytes", f.record_bytes},
                            {"written", f.written},
                            {"verified_samples", f.verified_samples},
                            {"stale_dropped", f.stale_dropped},
                            {"accel_max_diff_g", f.accel_max_diff_g},
                            {"gyro_max_diff_dps", f.gyro_max_diff_dps},
                            {"max_diff_counts", f.max_diff_counts},
                            {"problem", f.problem ? nlohmann::json(*f.problem) : nlohmann::json(nullptr)}});
      if (a->json) continue;
      if (f.ok())
        std::cout << fmt::format(
            "{}: flashed {} ({}, {} bytes), read back; its {} calibrated samples are the file's to {:.2g} g and "
            "{:.2g} °/s ({:.2g} ADC counts)\n",
            f.serial, f.file.filename().string(), f.checksum.substr(0, 19), f.record_bytes, f.verified_samples,
            f.accel_max_diff_g, f.gyro_max_diff_dps, f.max_diff_counts);
      else
        std::cout << fmt::format("{}: {}: {}\n", f.serial, f.written ? "flashed, but its proof failed" : "not flashed",
                                 *f.problem);
    }
    if (a->json) std::cout << j.dump() << "\n";
    return rc;
  };
}

}  // namespace calbench::cli

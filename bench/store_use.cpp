#include "bench/store_use.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cstdlib>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>

#include "bench/session/manifest.hpp"
#include "core/atomic_file.hpp"
#include "core/read_file.hpp"
#include "core/sha256.hpp"
#include "core/who.hpp"

namespace calbench::bench {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json to_json(const store::NodeRecord& r) {
  json files = json::array();
  for (const auto& f : r.files) files.push_back({{"name", f.name}, {"method", f.method}, {"content", f.content}});
  return {{"session_id", r.session_id},
          {"serial", r.serial},
          {"model", r.model},
          {"firmware", r.firmware},
          {"station", r.station},
          {"operator", r.operator_name},
          {"procedure", r.procedure},
          {"procedure_sha256", r.procedure_sha256},
          {"instruments", r.instruments},
          {"software", r.software},
          {"started_utc", r.started_utc},
          {"finished_utc", r.finished_utc},
          {"outcome", r.outcome},
          {"accel_method", r.accel_method},
          {"gyro_method", r.gyro_method},
          {"detail", r.detail},
          {"files", files}};
}

store::NodeRecord record_from(const json& j) {
  store::NodeRecord r;
  auto s = [&](const char* k) { return j.at(k).get<std::string>(); };
  r.session_id = s("session_id");
  r.serial = s("serial");
  r.model = s("model");
  r.firmware = s("firmware");
  r.station = s("station");
  r.operator_name = s("operator");
  r.procedure = s("procedure");
  r.procedure_sha256 = s("procedure_sha256");
  r.instruments = s("instruments");
  r.software = s("software");
  r.started_utc = s("started_utc");
  r.finished_utc = s("finished_utc");
  r.outcome = s("outcome");
  r.accel_method = s("accel_method");
  r.gyro_method = s("gyro_method");
  r.detail = s("detail");
  for (const auto& f : j.at("files"))
    r.files.push_back(
        {f.at("name").get<std::string>(), f.at("method").get<std::string>(), f.at("content").get<std::string>(), ""});
  return r;
}

std::string store_key(const std::string& uri) {
  return core::sha256_hex(uri);
}

}  // namespace

fs::path outbox_dir() {
  return store::data_dir() / "outbox";
}

std::vector<std::string> outbox_for_other_stores(const std::string& uri) {
  const std::string key = store_key(uri);
  std::vector<std::string> folders;
  std::error_code ec;
  if (!fs::is_directory(outbox_dir(), ec)) return folders;
  for (const auto& e : fs::directory_iterator(outbox_dir(), ec)) {
    if (e.path().extension() != ".json" || core::is_atomic_temp_file(e.path())) continue;
    auto text = core::read_text_file(e.path(), 1u << 30);
    if (!text) continue;
    const auto j = json::parse(*text, nullptr, false);
    if (j.is_object() && j.value("store", "") != key) folders.push_back(j.value("folder", e.path().string()));
  }
  std::sort(folders.begin(), folders.end());
  return folders;
}

Expected<int> send_outbox(store::Store& s, const std::string& uri) {
  const std::string key = store_key(uri);
  std::error_code ec;
  if (!fs::is_directory(outbox_dir(), ec)) return 0;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(outbox_dir(), ec))
    if (e.path().extension() == ".json" && !core::is_atomic_temp_file(e.path())) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  int added = 0;
  for (const auto& p : files) {
    auto text = core::read_text_file(p, 1u << 30);
    if (!text) return tl::unexpected(text.error());
    auto j = json::parse(*text, nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("store") || !j.contains("records"))
      return fail(ErrorKind::integrity, fmt::format("the outbox file {} is damaged; move it away", p.string()));
    if (j["store"] != key) continue;  // waiting for another store
    std::vector<store::NodeRecord> records;
    try {
      for (const auto& r : j["records"]) records.push_back(record_from(r));
    } catch (const json::exception& e) {
      return fail(ErrorKind::integrity,
                  fmt::format("the outbox file {} is damaged ({}); move it away", p.string(), e.what()));
    }
    auto n = s.record(records);
    if (!n) return tl::unexpected(n.error());
    added += *n;
    fs::remove(p, ec);
  }
  return added;
}

Expected<std::optional<OpenedStore>> open_store(const StoreOptions& o) {
  const auto uri = store::store_uri(o.store);
  if (!uri) return std::optional<OpenedStore>{};
  auto s = store::Store::open(*uri);
  if (!s) return tl::unexpected(s.error());
  OpenedStore out{std::move(*s), *uri, 0};
  auto sent = send_outbox(*out.store, *uri);
  if (!sent) return tl::unexpected(sent.error());
  out.sent_from_outbox = *sent;
  if (*sent) spdlog::info("store: {} record{} from the outbox sent", *sent, *sent == 1 ? "" : "s");
  return std::optional<OpenedStore>{std::move(out)};
}

Expected<OpenedStore> open_store_required(const StoreOptions& o) {
  auto s = open_store(o);
  if (!s) return tl::unexpected(s.error());
  if (!*s)
    return fail(ErrorKind::invalid_input, "the store is off (--store none or CALBENCH_STORE=none): give --store URI");
  return std::move(**s);
}

namespace {

// Whether the session in `dir` calibrated simulated nodes (on the simulated bench, or in a rehearsal).
bool has_simulated_nodes(const fs::path& dir) {
  auto text = core::read_text_file(dir / "manifest.json");
  if (!text) return false;  // a fit folder
  const auto j = json::parse(*text, nullptr, false);
  if (j.is_discarded()) return false;
  auto m = manifest_from_json(j, (dir / "manifest.json").string());
  return m && (m->bench.kind == "simulated" || m->bench.nodes > 0);
}

// Records what `make` reads from the folder, or keeps it in the outbox.
void record(const StoreOptions& o, const fs::path& dir,
            const std::function<Expected<std::vector<store::NodeRecord>>(const RecordContext&)>& make) {
  const auto uri = store::store_uri(o.store);
  if (!uri) return;
  // Simulated nodes are SIM0001… for every seed: in the default store, which holds the bench's
  // real nodes, runs of different seeds would be one node's history. They go into a store only
  // when one is named.
  const char* env = std::getenv("CALBENCH_STORE");
  if (o.store.empty() && !(env && *env) && has_simulated_nodes(dir)) {
    std::cerr << fmt::format(
        "store: {} not recorded: its nodes are simulated, and a simulated node's serial (SIM0001…) is the "
        "same for every seed; name a store to record them (--store URI or CALBENCH_STORE)\n",
        dir.string());
    return;
  }
  const RecordContext ctx{core::host_name(), o.operator_name.empty() ? core::login_name() : o.operator_name};
  auto records = make(ctx);
  if (!records) {
    spdlog::warn("store: {} not recorded: {}", dir.string(), records.error().message);
    return;
  }
  auto opened = open_store(o);
  if (opened && *opened) {
    auto n = (*opened)->store->record(*records);
    if (n) {
      std::cerr << fmt::format("store: {} recorded in {} ({} new)\n", dir.string(),
                               (*opened)->store->database().describe(), *n);
      return;
    }
    opened = tl::unexpected(n.error());
  }
  // Unreachable, locked, refused: the record waits in the outbox.
  json batch = {{"store", store_key(*uri)}, {"folder", fs::absolute(dir).string()}, {"records", json::array()}};
  for (const auto& r : *records) batch["records"].push_back(to_json(r));
  const fs::path file = outbox_dir() / fmt::format("{}-{}.json", store::utc_now(), core::random_id().substr(0, 8));
  std::error_code ec;
  fs::create_directories(outbox_dir(), ec);
  if (auto w = core::write_file_atomically(file, batch.dump()); !w) {
    spdlog::error("store: {} could not be recorded ({}) nor kept in the outbox: {}", dir.string(),
                  opened.error().message, w.error().message);
    return;
  }
  spdlog::warn("store: {} not recorded now ({}); kept in {}: `calbench store sync` sends it", dir.string(),
               opened.error().message, file.string());
}

}  // namespace

void record_folder(const StoreOptions& o, const fs::path& dir) {
  record(o, dir, [&](const RecordContext& ctx) { return records_from_folder(dir, ctx); });
}

void record_error(const StoreOptions& o, const fs::path& session, const std::string& error) {
  record(o, session, [&](const RecordContext& ctx) { return error_records(session, error, ctx); });
}

}  // namespace calbench::bench

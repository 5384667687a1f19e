#pragma once
// The calibration store as the commands use it: opened from `--store` /
// CALBENCH_STORE / the default, its outbox sent first; a finished session or
// fit folder recorded into it — and kept in the outbox when the store cannot
// be reached, so the bench finishes its work either way and nothing is lost.
//
// The outbox ($XDG_DATA_HOME/calbench/outbox/, one JSON file per folder) names
// its store by the SHA-256 of the URI (never the URI: it may hold a password).
// Sending is idempotent (the store keeps one record per session and node), so
// a file sent but not yet removed when a process dies is sent again harmlessly.
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "bench/store_records.hpp"
#include "core/error.hpp"
#include "store/store.hpp"

namespace calbench::bench {

struct StoreOptions {
  std::string store;          // --store URI ("" → CALBENCH_STORE → the default; "none": off)
  std::string operator_name;  // --operator ("" → the login name)
};

std::filesystem::path outbox_dir();

struct OpenedStore {
  std::unique_ptr<store::Store> store;
  std::string uri;
  int sent_from_outbox = 0;
};
// nullopt: the store is off (`none`). The outbox's records for this store are sent first.
Expected<std::optional<OpenedStore>> open_store(const StoreOptions& o);
// The same for commands and pages that need a store: one that is off is an
// invalid_input error saying how to give one.
Expected<OpenedStore> open_store_required(const StoreOptions& o);

// Records a finished session or fit folder; says on stderr what happened
// (recorded, already there, or kept in the outbox and why). Never fails the
// command that finished the work.
void record_folder(const StoreOptions& o, const std::filesystem::path& dir);
// A session that stopped with an error (not an interruption): its ERROR records, the same way.
void record_error(const StoreOptions& o, const std::filesystem::path& session, const std::string& error);

// Sends every outbox file of this store: how many records were new.
Expected<int> send_outbox(store::Store& s, const std::string& uri);
// The folders whose records wait in the outbox for a store other than `uri`.
std::vector<std::string> outbox_for_other_stores(const std::string& uri);

}  // namespace calbench::bench

#pragma once
// The station's one event stream: every RunEvent of the run under way as the
// JSON record `run --json` prints, numbered, kept for whoever connects later
// (a second tab, a reload), and handed to each waiting browser connection.
//
// Live readings arrive many times a second; the hub keeps only the latest of
// each kind and node for a newcomer, so an eight-hour run's history stays the
// size of its steps, not of its readings.
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace calbench::serve {

struct NumberedEvent {
  std::uint64_t id = 0;
  std::string data;  // one JSON object, as sent
};

class EventHub {
 public:
  // Numbers and keeps `event` ({"event": KIND, ...}); wakes every waiting connection.
  void publish(const nlohmann::json& event);
  // A new run: what the last one said is forgotten (ids keep counting).
  void start_run();
  // Everything kept after `after` (0: from the start of the run), waiting up
  // to `wait_ms` for something new when there is nothing yet. A newcomer
  // (after 0) gets the run's events and the latest readings.
  std::vector<NumberedEvent> after(std::uint64_t after, int wait_ms);
  // Wakes every waiting connection so it can see the server is stopping.
  void close();
  // Called after each publish and on close (on the publisher's thread, the hub unlocked):
  // how an event loop learns there is something to send.
  void on_publish(std::function<void()> listener);
  bool closed() const;

 private:
  mutable std::mutex m_;
  std::condition_variable cv_;
  std::uint64_t next_id_ = 1;
  std::vector<NumberedEvent> kept_;              // the run's events, readings excepted
  std::map<std::string, NumberedEvent> latest_;  // per reading kind and node: the last one
  std::vector<NumberedEvent> recent_;            // every event of the last few seconds, for live connections
  bool closed_ = false;
  std::mutex listener_m_;
  std::function<void()> listener_;
  void notify();
};

// A reading (live, replaced by the next), not an event of the run's story.
bool is_live_reading(const nlohmann::json& event);

}  // namespace calbench::serve

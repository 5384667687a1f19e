#pragma once
// The bench's notion of time. Real benches run on the steady clock; the
// simulated bench runs on a virtual clock that a sleep advances at once, so a
// ten-minute procedure runs in seconds and a seeded run repeats exactly. Every
// driver wait and every simulated instrument reads time from here.
#include <atomic>
#include <chrono>
#include <memory>

namespace calbench::core {

class BenchClock {
 public:
  virtual ~BenchClock() = default;
  virtual double now_s() const = 0;  // seconds since this clock's start
  virtual void sleep_for(std::chrono::duration<double> d) = 0;
  virtual bool is_virtual() const = 0;
};

class RealClock : public BenchClock {
 public:
  double now_s() const override;
  void sleep_for(std::chrono::duration<double> d) override;
  bool is_virtual() const override { return false; }

 private:
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

// Time moves only when someone sleeps (or `advance` is called).
class VirtualClock : public BenchClock {
 public:
  explicit VirtualClock(double start_s = 0) : t_(start_s) {}
  double now_s() const override { return t_.load(); }
  void sleep_for(std::chrono::duration<double> d) override { advance(d.count()); }
  bool is_virtual() const override { return true; }
  void advance(double seconds);

 private:
  std::atomic<double> t_;
};

// The process-wide real clock, the default where none is given.
std::shared_ptr<BenchClock> real_clock();

}  // namespace calbench::core

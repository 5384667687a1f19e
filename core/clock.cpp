#include "core/clock.hpp"

#include <thread>

namespace calbench::core {

double RealClock::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void RealClock::sleep_for(std::chrono::duration<double> d) {
  if (d.count() > 0) std::this_thread::sleep_for(d);
}

void VirtualClock::advance(double seconds) {
  if (seconds <= 0) return;
  double cur = t_.load();
  while (!t_.compare_exchange_weak(cur, cur + seconds)) {
  }
}

std::shared_ptr<BenchClock> real_clock() {
  static const auto c = std::make_shared<RealClock>();
  return c;
}

}  // namespace calbench::core

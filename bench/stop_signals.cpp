#include "bench/stop_signals.hpp"

#include <csignal>

namespace calbench::bench {

namespace {
volatile std::sig_atomic_t g_interrupts = 0;
volatile std::sig_atomic_t g_terminated = 0;
extern "C" void on_stop_signal(int sig) {
  g_interrupts = g_interrupts + 1;
  if (sig == SIGTERM) g_terminated = 1;
}
}  // namespace

StopSignals::StopSignals() {
  g_interrupts = 0;
  g_terminated = 0;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, &old_interrupt_);
  sigaction(SIGTERM, &sa, &old_terminate_);
}

StopSignals::~StopSignals() {
  sigaction(SIGINT, &old_interrupt_, nullptr);
  sigaction(SIGTERM, &old_terminate_, nullptr);
}

bool StopSignals::requested() const {
  return g_interrupts != 0;
}

bool StopSignals::urgent() const {
  return g_interrupts > 1 || g_terminated != 0;
}

}  // namespace calbench::bench

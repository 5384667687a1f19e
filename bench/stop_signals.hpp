#pragma once
// Ctrl-C and SIGTERM as a command's request to stop, for the scope of that
// command: the handlers are installed when a StopSignals is made and the
// previous ones put back when it goes. The handler only counts (it is
// async-signal-safe); the command's loop asks:
//   requested()  any SIGINT or SIGTERM since it was made: end at the next
//                safe point (a run: after the step under way);
//   urgent()     a second SIGINT, or a SIGTERM (a service being stopped):
//                end now, leaving the bench safe.
// One at a time: the counts are process-wide, as signals are.
#include <signal.h>

namespace calbench::bench {

class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;

  bool requested() const;
  bool urgent() const;

 private:
  struct sigaction old_interrupt_ {
  }, old_terminate_{};
};

}  // namespace calbench::bench

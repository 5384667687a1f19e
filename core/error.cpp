#include "core/error.hpp"

namespace calbench {

const char* to_string(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::invalid_input:
      return "invalid input";
    case ErrorKind::insufficient:
      return "insufficient data";
    case ErrorKind::degenerate:
      return "degenerate data";
    case ErrorKind::not_converged:
      return "not converged";
    case ErrorKind::io:
      return "i/o error";
    case ErrorKind::integrity:
      return "integrity error";
    case ErrorKind::timeout:
      return "timeout";
    case ErrorKind::device_exception:
      return "device exception";
    case ErrorKind::protocol:
      return "protocol error";
    case ErrorKind::connection:
      return "connection error";
    case ErrorKind::bench:
      return "bench error";
    case ErrorKind::interrupted:
      return "interrupted";
  }
  return "error";
}

}  // namespace calbench

#include "calib/error.hpp"

namespace calbench {

const char* to_string(ErrorKind kind) {
  switch (kind) {
    case ErrorKind::invalid_input: return "invalid input";
    case ErrorKind::insufficient: return "insufficient data";
    case ErrorKind::degenerate: return "degenerate data";
    case ErrorKind::not_converged: return "not converged";
    case ErrorKind::io: return "i/o error";
    case ErrorKind::integrity: return "integrity error";
  }
  return "error";
}

}  // namespace calbench

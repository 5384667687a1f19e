#pragma once
// Recoverable errors are returned, never printed deep inside (ccache style).
// An Error names what kind of thing went wrong and carries a message that is
// meant for the technician: it names the file, line, segment or field and,
// where there is one, the fix.
#include <optional>
#include <string>
#include <tl/expected.hpp>
#include <utility>

namespace calbench {

enum class ErrorKind {
  invalid_input,     // a file or option the user gave is malformed
  insufficient,      // the data does not contain what the method needs
  degenerate,        // the data is there but does not determine the answer
  not_converged,     // an iterative solver gave up
  io,                // reading or writing a file failed
  integrity,         // a file's schema or checksum is wrong
  timeout,           // a device did not answer in time
  device_exception,  // a device answered with a Modbus exception (or an alarm)
  protocol,          // a reply was malformed (bad CRC, wrong function, wrong length)
  connection,        // a link was lost or could not be opened
  bench,             // an instrument did something the bench cannot work with
  interrupted,       // stopped on request (Ctrl-C, SIGTERM): nothing failed
};

const char* to_string(ErrorKind kind);

struct Error {
  Error() = default;
  Error(ErrorKind k, std::string m, std::optional<std::string> u = std::nullopt)
      : kind(k), message(std::move(m)), unquoted(std::move(u)) {}

  ErrorKind kind = ErrorKind::invalid_input;
  std::string message;
  // Set where `message` may quote the text of a file the user named (a field,
  // a value): the same error without it — the file, the line and what is
  // wrong — for whoever may not read that file (the station's page).
  std::optional<std::string> unquoted;
};

template <typename T>
using Expected = tl::expected<T, Error>;

inline tl::unexpected<Error> fail(ErrorKind kind, std::string message) {
  return tl::unexpected<Error>(Error{kind, std::move(message)});
}

}  // namespace calbench

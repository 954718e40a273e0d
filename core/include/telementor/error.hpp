#pragma once
// The one exception hierarchy of telementor (in the spirit of libfranka's franka::Exception).
//
// Exceptions are for setup only: building objects, loading files, parsing flags, opening
// sockets. The hot path (servo tick, link I/O) never throws; it returns status values
// (enum class, std::error_code) and counts what went wrong.
//
//   Error                     everything telementor throws derives from this
//   ├── InvalidArgument       a value outside its documented range, handed to an API
//   ├── StateError            a call in the wrong state (start() twice, write after close)
//   ├── UsageError            a bad command line (flag, value, combination)
//   ├── InputError            bad input from a file or a stream, with where it is
//   │   ├── ConfigError       a YAML config or a config string (netem, durations)
//   │   ├── CsvError          a CSV data file
//   │   └── KeyFileError      a session key file
//   ├── IoError               the operating system said no (files, sockets, processes)
//   │   └── RealtimeError     the real-time policy is `enforce` and the OS refused it
//   └── RunError              a run that went wrong (a peer that never came up, a result
//                             that cannot be trusted)
//
// exit_code() maps them to the CLI's documented exit codes: 2 for usage and input errors,
// 1 for everything else.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <system_error>

namespace telementor {

/// Base of every exception telementor throws.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

/// A value outside its documented range, handed to an API at setup.
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

/// A call in the wrong state (e.g. start() on a running thread).
class StateError : public Error {
 public:
  using Error::Error;
};

/// A bad command line: printed as "<program>: <what>", exit code 2.
class UsageError : public Error {
 public:
  using Error::Error;
};

/// Bad input from a file or a stream. Carries where the problem is, each part optional.
class InputError : public Error {
 public:
  /// what() is exactly `what`; the location is for programs that want the parts.
  InputError(const std::string& what, std::string file, std::size_t line, std::size_t column, std::string field);
  /// The file (or source name); empty when the input was not a file (a flag, a string).
  [[nodiscard]] const std::string& file() const noexcept { return file_; }
  /// 1-based line; 0 when unknown or not applicable.
  [[nodiscard]] std::size_t line() const noexcept { return line_; }
  /// 1-based column; 0 when unknown or not applicable.
  [[nodiscard]] std::size_t column() const noexcept { return column_; }
  /// The key, column or field the problem is in (dotted for config keys); may be empty.
  [[nodiscard]] const std::string& field() const noexcept { return field_; }

 private:
  std::string file_;
  std::size_t line_;
  std::size_t column_;
  std::string field_;
};

/// A bad configuration. what(): "<file>:<line>:<column>: <key>: <problem>", each location
/// part left out when unknown.
class ConfigError : public InputError {
 public:
  ConfigError(std::string file, int line, int column, std::string key, const std::string& problem);
  /// The dotted key, e.g. "hand.stiffness_n_mm" (same as field()).
  [[nodiscard]] const std::string& key() const noexcept { return field(); }
};

/// A malformed or unreadable CSV file. what(): "<file>:<line>: column '<name>': <problem>"
/// (line and column left out where they do not apply).
class CsvError : public InputError {
 public:
  CsvError(std::string file, std::size_t line, std::string column, const std::string& problem);
  /// The column's header name (same as field()); empty when not about one column.
  [[nodiscard]] const std::string& column_name() const noexcept { return field(); }
};

/// A refused session key file; what() names the file (and line where there is one).
class KeyFileError : public InputError {
 public:
  explicit KeyFileError(const std::string& what, std::string file = {}, std::size_t line = 0);
};

/// The operating system refused something (open, bind, spawn, eventfd...).
class IoError : public Error {
 public:
  explicit IoError(const std::string& what, std::error_code code = {});
  /// The OS's error, when there is one.
  [[nodiscard]] std::error_code code() const noexcept { return code_; }

 private:
  std::error_code code_;
};

/// The real-time policy is `enforce` and the OS refused SCHED_FIFO, affinity or locking.
class RealtimeError : public IoError {
 public:
  using IoError::IoError;
};

/// A run that went wrong after a good start: a peer that never came up, a process that did
/// not stop, a result that cannot be trusted.
class RunError : public Error {
 public:
  using Error::Error;
};

/// The exit code the CLIs use for `e`: 2 for UsageError and InputError, else 1.
[[nodiscard]] int exit_code(const std::exception& e) noexcept;

}  // namespace telementor

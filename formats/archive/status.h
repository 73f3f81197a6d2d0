// Status and Result: the error channel for anything read from a file or the command line.
//
// Programmer contracts use assert(); everything that depends on input returns a Status whose
// message names the file, the offset where known, and the cause. Codes are stable and map to the
// CLI's exit codes (see tools/cli_main.cpp).
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace sokudo {

enum class ErrorCode : int {
  kOk = 0,
  kInvalidArgument = 1,  // bad command-line value or option combination
  kNotFound = 2,         // file, dataset, grid or object missing
  kIo = 3,               // read/write/fsync/rename failure
  kFormat = 4,           // malformed or truncated input / archive
  kUnsupported = 5,      // valid input using a feature we do not handle
  kChecksum = 6,         // stored checksum does not match
  kOutOfRange = 7,       // size or index overflow / out of bounds
  kInternal = 8,
  kAborted = 9,  // stopped because another process of a split conversion failed
};

const char* error_code_name(ErrorCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status ok() { return {}; }
  bool is_ok() const { return code_ == ErrorCode::kOk; }
  explicit operator bool() const { return is_ok(); }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "<code name>: <message>"
  std::string to_string() const;

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
};

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}                                     // NOLINT: implicit by design
  Result(Status status) : status_(std::move(status)) { assert(!status_.is_ok()); }  // NOLINT

  bool is_ok() const { return value_.has_value(); }
  explicit operator bool() const { return is_ok(); }
  const Status& status() const { return status_; }
  T& value() & {
    assert(is_ok());
    return *value_;
  }
  const T& value() const& {
    assert(is_ok());
    return *value_;
  }
  T&& value() && {
    assert(is_ok());
    return std::move(*value_);
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }

 private:
  std::optional<T> value_;
  Status status_;
};

inline Status error(ErrorCode code, std::string message) { return Status(code, std::move(message)); }

}  // namespace sokudo

#define SOKUDO_TRY(expr)                                        \
  do {                                                          \
    ::sokudo::Status sokudo_try_status_ = (expr);               \
    if (!sokudo_try_status_.is_ok()) return sokudo_try_status_; \
  } while (0)

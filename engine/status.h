// engine/status.h
// Error handling for everything that takes user input: Status and Result<T>, whose
// messages name the place, the value and what was expected (STYLE.md section 5).
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <variant>

namespace ul {

enum class ErrorCode {
  kOk = 0,
  kInvalidArgument,  ///< a caller-supplied value is out of range or inconsistent
  kNotFound,         ///< a file, folder, key or frame does not exist
  kCorruptData,      ///< a file exists but its contents are malformed or truncated
  kIoError,          ///< the OS refused a read or write
  kUnsupported,      ///< a valid request this build cannot serve (format version, ...)
  kInternal,         ///< a library we call failed unexpectedly
};

/// Name of the code, for messages ("corrupt data").
inline const char* ErrorCodeName(ErrorCode code) {
  switch (code) {
    case ErrorCode::kOk: return "ok";
    case ErrorCode::kInvalidArgument: return "invalid argument";
    case ErrorCode::kNotFound: return "not found";
    case ErrorCode::kCorruptData: return "corrupt data";
    case ErrorCode::kIoError: return "I/O error";
    case ErrorCode::kUnsupported: return "unsupported";
    case ErrorCode::kInternal: return "internal error";
  }
  return "unknown error";
}

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }
  /// "corrupt data: <message>", or "ok".
  std::string ToString() const {
    return ok() ? std::string("ok") : std::string(ErrorCodeName(code_)) + ": " + message_;
  }

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
};

/// A value or the Status that says why there is none.
template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : data_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : data_(std::move(status)) {  // NOLINT
    if (std::get<Status>(data_).ok()) {
      data_ = Status(ErrorCode::kInternal, "Result constructed from an ok Status without a value");
    }
  }

  bool ok() const { return std::holds_alternative<T>(data_); }
  const Status& status() const {
    static const Status kOkStatus;
    return ok() ? kOkStatus : std::get<Status>(data_);
  }
  T& value() & { return std::get<T>(data_); }
  const T& value() const& { return std::get<T>(data_); }
  T&& value() && { return std::get<T>(std::move(data_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  std::variant<T, Status> data_;
};

// Header-only (like the rest of this file) so every layer, kernels/ included, can check
// without linking engine/.
[[noreturn]] inline void CheckFailed(const char* file, int line, const char* condition) {
  std::fprintf(stderr, "%s:%d: UL_CHECK failed: %s\n", file, line, condition);
  std::abort();
}

}  // namespace ul

#define UL_STATUS_CONCAT_INNER(a, b) a##b
#define UL_STATUS_CONCAT(a, b) UL_STATUS_CONCAT_INNER(a, b)

/// Returns the Status of `expr` from the enclosing function when it is an error.
#define UL_RETURN_IF_ERROR(expr)              \
  do {                                        \
    ::ul::Status ul_status_ = (expr);         \
    if (!ul_status_.ok()) return ul_status_;  \
  } while (0)

/// `UL_ASSIGN_OR_RETURN(auto x, MakeX());` unwraps a Result or returns its Status.
#define UL_ASSIGN_OR_RETURN(lhs, expr) \
  UL_ASSIGN_OR_RETURN_IMPL(UL_STATUS_CONCAT(ul_result_, __LINE__), lhs, expr)
#define UL_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                             \
  if (!tmp.ok()) return tmp.status();            \
  lhs = std::move(tmp).value()

/// Bugs only (never user input): aborts with file:line, in every build.
#define UL_CHECK(cond) \
  ((cond) ? (void)0 : ::ul::CheckFailed(__FILE__, __LINE__, #cond))
/// Like UL_CHECK, compiled only into builds with assertions (the test build).
#ifdef NDEBUG
#define UL_DCHECK(cond) ((void)0)
#else
#define UL_DCHECK(cond) UL_CHECK(cond)
#endif

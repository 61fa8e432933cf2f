// Errors as values at the API boundary: Status carries a code and a message
// naming the thing that is wrong (file, frame, chunk, offset). No exception
// leaves include/amrg.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <utility>

namespace amrg {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument,   // bad option or parameter from the caller
  kNotFound,          // missing file or directory
  kIoError,           // read/write failure
  kInvalidData,       // malformed input mesh, corrupted container
  kUnsupported,       // valid but not supported (e.g. unknown major version)
  kInternal,          // a bug: an invariant did not hold
  kResourceExhausted, // valid, but beyond the caller's DecodeBudget
};

const char* StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}
  static Status Ok() { return Status(); }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }
  // "invalid data: frame_0003.obj: line 17: ..."
  std::string ToString() const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

inline Status InvalidArgument(std::string m) { return Status(StatusCode::kInvalidArgument, std::move(m)); }
inline Status NotFound(std::string m) { return Status(StatusCode::kNotFound, std::move(m)); }
inline Status IoError(std::string m) { return Status(StatusCode::kIoError, std::move(m)); }
inline Status InvalidData(std::string m) { return Status(StatusCode::kInvalidData, std::move(m)); }
inline Status Unsupported(std::string m) { return Status(StatusCode::kUnsupported, std::move(m)); }
inline Status Internal(std::string m) { return Status(StatusCode::kInternal, std::move(m)); }
inline Status ResourceExhausted(std::string m) { return Status(StatusCode::kResourceExhausted, std::move(m)); }

// A value or the Status that explains why there is none. Converts implicitly
// from both, so a function can `return mesh;` or `return InvalidData(...)`.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(Status status) : status_(std::move(status)) { assert(!status_.ok()); }
  StatusOr(T value) : value_(std::move(value)) {}

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  T& value() & { assert(ok()); return *value_; }
  const T& value() const& { assert(ok()); return *value_; }
  T&& value() && { assert(ok()); return std::move(*value_); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace amrg

#define AMRG_CONCAT_INNER(a, b) a##b
#define AMRG_CONCAT(a, b) AMRG_CONCAT_INNER(a, b)

#define AMRG_RETURN_IF_ERROR(expr)            \
  do {                                        \
    ::amrg::Status amrg_status_ = (expr);     \
    if (!amrg_status_.ok()) return amrg_status_; \
  } while (0)

#define AMRG_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                               \
  if (!tmp.ok()) return tmp.status();              \
  lhs = std::move(tmp).value()

#define AMRG_ASSIGN_OR_RETURN(lhs, expr) \
  AMRG_ASSIGN_OR_RETURN_IMPL(AMRG_CONCAT(amrg_statusor_, __LINE__), lhs, expr)

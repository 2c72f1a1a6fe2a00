// milltwin::Result — a value or an error message naming the offending file, line or field.
// The one error model of the libraries: errors are values at every I/O edge (config files,
// CSV, restart files) and out of every run; exceptions stay inside a module. [[nodiscard]]:
// a Result dropped on the floor is a compile warning.
#pragma once

#include <cassert>
#include <string>
#include <utility>
#include <variant>

namespace milltwin {

struct Error {
  std::string message;  // e.g. "mill.toml:12: vial.diameter_mm must be in (10, 1000], got 5"
};

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : v_(std::move(value)) {}            // NOLINT: implicit by design
  Result(Error error) : v_(std::move(error)) {}        // NOLINT
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { assert(ok()); return std::get<0>(v_); }
  const T& value() const& { assert(ok()); return std::get<0>(v_); }
  T&& value() && { assert(ok()); return std::get<0>(std::move(v_)); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  const std::string& error() const { assert(!ok()); return std::get<1>(v_).message; }

 private:
  std::variant<T, Error> v_;
};

// For operations that return nothing on success.
struct Ok {};
using Status = Result<Ok>;

}  // namespace milltwin

// Errors for start-up and tool paths: a message that names the file, field and what was expected.
// The real-time path uses enum status codes instead (no strings, no allocation).
#pragma once

#include <expected>
#include <string>
#include <utility>

namespace palvol {

struct Error {
  std::string message;
};

template <typename T = void>
using Result = std::expected<T, Error>;

[[nodiscard]] inline std::unexpected<Error> fail(std::string message) {
  return std::unexpected<Error>(Error{std::move(message)});
}

}  // namespace palvol

// Early return on error for start-up code: binds the value of a Result to `var`.
#define PALVOL_TRY(var, expr)                            \
  auto var##_r = (expr);                                 \
  if (!var##_r) return std::unexpected(var##_r.error()); \
  auto var = std::move(*var##_r)

// Early return on error for a Result<> (no value).
#define PALVOL_CHECK(expr)                                               \
  do {                                                                   \
    auto palvol_check_r = (expr);                                        \
    if (!palvol_check_r) return std::unexpected(palvol_check_r.error()); \
  } while (0)

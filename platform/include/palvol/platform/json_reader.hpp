// Reading JSON files (captures, scenes, calibrations) with errors a user can act on:
//   capture.json: cameras[1].fx: expected a positive number, got -3
// parse_json() checks the syntax first, naming the byte, line and field of a fault, and refuses
// what nlohmann's parser would let through or throw for: duplicate keys, numbers that overflow to
// ±inf, nesting deeper than 64 levels, more than 100 000 values. JsonReader then reads one value's
// fields by path; every getter checks type and range. No exception leaves either (the TOML
// counterpart: config_reader).
#pragma once

#include "palvol/base/result.hpp"

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace palvol {

// Parses `text`; messages start with "SOURCE: ".
[[nodiscard]] Result<nlohmann::json> parse_json(std::string_view text, const std::string& source);

// One value of a document and its path ("cameras[1].fx"; "" for the root). It borrows the value:
// the document must outlive the reader. Member getters fail with
//   SOURCE: PATH.KEY: missing (expected WHAT)
//   SOURCE: PATH.KEY: expected WHAT, got VALUE      (VALUE as the file has it, cut to 60 characters)
class JsonReader {
 public:
  JsonReader(const nlohmann::json& root, std::string source) : value_(&root), source_(std::move(source)) {}

  [[nodiscard]] const nlohmann::json& value() const { return *value_; }
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] const std::string& source() const { return source_; }

  // "SOURCE: PATH: WHAT" ("SOURCE: WHAT" at the root), and the same for the member `key`.
  [[nodiscard]] std::unexpected<Error> error(std::string_view what) const;
  [[nodiscard]] std::unexpected<Error> error_at(std::string_view key, std::string_view what) const;
  // "SOURCE: PATH: expected WHAT, got VALUE".
  [[nodiscard]] std::unexpected<Error> expected(std::string_view what) const;

  // This value itself.
  [[nodiscard]] Result<> require_object(std::string_view what) const;
  [[nodiscard]] Result<> require_array(std::string_view what) const;
  [[nodiscard]] Result<double> as_number(std::string_view what = "a finite number") const;
  // Integers only: 640.0 is not a pixel count.
  [[nodiscard]] Result<std::int64_t> as_integer(std::int64_t lo, std::int64_t hi, std::string_view what) const;
  [[nodiscard]] Result<std::string> as_string(std::string_view what = "a string") const;
  [[nodiscard]] Result<bool> as_boolean() const;
  // An array of exactly `count` finite numbers: a wrong type or length is reported here
  // ("expected WHAT, got an array of 3"), a bad element at the element ("PATH[7]: expected a
  // finite number, got null").
  [[nodiscard]] Result<std::vector<double>> as_numbers(std::size_t count, std::string_view what) const;

  // Elements of an array (require_array() first): size() is 0 for any other value, and an
  // element past the end reads as null.
  [[nodiscard]] std::size_t size() const;
  [[nodiscard]] JsonReader element(std::size_t i) const;

  // Members of an object (require_object() first; of any other value every key is missing).
  [[nodiscard]] bool has(std::string_view key) const;
  [[nodiscard]] Result<JsonReader> member(std::string_view key, std::string_view what) const;
  [[nodiscard]] std::optional<JsonReader> optional(std::string_view key) const;
  [[nodiscard]] Result<JsonReader> object(std::string_view key, std::string_view what) const;
  [[nodiscard]] Result<JsonReader> array(std::string_view key, std::string_view what) const;

  [[nodiscard]] Result<double> number(std::string_view key, std::string_view what = "a finite number") const;
  [[nodiscard]] Result<double> number(std::string_view key, double lo, double hi) const;  // "a number in [lo, hi]"
  [[nodiscard]] Result<double> number_or(std::string_view key, double fallback, double lo, double hi) const;
  [[nodiscard]] Result<double> positive(std::string_view key) const;      // > 0
  [[nodiscard]] Result<double> non_negative(std::string_view key) const;  // >= 0
  [[nodiscard]] Result<std::int64_t> integer(std::string_view key, std::int64_t lo, std::int64_t hi, std::string_view what) const;
  [[nodiscard]] Result<bool> boolean(std::string_view key) const;
  [[nodiscard]] Result<std::string> string(std::string_view key, std::string_view what = "a string") const;
  [[nodiscard]] Result<std::string> string_or(std::string_view key, std::string fallback) const;
  // A string that must be one of `choices`: "expected "a", "b" or "c", got "d"".
  [[nodiscard]] Result<std::string> choice(std::string_view key, std::initializer_list<std::string_view> choices) const;
  [[nodiscard]] Result<std::string> choice_or(std::string_view key, std::string fallback,
                                              std::initializer_list<std::string_view> choices) const;
  [[nodiscard]] Result<std::vector<double>> numbers(std::string_view key, std::size_t count, std::string_view what) const;
  // `count` numbers each in [lo, hi]; any fault is reported at the array: "expected 3 numbers in
  // [0.01, 3], got [0.4,-0.3,0.2]".
  [[nodiscard]] Result<std::vector<double>> numbers(std::string_view key, std::size_t count, double lo, double hi) const;
  [[nodiscard]] Result<std::vector<double>> numbers_or(std::string_view key, std::vector<double> fallback, double lo,
                                                       double hi) const;

  // Error if the object holds a key not in `known` ("PATH.KEY: unknown field (known: a, b)").
  [[nodiscard]] Result<> reject_unknown(std::initializer_list<std::string_view> known) const;

 private:
  JsonReader(const nlohmann::json* value, std::string path, std::string source)
      : value_(value), path_(std::move(path)), source_(std::move(source)) {}
  [[nodiscard]] std::string key_path(std::string_view key) const;
  [[nodiscard]] Result<std::vector<double>> ranged_numbers(std::size_t count, double lo, double hi) const;

  const nlohmann::json* value_;
  std::string path_;
  std::string source_;
};

}  // namespace palvol

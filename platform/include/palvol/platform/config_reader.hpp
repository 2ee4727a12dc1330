// Reading TOML configuration with errors a site engineer can act on:
//   etc/arch.toml:12: camera[1].width: expected an integer in [1, 16384], got "640px"
// Every getter checks type and range; reject_unknown() catches misspelt keys. toml++ stays inside
// config_reader.cpp so its heavy headers compile once.
#pragma once

#include "palvol/base/result.hpp"

#include <array>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace palvol {

// One value of an enum field as the file spells it: the table of these is the only place the
// name and the value meet (docs/config.md lists them).
template <typename E>
struct Named {
  std::string_view name;
  E value;
};

class ConfigNode {
 public:
  // Parses `path`; a syntax error names the file, line and column.
  [[nodiscard]] static Result<ConfigNode> parse_file(const std::filesystem::path& path);
  [[nodiscard]] static Result<ConfigNode> parse_string(std::string_view text, std::string source_name);

  [[nodiscard]] bool has(std::string_view key) const;

  [[nodiscard]] Result<double> number(std::string_view key, double lo, double hi) const;
  [[nodiscard]] Result<double> number_or(std::string_view key, double fallback, double lo, double hi) const;
  [[nodiscard]] Result<std::int64_t> integer(std::string_view key, std::int64_t lo, std::int64_t hi) const;
  [[nodiscard]] Result<std::int64_t> integer_or(std::string_view key, std::int64_t fallback, std::int64_t lo,
                                                std::int64_t hi) const;
  [[nodiscard]] Result<bool> boolean(std::string_view key) const;
  [[nodiscard]] Result<bool> boolean_or(std::string_view key, bool fallback) const;
  [[nodiscard]] Result<std::string> string(std::string_view key) const;
  [[nodiscard]] Result<std::string> string_or(std::string_view key, std::string fallback) const;
  // A string that must be one of `choices`.
  [[nodiscard]] Result<std::string> choice(std::string_view key, std::initializer_list<std::string_view> choices) const;
  [[nodiscard]] Result<std::string> choice_or(std::string_view key, std::string fallback,
                                              std::initializer_list<std::string_view> choices) const;
  // The same, read straight into the enum: `names` lists every value and how the file spells it.
  template <typename E, std::size_t N>
  [[nodiscard]] Result<E> choice(std::string_view key, const std::array<Named<E>, N>& names) const {
    std::array<std::string_view, N> spelled;
    for (std::size_t i = 0; i < N; ++i) spelled[i] = names[i].name;
    PALVOL_TRY(i, choice_index(key, spelled));
    return names[i].value;
  }
  template <typename E, std::size_t N>
  [[nodiscard]] Result<E> choice_or(std::string_view key, E fallback, const std::array<Named<E>, N>& names) const {
    if (!has(key)) return fallback;
    return choice(key, names);
  }
  // An array of exactly n numbers, each in [lo, hi].
  [[nodiscard]] Result<std::vector<double>> numbers(std::string_view key, std::size_t n, double lo, double hi) const;
  // An array of at most `most` strings; absent: empty.
  [[nodiscard]] Result<std::vector<std::string>> strings_or_none(std::string_view key, std::size_t most) const;

  [[nodiscard]] Result<ConfigNode> table(std::string_view key) const;
  [[nodiscard]] std::optional<ConfigNode> optional_table(std::string_view key) const;
  [[nodiscard]] Result<std::vector<ConfigNode>> tables(std::string_view key) const;  // [[key]] array

  // Error if the table holds a key not in `known`; catches typos that would otherwise be ignored.
  [[nodiscard]] Result<> reject_unknown(std::initializer_list<std::string_view> known) const;

  // "FILE:LINE: path.key: " prefix for messages about this node's key.
  [[nodiscard]] std::string where(std::string_view key) const;
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  struct Document;
  ConfigNode(std::shared_ptr<const Document> doc, const void* table, std::string path)
      : doc_(std::move(doc)), table_(table), path_(std::move(path)) {}
  [[nodiscard]] std::string key_path(std::string_view key) const;
  [[nodiscard]] Result<std::size_t> choice_index(std::string_view key, std::span<const std::string_view> choices) const;

  std::shared_ptr<const Document> doc_;
  const void* table_ = nullptr;  // const toml::table*
  std::string path_;             // "" for the root, "camera[1]" for an element of [[camera]]
};

}  // namespace palvol

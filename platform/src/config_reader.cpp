#include "palvol/platform/config_reader.hpp"

#include "palvol/platform/files.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <sstream>

namespace palvol {

struct ConfigNode::Document {
  std::string source;  // file name as given
  toml::table root;
};

namespace {

const toml::table& as_table(const void* p) { return *static_cast<const toml::table*>(p); }

std::string describe(const toml::node& n) {
  std::ostringstream ss;
  if (n.is_string()) {
    ss << '"' << n.as_string()->get() << '"';
  } else if (n.is_table()) {
    ss << "a table";
  } else if (n.is_array()) {
    ss << "an array";
  } else if (auto i = n.as_integer()) {
    ss << i->get();
  } else if (auto f = n.as_floating_point()) {
    ss << f->get();
  } else if (auto b = n.as_boolean()) {
    ss << (b->get() ? "true" : "false");
  } else {
    ss << "a value of another type";
  }
  return ss.str();
}

std::string range_text(double lo, double hi) {
  std::ostringstream ss;
  ss << '[' << lo << ", " << hi << ']';
  return ss.str();
}

}  // namespace

Result<ConfigNode> ConfigNode::parse_file(const std::filesystem::path& path) {
  // Read by the one file reader: a missing file or a directory is named as such, not parsed.
  PALVOL_TRY(text, read_text_file(path));
  return parse_string(text, path.string());
}

Result<ConfigNode> ConfigNode::parse_string(std::string_view text, std::string source_name) {
  auto doc = std::make_shared<Document>();
  doc->source = std::move(source_name);
  try {
    doc->root = toml::parse(text, doc->source);
  } catch (const toml::parse_error& e) {
    std::ostringstream ss;
    ss << doc->source << ':' << e.source().begin.line << ':' << e.source().begin.column << ": " << e.description();
    return fail(ss.str());
  }
  const void* root = &doc->root;
  return ConfigNode(std::move(doc), root, "");
}

std::string ConfigNode::key_path(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

std::string ConfigNode::where(std::string_view key) const {
  std::ostringstream ss;
  ss << doc_->source;
  const toml::table& t = as_table(table_);
  const toml::node* n = key.empty() ? nullptr : t.get(key);
  // A missing key has no line of its own: name its table's header line, except for the root
  // table, whose "line" would be meaningless.
  const auto& src = n ? n->source() : t.source();
  if (src.begin.line > 0 && (n || !path_.empty())) ss << ':' << src.begin.line;
  const std::string p = key.empty() ? path_ : key_path(key);
  ss << ": ";
  if (!p.empty()) ss << p << ": ";
  return ss.str();
}

bool ConfigNode::has(std::string_view key) const { return as_table(table_).contains(key); }

Result<double> ConfigNode::number(std::string_view key, double lo, double hi) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n) return fail(where("") + "missing field '" + std::string(key) + "' (expected a number in " + range_text(lo, hi) + ")");
  double v = 0;
  if (auto i = n->as_integer()) {
    v = static_cast<double>(i->get());
  } else if (auto f = n->as_floating_point()) {
    v = f->get();
  } else {
    return fail(where(key) + "expected a number in " + range_text(lo, hi) + ", got " + describe(*n));
  }
  if (!std::isfinite(v) || v < lo || v > hi)
    return fail(where(key) + "expected a number in " + range_text(lo, hi) + ", got " + describe(*n));
  return v;
}

Result<double> ConfigNode::number_or(std::string_view key, double fallback, double lo, double hi) const {
  if (!has(key)) return fallback;
  return number(key, lo, hi);
}

Result<std::int64_t> ConfigNode::integer(std::string_view key, std::int64_t lo, std::int64_t hi) const {
  const toml::node* n = as_table(table_).get(key);
  const std::string expect = "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  if (!n) return fail(where("") + "missing field '" + std::string(key) + "' (" + expect + ")");
  auto i = n->as_integer();
  if (!i || i->get() < lo || i->get() > hi) return fail(where(key) + expect + ", got " + describe(*n));
  return i->get();
}

Result<std::int64_t> ConfigNode::integer_or(std::string_view key, std::int64_t fallback, std::int64_t lo, std::int64_t hi) const {
  if (!has(key)) return fallback;
  return integer(key, lo, hi);
}

Result<bool> ConfigNode::boolean(std::string_view key) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n) return fail(where("") + "missing field '" + std::string(key) + "' (expected true or false)");
  auto b = n->as_boolean();
  if (!b) return fail(where(key) + "expected true or false, got " + describe(*n));
  return b->get();
}

Result<bool> ConfigNode::boolean_or(std::string_view key, bool fallback) const {
  if (!has(key)) return fallback;
  return boolean(key);
}

Result<std::string> ConfigNode::string(std::string_view key) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n) return fail(where("") + "missing field '" + std::string(key) + "' (expected a string)");
  auto s = n->as_string();
  if (!s) return fail(where(key) + "expected a string, got " + describe(*n));
  return s->get();
}

Result<std::string> ConfigNode::string_or(std::string_view key, std::string fallback) const {
  if (!has(key)) return fallback;
  return string(key);
}

namespace {
std::string choices_text(std::span<const std::string_view> choices) {
  std::string s;
  for (auto c : choices) {
    if (!s.empty()) s += ", ";
    s += '"';
    s += c;
    s += '"';
  }
  return s;
}
}  // namespace

Result<std::size_t> ConfigNode::choice_index(std::string_view key, std::span<const std::string_view> choices) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n) return fail(where("") + "missing field '" + std::string(key) + "' (expected one of " + choices_text(choices) + ")");
  if (auto s = n->as_string()) {
    for (std::size_t i = 0; i < choices.size(); ++i)
      if (s->get() == choices[i]) return i;
  }
  return fail(where(key) + "expected one of " + choices_text(choices) + ", got " + describe(*n));
}

Result<std::string> ConfigNode::choice(std::string_view key, std::initializer_list<std::string_view> choices) const {
  const std::span<const std::string_view> names(choices.begin(), choices.size());
  PALVOL_TRY(i, choice_index(key, names));
  return std::string(names[i]);
}

Result<std::string> ConfigNode::choice_or(std::string_view key, std::string fallback,
                                          std::initializer_list<std::string_view> choices) const {
  if (!has(key)) return fallback;
  return choice(key, choices);
}

Result<std::vector<double>> ConfigNode::numbers(std::string_view key, std::size_t n, double lo, double hi) const {
  const toml::node* node = as_table(table_).get(key);
  const std::string expect = "expected an array of " + std::to_string(n) + " numbers in " + range_text(lo, hi);
  if (!node) return fail(where("") + "missing field '" + std::string(key) + "' (" + expect + ")");
  auto arr = node->as_array();
  if (!arr || arr->size() != n) return fail(where(key) + expect + ", got " + describe(*node));
  std::vector<double> out;
  out.reserve(n);
  for (const auto& e : *arr) {
    double v = 0;
    if (auto i = e.as_integer()) {
      v = static_cast<double>(i->get());
    } else if (auto f = e.as_floating_point()) {
      v = f->get();
    } else {
      return fail(where(key) + expect + ", got element " + describe(e));
    }
    if (!std::isfinite(v) || v < lo || v > hi) return fail(where(key) + expect + ", got element " + describe(e));
    out.push_back(v);
  }
  return out;
}

Result<std::vector<std::string>> ConfigNode::strings_or_none(std::string_view key, std::size_t most) const {
  const toml::node* node = as_table(table_).get(key);
  if (!node) return std::vector<std::string>{};
  const std::string expect = "expected an array of at most " + std::to_string(most) + " strings";
  auto arr = node->as_array();
  if (!arr || arr->size() > most) return fail(where(key) + expect + ", got " + describe(*node));
  std::vector<std::string> out;
  for (const auto& e : *arr) {
    auto str = e.as_string();
    if (!str) return fail(where(key) + expect + ", got element " + describe(e));
    out.push_back(str->get());
  }
  return out;
}

Result<ConfigNode> ConfigNode::table(std::string_view key) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n) return fail(where("") + "missing table [" + key_path(key) + "]");
  auto t = n->as_table();
  if (!t) return fail(where(key) + "expected a table, got " + describe(*n));
  return ConfigNode(doc_, t, key_path(key));
}

std::optional<ConfigNode> ConfigNode::optional_table(std::string_view key) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n || !n->is_table()) return std::nullopt;
  return ConfigNode(doc_, n->as_table(), key_path(key));
}

Result<std::vector<ConfigNode>> ConfigNode::tables(std::string_view key) const {
  const toml::node* n = as_table(table_).get(key);
  if (!n) return fail(where("") + "missing [[" + key_path(key) + "]] entries");
  auto arr = n->as_array();
  if (!arr) return fail(where(key) + "expected an array of tables ([[" + key_path(key) + "]]), got " + describe(*n));
  std::vector<ConfigNode> out;
  for (std::size_t i = 0; i < arr->size(); ++i) {
    auto t = (*arr)[i].as_table();
    if (!t) return fail(where(key) + "element " + std::to_string(i) + " is not a table");
    out.push_back(ConfigNode(doc_, t, key_path(key) + "[" + std::to_string(i) + "]"));
  }
  return out;
}

Result<> ConfigNode::reject_unknown(std::initializer_list<std::string_view> known) const {
  for (const auto& [k, v] : as_table(table_)) {
    bool ok = false;
    for (auto name : known) ok = ok || k.str() == name;
    if (!ok) {
      std::string list;
      for (auto name : known) list += (list.empty() ? "" : ", ") + std::string(name);
      return fail(where(k.str()) + "unknown field (known fields: " + list + ")");
    }
  }
  return {};
}

}  // namespace palvol

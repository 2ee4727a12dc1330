#include "palvol/platform/json_reader.hpp"

#include "palvol/base/numeric.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace palvol {

namespace {

using Json = nlohmann::json;

// The format nests four levels deep; a hostile file with deep nesting is rejected early.
constexpr std::size_t kMaxJsonDepth = 64;
// Our files hold a few thousand values at most (a manifest of 64 cameras: about 2000); a file with
// more is refused by this pass, which keeps only the nesting, before the document is built.
constexpr std::size_t kMaxJsonValues = 100'000;
// nlohmann's out_of_range id for a float literal that overflows to +-inf (e.g. 1e999).
constexpr int kJsonNumberOverflow = 406;

// A value as it appears in the file, shortened so a huge array cannot flood the message.
std::string shown(const Json& v) {
  // dump() prints non-finite numbers as null, which would hide the actual problem.
  if (v.is_number_float() && !std::isfinite(v.get<double>())) return format_number(v.get<double>());
  std::string s = v.dump(-1, ' ', false, Json::error_handler_t::replace);
  constexpr std::size_t kMaxShown = 60;
  if (s.size() > kMaxShown) s = s.substr(0, kMaxShown - 3) + "...";
  return s;
}

std::string member_path(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string element_path(const std::string& parent, std::size_t i) { return parent + "[" + std::to_string(i) + "]"; }

std::string range_text(double lo, double hi) { return "[" + format_number(lo) + ", " + format_number(hi) + "]"; }

// "a", "b" or "c"
std::string choices_text(std::initializer_list<std::string_view> choices) {
  std::string s;
  std::size_t i = 0;
  for (const auto c : choices) {
    if (i > 0) s += i + 1 == choices.size() ? " or " : ", ";
    s += "\"" + std::string(c) + "\"";
    ++i;
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Syntax pass. nlohmann's DOM parser throws for a number literal that overflows (1e999) without
// saying where, and silently keeps the last of duplicate keys. This SAX pass tracks the field path
// so both cases (and plain syntax errors) can be reported with the field, line and byte.

class JsonSyntaxCheck final : public Json::json_sax_t {
 public:
  explicit JsonSyntaxCheck(std::string_view text) : text_(text) {}

  [[nodiscard]] const std::string& problem() const { return problem_; }

  bool null() override { return on_value(); }
  bool boolean(bool /*val*/) override { return on_value(); }
  bool number_integer(number_integer_t /*val*/) override { return on_value(); }
  bool number_unsigned(number_unsigned_t /*val*/) override { return on_value(); }
  bool number_float(number_float_t /*val*/, const string_t& /*s*/) override { return on_value(); }
  bool string(string_t& /*val*/) override { return on_value(); }
  bool binary(binary_t& /*val*/) override { return on_value(); }

  bool start_object(std::size_t /*elements*/) override { return on_value() && push(false); }
  bool end_object() override {
    stack_.pop_back();
    return true;
  }
  bool start_array(std::size_t /*elements*/) override { return on_value() && push(true); }
  bool end_array() override {
    stack_.pop_back();
    return true;
  }

  bool key(string_t& val) override {
    Frame& f = stack_.back();
    f.key = val;
    if (!f.keys.insert(val).second) {
      problem_ = at(path(false), "duplicate key (each field may appear once per object)");
      return false;
    }
    return true;
  }

  bool parse_error(std::size_t position, const std::string& last_token, const Json::exception& ex) override {
    // `position` counts the bytes consumed, so the last byte read is at position - 1.
    if (ex.id == kJsonNumberOverflow) {
      // The offending value has not been reported yet, so an enclosing array's index is one short.
      const std::size_t start = position >= last_token.size() ? position - last_token.size() : 0;
      problem_ = at(path(true), "expected a finite number, got " + last_token + " (" + location(start) + ")");
    } else {
      std::string what = ex.what();
      // Drop nlohmann's "[json.exception.parse_error.101] " tag; the rest (with line and column)
      // is the useful part.
      if (const auto tag_end = what.find("] "); !what.empty() && what[0] == '[' && tag_end != std::string::npos)
        what = what.substr(tag_end + 2);
      const std::string near = path(false);
      problem_ = "invalid JSON (byte offset " + std::to_string(position > 0 ? position - 1 : 0) +
                 (near.empty() ? "" : ", near " + near) + "): " + what;
    }
    return false;
  }

 private:
  struct Frame {
    bool is_array = false;
    std::size_t next_index = 0;  // arrays: index of the next element
    std::string key;             // objects: the last key read
    std::set<std::string> keys;
  };

  static std::string at(const std::string& path, const std::string& what) { return path.empty() ? what : path + ": " + what; }

  bool on_value() {
    if (!stack_.empty() && stack_.back().is_array) ++stack_.back().next_index;
    if (++values_ > kMaxJsonValues) {
      problem_ = at(path(false), "more than " + std::to_string(kMaxJsonValues) + " values (no palvol file holds so many)");
      return false;
    }
    return true;
  }

  bool push(bool is_array) {
    if (stack_.size() >= kMaxJsonDepth) {
      std::string where = path(false);
      constexpr std::size_t kMaxPathShown = 60;  // the path is as deep as the nesting
      if (where.size() > kMaxPathShown) where = where.substr(0, kMaxPathShown) + "...";
      problem_ = at(where, "nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
      return false;
    }
    stack_.push_back(Frame{is_array, 0, {}, {}});
    return true;
  }

  // The path of the current value; `pending` means the innermost array's element was not counted.
  [[nodiscard]] std::string path(bool pending) const {
    std::string out;
    for (std::size_t i = 0; i < stack_.size(); ++i) {
      const Frame& f = stack_[i];
      if (f.is_array) {
        const bool innermost = i + 1 == stack_.size();
        const std::size_t count = f.next_index + ((pending && innermost) ? 1 : 0);
        if (count > 0) out = element_path(out, count - 1);
      } else if (!f.key.empty() || i + 1 < stack_.size()) {
        out = member_path(out, f.key);
      }
    }
    return out;
  }

  // "line L, column C, byte offset O" of a 0-based byte offset (columns count bytes, from 1).
  [[nodiscard]] std::string location(std::size_t offset) const {
    const std::size_t end = std::min(offset, text_.size());
    std::size_t line = 1;
    std::size_t line_start = 0;
    for (std::size_t i = 0; i < end; ++i) {
      if (text_[i] == '\n') {
        ++line;
        line_start = i + 1;
      }
    }
    return "line " + std::to_string(line) + ", column " + std::to_string(end - line_start + 1) + ", byte offset " +
           std::to_string(offset);
  }

  std::string_view text_;
  std::vector<Frame> stack_;
  std::size_t values_ = 0;
  std::string problem_;
};

}  // namespace

Result<nlohmann::json> parse_json(std::string_view text, const std::string& source) {
  JsonSyntaxCheck check(text);
  if (!Json::sax_parse(text, &check)) {
    const std::string& problem = check.problem();
    return fail(source + ": " + (problem.empty() ? std::string("invalid JSON") : problem));
  }
  // The syntax pass has accepted the text, so this parse does not fail; without exceptions it
  // would return a "discarded" value if it did.
  Json root = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (root.is_discarded()) return fail(source + ": invalid JSON");
  return root;
}

// --- Messages ----------------------------------------------------------------------------------

std::unexpected<Error> JsonReader::error(std::string_view what) const {
  return fail(path_.empty() ? source_ + ": " + std::string(what) : source_ + ": " + path_ + ": " + std::string(what));
}

std::unexpected<Error> JsonReader::error_at(std::string_view key, std::string_view what) const {
  return fail(source_ + ": " + key_path(key) + ": " + std::string(what));
}

std::unexpected<Error> JsonReader::expected(std::string_view what) const {
  return error("expected " + std::string(what) + ", got " + shown(*value_));
}

std::string JsonReader::key_path(std::string_view key) const { return member_path(path_, key); }

// --- This value --------------------------------------------------------------------------------

Result<> JsonReader::require_object(std::string_view what) const {
  if (!value_->is_object()) return expected(what);
  return {};
}

Result<> JsonReader::require_array(std::string_view what) const {
  if (!value_->is_array()) return expected(what);
  return {};
}

Result<double> JsonReader::as_number(std::string_view what) const {
  if (!value_->is_number()) return expected(what);
  const double d = value_->get<double>();
  if (!std::isfinite(d)) return expected(what);
  return d;
}

Result<std::int64_t> JsonReader::as_integer(std::int64_t lo, std::int64_t hi, std::string_view what) const {
  const Json& v = *value_;
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (hi < 0 || u > static_cast<std::uint64_t>(hi)) return expected(what);
    const auto i = static_cast<std::int64_t>(u);
    if (i < lo) return expected(what);
    return i;
  }
  if (v.is_number_integer()) {
    const auto i = v.get<std::int64_t>();
    if (i < lo || i > hi) return expected(what);
    return i;
  }
  return expected(what);  // floats too
}

Result<std::string> JsonReader::as_string(std::string_view what) const {
  if (!value_->is_string()) return expected(what);
  return value_->get<std::string>();
}

Result<bool> JsonReader::as_boolean() const {
  if (!value_->is_boolean()) return expected("true or false");
  return value_->get<bool>();
}

Result<std::vector<double>> JsonReader::as_numbers(std::size_t count, std::string_view what) const {
  if (!value_->is_array()) return expected(what);
  if (value_->size() != count)
    return error("expected " + std::string(what) + ", got an array of " + std::to_string(value_->size()));
  std::vector<double> out;
  out.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    PALVOL_TRY(d, element(i).as_number());
    out.push_back(d);
  }
  return out;
}

Result<std::vector<double>> JsonReader::ranged_numbers(std::size_t count, double lo, double hi) const {
  const std::string what = std::to_string(count) + " numbers in " + range_text(lo, hi);
  if (!value_->is_array() || value_->size() != count) return expected(what);
  std::vector<double> out;
  out.reserve(count);
  for (const Json& e : *value_) {
    if (!e.is_number()) return expected(what);
    const double d = e.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi) return expected(what);
    out.push_back(d);
  }
  return out;
}

std::size_t JsonReader::size() const { return value_->is_array() ? value_->size() : 0; }

JsonReader JsonReader::element(std::size_t i) const {
  // Past the end, or not an array: a null value (whose getters fail) rather than nlohmann's throw.
  static const Json kNone;
  const Json* v = value_->is_array() && i < value_->size() ? &(*value_)[i] : &kNone;
  return JsonReader(v, element_path(path_, i), source_);
}

// --- Members -----------------------------------------------------------------------------------

bool JsonReader::has(std::string_view key) const { return value_->is_object() && value_->contains(key); }

std::optional<JsonReader> JsonReader::optional(std::string_view key) const {
  if (!value_->is_object()) return std::nullopt;
  const auto it = value_->find(key);
  if (it == value_->end()) return std::nullopt;
  return JsonReader(&*it, key_path(key), source_);
}

Result<JsonReader> JsonReader::member(std::string_view key, std::string_view what) const {
  auto m = optional(key);
  if (!m) return error_at(key, "missing (expected " + std::string(what) + ")");
  return std::move(*m);
}

Result<JsonReader> JsonReader::object(std::string_view key, std::string_view what) const {
  PALVOL_TRY(m, member(key, what));
  PALVOL_CHECK(m.require_object(what));
  return m;
}

Result<JsonReader> JsonReader::array(std::string_view key, std::string_view what) const {
  PALVOL_TRY(m, member(key, what));
  PALVOL_CHECK(m.require_array(what));
  return m;
}

Result<double> JsonReader::number(std::string_view key, std::string_view what) const {
  PALVOL_TRY(m, member(key, what));
  return m.as_number(what);
}

Result<double> JsonReader::number(std::string_view key, double lo, double hi) const {
  const std::string what = "a number in " + range_text(lo, hi);
  PALVOL_TRY(m, member(key, what));
  PALVOL_TRY(d, m.as_number(what));
  if (d < lo || d > hi) return m.expected(what);
  return d;
}

Result<double> JsonReader::number_or(std::string_view key, double fallback, double lo, double hi) const {
  if (!has(key)) return fallback;
  return number(key, lo, hi);
}

Result<double> JsonReader::positive(std::string_view key) const {
  constexpr std::string_view what = "a positive number";
  PALVOL_TRY(m, member(key, what));
  PALVOL_TRY(d, m.as_number(what));
  if (!(d > 0.0)) return m.expected(what);
  return d;
}

Result<double> JsonReader::non_negative(std::string_view key) const {
  constexpr std::string_view what = "a non-negative number";
  PALVOL_TRY(m, member(key, what));
  PALVOL_TRY(d, m.as_number(what));
  if (!(d >= 0.0)) return m.expected(what);
  return d;
}

Result<std::int64_t> JsonReader::integer(std::string_view key, std::int64_t lo, std::int64_t hi, std::string_view what) const {
  PALVOL_TRY(m, member(key, what));
  return m.as_integer(lo, hi, what);
}

Result<bool> JsonReader::boolean(std::string_view key) const {
  PALVOL_TRY(m, member(key, "true or false"));
  return m.as_boolean();
}

Result<std::string> JsonReader::string(std::string_view key, std::string_view what) const {
  PALVOL_TRY(m, member(key, what));
  return m.as_string(what);
}

Result<std::string> JsonReader::string_or(std::string_view key, std::string fallback) const {
  if (!has(key)) return fallback;
  return string(key);
}

Result<std::string> JsonReader::choice(std::string_view key, std::initializer_list<std::string_view> choices) const {
  const std::string what = choices_text(choices);
  PALVOL_TRY(m, member(key, what));
  if (m.value_->is_string()) {
    const auto& s = m.value_->get_ref<const std::string&>();
    if (std::find(choices.begin(), choices.end(), s) != choices.end()) return s;
  }
  return m.expected(what);
}

Result<std::string> JsonReader::choice_or(std::string_view key, std::string fallback,
                                          std::initializer_list<std::string_view> choices) const {
  if (!has(key)) return fallback;
  return choice(key, choices);
}

Result<std::vector<double>> JsonReader::numbers(std::string_view key, std::size_t count, std::string_view what) const {
  PALVOL_TRY(m, member(key, what));
  return m.as_numbers(count, what);
}

Result<std::vector<double>> JsonReader::numbers(std::string_view key, std::size_t count, double lo, double hi) const {
  PALVOL_TRY(m, member(key, std::to_string(count) + " numbers in " + range_text(lo, hi)));
  return m.ranged_numbers(count, lo, hi);
}

Result<std::vector<double>> JsonReader::numbers_or(std::string_view key, std::vector<double> fallback, double lo,
                                                   double hi) const {
  if (!has(key)) return fallback;
  return numbers(key, fallback.size(), lo, hi);
}

Result<> JsonReader::reject_unknown(std::initializer_list<std::string_view> known) const {
  if (!value_->is_object()) return {};
  for (auto it = value_->begin(); it != value_->end(); ++it) {
    if (std::find(known.begin(), known.end(), it.key()) != known.end()) continue;
    std::string list;
    for (const auto k : known) list += (list.empty() ? "" : ", ") + std::string(k);
    return error_at(it.key(), "unknown field (known: " + list + ")");
  }
  return {};
}

}  // namespace palvol

// palvol/platform/json_reader.hpp: the syntax pass names the byte, line and field of a fault;
// every getter's message is "SOURCE: PATH: expected WHAT, got VALUE" or "... missing (expected
// WHAT)", and nothing throws.
#include "palvol/platform/json_reader.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <limits>
#include <random>
#include <string>

namespace palvol {
namespace {

std::string parse_error(const std::string& text) {
  const auto r = parse_json(text, "f.json");
  EXPECT_FALSE(r.has_value()) << text;
  return r ? std::string() : r.error().message;
}

TEST(JsonParse, SyntaxErrorNamesByteAndNearestField) {
  const std::string e = parse_error("{\"a\": 1,\n \"b\": }");
  EXPECT_EQ(e.rfind("f.json: invalid JSON (byte offset ", 0), 0u) << e;
  EXPECT_NE(e.find("near b"), std::string::npos) << e;
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
  EXPECT_EQ(parse_error("").rfind("f.json: invalid JSON", 0), 0u);
}

TEST(JsonParse, RefusesDuplicateKeysOverflowAndDeepNesting) {
  EXPECT_EQ(parse_error(R"({"a": {"b": 1, "b": 2}})"), "f.json: a.b: duplicate key (each field may appear once per object)");
  EXPECT_EQ(parse_error(R"({"a": [1, 1e999]})"),
            "f.json: a[1]: expected a finite number, got 1e999 (line 1, column 11, byte offset 10)");
  EXPECT_NE(parse_error(std::string(100, '[') + std::string(100, ']')).find("nested deeper than 64 levels"), std::string::npos);
}

// 100 000 values in all (the array is one of them), checked before the document is built.
TEST(JsonParse, RefusesMoreThanAHundredThousandValues) {
  auto zeros = [](int n) {
    std::string s = "[0";
    for (int i = 1; i < n; ++i) s += ",0";
    return s + "]";
  };
  EXPECT_TRUE(parse_json(zeros(99'999), "f.json").has_value());
  EXPECT_EQ(parse_error(zeros(100'000)), "f.json: [99999]: more than 100000 values (no palvol file holds so many)");
}

TEST(JsonParse, AcceptsAValidDocument) {
  const auto r = parse_json(R"({"a": [1, 2.5], "b": "x"})", "f.json");
  ASSERT_TRUE(r.has_value()) << r.error().message;
  EXPECT_EQ((*r)["b"], "x");
}

class JsonReaderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto r = parse_json(R"({
      "name": "top", "count": 3, "big": 18446744073709551615, "half": 1.5, "neg": -2,
      "flag": true, "kind": "tof", "pose": [1, 2, "x"], "size": [0.4, -0.3, 0.2],
      "cameras": [{"fx": 0}, 7], "long": "0123456789012345678901234567890123456789012345678901234567890123456789"
    })",
                        "f.json");
    ASSERT_TRUE(r.has_value()) << r.error().message;
    doc_ = std::move(*r);
  }
  [[nodiscard]] JsonReader root() const { return JsonReader(doc_, "f.json"); }
  nlohmann::json doc_;
};

template <typename T>
std::string message(const Result<T>& r) {
  EXPECT_FALSE(r.has_value());
  return r ? std::string() : r.error().message;
}

TEST_F(JsonReaderTest, MissingFieldsSayWhatWasExpected) {
  EXPECT_EQ(message(root().number("nope")), "f.json: nope: missing (expected a finite number)");
  EXPECT_EQ(message(root().number("nope", 0, 10)), "f.json: nope: missing (expected a number in [0, 10])");
  EXPECT_EQ(message(root().choice("nope", {"a", "b", "c"})), "f.json: nope: missing (expected \"a\", \"b\" or \"c\")");
}

TEST_F(JsonReaderTest, WrongValuesShowWhatTheFileHas) {
  EXPECT_EQ(message(root().number("name")), "f.json: name: expected a finite number, got \"top\"");
  EXPECT_EQ(message(root().number("half", 2, 3)), "f.json: half: expected a number in [2, 3], got 1.5");
  EXPECT_EQ(message(root().positive("neg")), "f.json: neg: expected a positive number, got -2");
  EXPECT_EQ(message(root().non_negative("neg")), "f.json: neg: expected a non-negative number, got -2");
  EXPECT_EQ(message(root().string("count", "a camera name")), "f.json: count: expected a camera name, got 3");
  EXPECT_EQ(message(root().boolean("count")), "f.json: count: expected true or false, got 3");
  EXPECT_EQ(message(root().choice("kind", {"structured_light"})), "f.json: kind: expected \"structured_light\", got \"tof\"");
  EXPECT_EQ(message(root().number("long")),
            "f.json: long: expected a finite number, got \"01234567890123456789012345678901234567890123456789012345...");
}

TEST_F(JsonReaderTest, IntegersAreIntegersInRange) {
  EXPECT_EQ(*root().integer("count", 1, 5, "a count"), 3);
  EXPECT_EQ(message(root().integer("half", 1, 5, "a count")), "f.json: half: expected a count, got 1.5");
  EXPECT_EQ(message(root().integer("big", 0, std::numeric_limits<std::int64_t>::max(), "a count")),
            "f.json: big: expected a count, got 18446744073709551615");
  EXPECT_EQ(message(root().integer("neg", 0, 5, "a count")), "f.json: neg: expected a count, got -2");
}

TEST_F(JsonReaderTest, ArraysReportLengthAndElements) {
  EXPECT_EQ(message(root().numbers("pose", 4, "4 numbers")), "f.json: pose: expected 4 numbers, got an array of 3");
  EXPECT_EQ(message(root().numbers("pose", 3, "3 numbers")), "f.json: pose[2]: expected a finite number, got \"x\"");
  EXPECT_EQ(message(root().numbers("name", 3, "3 numbers")), "f.json: name: expected 3 numbers, got \"top\"");
  // A range belongs to the whole array's description.
  EXPECT_EQ(message(root().numbers("size", 3, 0.01, 3)), "f.json: size: expected 3 numbers in [0.01, 3], got [0.4,-0.3,0.2]");
  EXPECT_EQ(*root().numbers_or("absent", {1.0, 2.0}, 0, 5), (std::vector<double>{1.0, 2.0}));
}

TEST_F(JsonReaderTest, NestedPathsAndErrorsAtAField) {
  auto cams = root().array("cameras", "a list of cameras");
  ASSERT_TRUE(cams.has_value());
  EXPECT_EQ(message(cams->element(0).positive("fx")), "f.json: cameras[0].fx: expected a positive number, got 0");
  EXPECT_EQ(message(cams->element(1).require_object("a camera object")), "f.json: cameras[1]: expected a camera object, got 7");
  EXPECT_EQ(cams->element(0).error_at("fx", "too short").error().message, "f.json: cameras[0].fx: too short");
  EXPECT_EQ(root().error("expected a JSON object").error().message, "f.json: expected a JSON object");
  EXPECT_EQ(message(root().object("name", "an object")), "f.json: name: expected an object, got \"top\"");
}

TEST_F(JsonReaderTest, UnknownFieldsAreNamedWithTheKnownOnes) {
  EXPECT_EQ(message(root().reject_unknown({"name", "count", "big", "half", "neg", "flag", "kind", "pose", "size", "cameras"})),
            "f.json: long: unknown field (known: name, count, big, half, neg, flag, kind, pose, size, cameras)");
}

TEST_F(JsonReaderTest, FallbacksOnlyForAbsentFields) {
  EXPECT_EQ(*root().number_or("absent", 7.0, 0, 10), 7.0);
  EXPECT_EQ(message(root().number_or("half", 7.0, 2, 10)), "f.json: half: expected a number in [2, 10], got 1.5");
  EXPECT_EQ(*root().string_or("absent", "x"), "x");
  EXPECT_EQ(*root().choice_or("kind", "sl", {"sl", "tof"}), "tof");
  EXPECT_TRUE(*root().boolean("flag"));
}

// Seeded random edits of a valid document (bytes flipped, dropped, doubled, a digit or a bracket
// put in): each is a value or an error, nothing throws, and a reader walking whatever parsed
// (every getter on every member and element) only ever returns errors.
TEST(JsonParse, MutatedDocumentsAreErrorsNeverExceptions) {
  const std::string valid = R"({"format": "x/1", "n": [1, 2.5, -3e2], "o": {"s": "t", "b": true, "z": null},
    "a": [{"k": [0, 1]}, [], {}], "u": 18446744073709551615})";
  std::mt19937_64 rng(7);
  const std::string inserts = "{}[]\",:0-e.9\\ \n";
  int parsed = 0;
  for (int round = 0; round < 3000; ++round) {
    std::string text = valid;
    for (int edits = 1 + static_cast<int>(rng() % 3); edits > 0; --edits) {
      const std::size_t at = rng() % text.size();
      switch (rng() % 4) {
        case 0: text[at] = static_cast<char>(rng() % 256); break;
        case 1: text.erase(at, 1 + rng() % 4); break;
        case 2: text.insert(at, text.substr(at, 1 + rng() % 8)); break;
        default: text.insert(at, 1, inserts[rng() % inserts.size()]); break;
      }
      if (text.empty()) text = "{";
    }
    Result<nlohmann::json> doc = fail("");
    ASSERT_NO_THROW(doc = parse_json(text, "m.json")) << text;
    if (!doc) {
      EXPECT_EQ(doc.error().message.rfind("m.json: ", 0), 0u) << doc.error().message;
      continue;
    }
    ++parsed;
    const std::function<void(const JsonReader&, int)> walk = [&](const JsonReader& r, int depth) {
      for (const char* key : {"format", "n", "o", "s", "b", "z", "a", "k", "u"}) {
        (void)r.number(key);
        (void)r.number(key, 0, 10);
        (void)r.integer(key, 0, 5, "an integer");
        (void)r.string(key);
        (void)r.boolean(key);
        (void)r.choice(key, {"x/1", "t"});
        (void)r.numbers(key, 3, "3 numbers");
        (void)r.numbers(key, 2, 0, 1);
        if (auto m = r.optional(key); m && depth < 4) walk(*m, depth + 1);
      }
      (void)r.reject_unknown({"format"});
      for (std::size_t i = 0; i <= r.size() && depth < 4; ++i) walk(r.element(i), depth + 1);
    };
    ASSERT_NO_THROW(walk(JsonReader(*doc, "m.json"), 0)) << text;
  }
  EXPECT_GT(parsed, 100);  // the edits leave enough documents valid to walk
}

}  // namespace
}  // namespace palvol

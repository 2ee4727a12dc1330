// palvol/platform/json_reader.hpp: the syntax pass names the byte, line and field of a fault;
// every getter's message is "SOURCE: PATH: expected WHAT, got VALUE" or "... missing (expected
// WHAT)", and nothing throws.
#include "palvol/platform/json_reader.hpp"

#include <gtest/gtest.h>

#include <limits>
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
  EXPECT_NE(parse_error(std::string(100, '[') + std::string(100, ']')).find("nested deeper than 64 levels"),
            std::string::npos);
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
    })", "f.json");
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
  EXPECT_EQ(message(root().numbers("size", 3, 0.01, 3)),
            "f.json: size: expected 3 numbers in [0.01, 3], got [0.4,-0.3,0.2]");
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

}  // namespace
}  // namespace palvol

// Unit tests for palvol::ConfigNode (platform/config_reader.hpp): every getter's type and range
// checks, unknown keys, syntax errors, and that messages name the file, the line of the offending
// key and its full path ("camera[1].width"). Expected line numbers are counted by hand in the
// TOML texts below (kept one key per line so the counting is obvious).
#include "palvol/platform/config_reader.hpp"

#include <gtest/gtest.h>

#include "test_support.hpp"

#include <unistd.h>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace palvol {
namespace {

namespace fs = std::filesystem;
using palvol::testing::TempFile;

// gtest matcher-free substring check with a readable failure message.
::testing::AssertionResult contains(const std::string& haystack, const std::string& needle) {
  if (haystack.find(needle) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "\"" << haystack << "\" does not contain \"" << needle << "\"";
}

ConfigNode parse(const std::string& text, const std::string& source = "test.toml") {
  auto r = ConfigNode::parse_string(text, source);
  EXPECT_TRUE(r.has_value()) << (r ? "" : r.error().message);
  if (!r) std::abort();
  return *r;
}

// Line numbers:                 1            2               3                  4
const std::string kFlat =
    "name = \"arch\"\nwidth = 640\nratio = 0.5\nenabled = true\n"
    //   5                              6
    "fov_deg = [58.0, 45.0]\nmode = \"tof\"\n";

TEST(ConfigReader, GettersReturnTheValuesWritten) {
  const ConfigNode root = parse(kFlat);
  EXPECT_EQ(*root.string("name"), "arch");
  EXPECT_EQ(*root.integer("width", 1, 16384), 640);
  EXPECT_DOUBLE_EQ(*root.number("ratio", 0, 1), 0.5);
  EXPECT_TRUE(*root.boolean("enabled"));
  EXPECT_EQ(*root.choice("mode", {"structured_light", "tof"}), "tof");
  const auto fov = root.numbers("fov_deg", 2, 1, 170);
  ASSERT_TRUE(fov.has_value()) << fov.error().message;
  EXPECT_DOUBLE_EQ((*fov)[0], 58.0);
  EXPECT_DOUBLE_EQ((*fov)[1], 45.0);
  EXPECT_TRUE(root.has("width"));
  EXPECT_FALSE(root.has("height"));
}

TEST(ConfigReader, StringArraysAreReadOrRefusedByElement) {
  const ConfigNode root =
      parse("allow = [\"10.0.0.1\", \"10.0.0.0/8\"]\nnone = []\nmixed = [\"a\", 5]\nmany = [\"a\", \"b\", \"c\"]\n");
  const auto allow = root.strings_or_none("allow", 4);
  ASSERT_TRUE(allow) << allow.error().message;
  EXPECT_EQ(*allow, (std::vector<std::string>{"10.0.0.1", "10.0.0.0/8"}));
  EXPECT_TRUE(root.strings_or_none("none", 4)->empty());
  EXPECT_TRUE(root.strings_or_none("absent", 4)->empty());
  const auto mixed = root.strings_or_none("mixed", 4);
  ASSERT_FALSE(mixed);
  EXPECT_NE(mixed.error().message.find("test.toml:3: mixed: expected an array of at most 4 strings, got element"),
            std::string::npos)
      << mixed.error().message;
  const auto many = root.strings_or_none("many", 2);
  ASSERT_FALSE(many);
  EXPECT_NE(many.error().message.find("many: expected an array of at most 2 strings"), std::string::npos) << many.error().message;
}

TEST(ConfigReader, NumberAcceptsAnIntegerLiteral) {
  const ConfigNode root = parse(kFlat);
  const auto v = root.number("width", 0, 1000);  // `width = 640` is an integer in TOML
  ASSERT_TRUE(v.has_value()) << v.error().message;
  EXPECT_DOUBLE_EQ(*v, 640.0);
}

TEST(ConfigReader, FallbacksApplyOnlyWhenTheKeyIsMissing) {
  const ConfigNode root = parse(kFlat);
  EXPECT_EQ(*root.integer_or("height", 480, 1, 16384), 480);
  EXPECT_DOUBLE_EQ(*root.number_or("baseline_m", 0.075, 0, 1), 0.075);
  EXPECT_FALSE(*root.boolean_or("color", false));
  EXPECT_EQ(*root.string_or("label", "x"), "x");
  EXPECT_EQ(*root.choice_or("kind", "a", {"a", "b"}), "a");
  // Present keys are still checked: the fallback does not hide a bad value.
  EXPECT_EQ(*root.integer_or("width", 1, 1, 16384), 640);
  const auto bad = root.integer_or("width", 1, 1, 100);
  ASSERT_FALSE(bad.has_value());
  EXPECT_TRUE(contains(bad.error().message, "test.toml:2: width: expected an integer in [1, 100], got 640"));
  const auto bad_b = root.boolean_or("name", false);
  ASSERT_FALSE(bad_b.has_value());
  EXPECT_TRUE(contains(bad_b.error().message, "test.toml:1: name: expected true or false"));
}

TEST(ConfigReader, MissingFieldNamesTheKeyAndWhatWasExpected) {
  const ConfigNode root = parse(kFlat);
  const auto i = root.integer("height", 1, 16384);
  ASSERT_FALSE(i.has_value());
  EXPECT_TRUE(contains(i.error().message, "test.toml"));
  EXPECT_TRUE(contains(i.error().message, "missing field 'height' (expected an integer in [1, 16384])"));
  const auto s = root.string("label");
  ASSERT_FALSE(s.has_value());
  EXPECT_TRUE(contains(s.error().message, "missing field 'label' (expected a string)"));
  const auto n = root.numbers("position_m", 3, -20, 20);
  ASSERT_FALSE(n.has_value());
  EXPECT_TRUE(contains(n.error().message, "missing field 'position_m'"));
  const auto b = root.boolean("color");
  ASSERT_FALSE(b.has_value());
  EXPECT_TRUE(contains(b.error().message, "missing field 'color' (expected true or false)"));
  const auto t = root.table("working_volume");
  ASSERT_FALSE(t.has_value());
  EXPECT_TRUE(contains(t.error().message, "missing table [working_volume]"));
  const auto ts = root.tables("camera");
  ASSERT_FALSE(ts.has_value());
  EXPECT_TRUE(contains(ts.error().message, "missing [[camera]] entries"));
}

TEST(ConfigReader, WrongTypeNamesFileLineKeyAndTheValueFound) {
  const ConfigNode root = parse(kFlat);
  const auto i = root.integer("name", 1, 16384);  // a string where an integer is expected
  ASSERT_FALSE(i.has_value());
  EXPECT_TRUE(contains(i.error().message, "test.toml:1: name: expected an integer in [1, 16384], got \"arch\""));
  const auto f = root.integer("ratio", 0, 10);  // a float is not an integer
  ASSERT_FALSE(f.has_value());
  EXPECT_TRUE(contains(f.error().message, "test.toml:3: ratio: expected an integer"));
  const auto n = root.number("enabled", 0, 1);
  ASSERT_FALSE(n.has_value());
  EXPECT_TRUE(contains(n.error().message, "test.toml:4: enabled: expected a number in [0, 1], got true"));
  const auto s = root.string("width");
  ASSERT_FALSE(s.has_value());
  EXPECT_TRUE(contains(s.error().message, "test.toml:2: width: expected a string, got 640"));
  const auto b = root.boolean("mode");
  ASSERT_FALSE(b.has_value());
  EXPECT_TRUE(contains(b.error().message, "test.toml:6: mode: expected true or false, got \"tof\""));
  const auto arr = root.numbers("width", 2, 0, 1000);
  ASSERT_FALSE(arr.has_value());
  EXPECT_TRUE(contains(arr.error().message, "test.toml:2: width: expected an array of 2 numbers"));
  const auto t = root.table("name");
  ASSERT_FALSE(t.has_value());
  EXPECT_TRUE(contains(t.error().message, "test.toml:1: name: expected a table, got \"arch\""));
}

TEST(ConfigReader, OutOfRangeValuesAreRejectedAtTheBoundsGiven) {
  const ConfigNode root = parse(kFlat);
  // Bounds are inclusive: 640 is accepted by [640, 640] and rejected by [641, 700] and [1, 639].
  EXPECT_TRUE(root.integer("width", 640, 640).has_value());
  EXPECT_FALSE(root.integer("width", 641, 700).has_value());
  const auto hi = root.integer("width", 1, 639);
  ASSERT_FALSE(hi.has_value());
  EXPECT_TRUE(contains(hi.error().message, "test.toml:2: width: expected an integer in [1, 639], got 640"));
  EXPECT_TRUE(root.number("ratio", 0.5, 0.5).has_value());
  const auto r = root.number("ratio", 0.6, 1.0);
  ASSERT_FALSE(r.has_value());
  EXPECT_TRUE(contains(r.error().message, "test.toml:3: ratio: expected a number in [0.6, 1], got 0.5"));
  // An array element out of range, and an array of the wrong length.
  const auto e = root.numbers("fov_deg", 2, 50, 170);
  ASSERT_FALSE(e.has_value());
  EXPECT_TRUE(contains(e.error().message, "test.toml:5: fov_deg: expected an array of 2 numbers in [50, 170], got element 45"));
  const auto len = root.numbers("fov_deg", 3, 1, 170);
  ASSERT_FALSE(len.has_value());
  EXPECT_TRUE(contains(len.error().message, "test.toml:5: fov_deg: expected an array of 3 numbers"));
  // A choice outside the allowed set lists the choices.
  const auto c = root.choice("mode", {"structured_light", "lidar"});
  ASSERT_FALSE(c.has_value());
  EXPECT_TRUE(contains(c.error().message, "test.toml:6: mode: expected one of \"structured_light\", \"lidar\", got \"tof\""));
}

TEST(ConfigReader, NonFiniteNumbersAreRejected) {
  const ConfigNode root = parse("a = nan\nb = inf\nc = [1.0, -inf]\n");
  EXPECT_FALSE(root.number("a", -1e300, 1e300).has_value());
  const auto b = root.number("b", -1e300, 1e300);
  ASSERT_FALSE(b.has_value());
  EXPECT_TRUE(contains(b.error().message, "test.toml:2: b: expected a number"));
  const auto c = root.numbers("c", 2, -1e300, 1e300);
  ASSERT_FALSE(c.has_value());
  EXPECT_TRUE(contains(c.error().message, "test.toml:3: c: "));
}

TEST(ConfigReader, RejectUnknownNamesTheMisspeltKeyAndItsLine) {
  //                      1                2             3               4
  const ConfigNode root = parse("name = \"a\"\n[working_volume]\nmin_m = [0]\nmax_mm = [1]\n");
  EXPECT_TRUE(root.reject_unknown({"name", "working_volume"}).has_value());
  const auto bad_root = root.reject_unknown({"name"});
  ASSERT_FALSE(bad_root.has_value());
  EXPECT_TRUE(contains(bad_root.error().message, "working_volume: unknown field (known fields: name)"));
  const auto wv = root.table("working_volume");
  ASSERT_TRUE(wv.has_value()) << wv.error().message;
  EXPECT_EQ(wv->path(), "working_volume");
  const auto r = wv->reject_unknown({"min_m", "max_m"});
  ASSERT_FALSE(r.has_value());
  EXPECT_TRUE(contains(r.error().message, "test.toml:4: working_volume.max_mm: unknown field (known fields: min_m, max_m)"));
}

TEST(ConfigReader, MissingRootFieldMessageHasNoEmptyPathSegment) {
  const ConfigNode root = parse(kFlat);
  const auto i = root.integer("height", 1, 16384);
  ASSERT_FALSE(i.has_value());
  // A table's missing key is reported as "FILE:LINE: <table path>: missing field ..."; the root's
  // path is empty, so the message should read "test.toml:1: missing field ..." (or name the key).
  EXPECT_EQ(i.error().message.find(": : "), std::string::npos);
}

TEST(ConfigReader, SyntaxErrorNamesSourceAndLine) {
  // Line 3 has a key with no value.
  const auto r = ConfigNode::parse_string("a = 1\nb = 2\nc = \nd = 4\n", "broken.toml");
  ASSERT_FALSE(r.has_value());
  EXPECT_TRUE(contains(r.error().message, "broken.toml:3:")) << r.error().message;
  // An unterminated string on line 2.
  const auto s = ConfigNode::parse_string("a = 1\nb = \"open\n", "open.toml");
  ASSERT_FALSE(s.has_value());
  EXPECT_TRUE(contains(s.error().message, "open.toml:2:")) << s.error().message;
  // A key defined twice (line 2) is a TOML error too, not a silent override.
  const auto d = ConfigNode::parse_string("a = 1\na = 2\n", "dup.toml");
  ASSERT_FALSE(d.has_value());
  EXPECT_TRUE(contains(d.error().message, "dup.toml:2:")) << d.error().message;
}

// Line numbers of the [[camera]] document, counted by hand.
const std::string kCameras =
    "name = \"arch\"\n"         // 1
    "\n"                        // 2
    "[[camera]]\n"              // 3
    "name = \"left\"\n"         // 4
    "width = 640\n"             // 5
    "\n"                        // 6
    "[[camera]]\n"              // 7
    "name = \"right\"\n"        // 8
    "height = 480\n"            // 9
    "width = \"640px\"\n"       // 10
    "technology = \"laser\"\n"  // 11
    "colour = true\n";          // 12

TEST(ConfigReader, ArrayOfTablesMessagesCarryTheElementPathAndTheKeyLine) {
  const ConfigNode root = parse(kCameras, "etc/arch.toml");
  const auto cams = root.tables("camera");
  ASSERT_TRUE(cams.has_value()) << cams.error().message;
  ASSERT_EQ(cams->size(), 2u);
  EXPECT_EQ((*cams)[0].path(), "camera[0]");
  EXPECT_EQ((*cams)[1].path(), "camera[1]");
  EXPECT_EQ(*(*cams)[0].integer("width", 1, 16384), 640);

  // The header's own example: etc/arch.toml:12: camera[1].width: expected an integer ..., got "640px"
  const auto w = (*cams)[1].integer("width", 1, 16384);
  ASSERT_FALSE(w.has_value());
  EXPECT_EQ(w.error().message, "etc/arch.toml:10: camera[1].width: expected an integer in [1, 16384], got \"640px\"");

  const auto t = (*cams)[1].choice("technology", {"structured_light", "tof"});
  ASSERT_FALSE(t.has_value());
  EXPECT_TRUE(contains(t.error().message, "etc/arch.toml:11: camera[1].technology: expected one of"));

  const auto u = (*cams)[1].reject_unknown({"name", "width", "height", "technology", "color"});
  ASSERT_FALSE(u.has_value());
  EXPECT_TRUE(contains(u.error().message, "etc/arch.toml:12: camera[1].colour: unknown field"));

  // A key missing from the first element names that element and the line of its [[camera]] header.
  const auto h = (*cams)[0].integer("height", 1, 16384);
  ASSERT_FALSE(h.has_value());
  EXPECT_EQ(h.error().message, "etc/arch.toml:3: camera[0]: missing field 'height' (expected an integer in [1, 16384])");
  // where() points at the key's own line.
  EXPECT_EQ((*cams)[1].where("height"), "etc/arch.toml:9: camera[1].height: ");
  EXPECT_EQ((*cams)[0].where("name"), "etc/arch.toml:4: camera[0].name: ");
}

TEST(ConfigReader, TablesRejectsAPlainValueAndNonTableElements) {
  const ConfigNode root = parse("camera = 3\nlist = [1, 2]\n");
  const auto a = root.tables("camera");
  ASSERT_FALSE(a.has_value());
  EXPECT_TRUE(contains(a.error().message, "test.toml:1: camera: expected an array of tables ([[camera]]), got 3"));
  const auto b = root.tables("list");
  ASSERT_FALSE(b.has_value());
  EXPECT_TRUE(contains(b.error().message, "test.toml:2: list: element 0 is not a table"));
  EXPECT_FALSE(root.optional_table("camera").has_value());  // present but not a table
  EXPECT_FALSE(root.optional_table("nothing").has_value());
}

TEST(ConfigReader, NestedTablePathsAreDotted) {
  //                             1            2         3
  const ConfigNode root = parse("[sim]\n[sim.noise]\nsigma = \"big\"\n");
  const auto sim = root.table("sim");
  ASSERT_TRUE(sim.has_value());
  const auto noise = sim->table("noise");
  ASSERT_TRUE(noise.has_value());
  EXPECT_EQ(noise->path(), "sim.noise");
  const auto s = noise->number("sigma", 0, 1);
  ASSERT_FALSE(s.has_value());
  EXPECT_EQ(s.error().message, "test.toml:3: sim.noise.sigma: expected a number in [0, 1], got \"big\"");
}

TEST(ConfigReader, ParseFileUsesThePathInMessages) {
  const TempFile f(kCameras);
  const auto root = ConfigNode::parse_file(f.path());
  ASSERT_TRUE(root.has_value()) << root.error().message;
  const auto cams = root->tables("camera");
  ASSERT_TRUE(cams.has_value());
  const auto w = (*cams)[1].integer("width", 1, 16384);
  ASSERT_FALSE(w.has_value());
  EXPECT_TRUE(contains(w.error().message, f.path().string() + ":10: camera[1].width: expected an integer"));
}

TEST(ConfigReader, ParseFileReportsSyntaxErrorLineAndMissingFile) {
  const TempFile f("a = 1\n\n[t]\nb = = 2\n");  // line 4
  const auto r = ConfigNode::parse_file(f.path());
  ASSERT_FALSE(r.has_value());
  EXPECT_TRUE(contains(r.error().message, f.path().string() + ":4:")) << r.error().message;

  const fs::path missing = fs::temp_directory_path() / "palvol-test_config_reader-does-not-exist.toml";
  const auto m = ConfigNode::parse_file(missing);
  ASSERT_FALSE(m.has_value());
  EXPECT_TRUE(contains(m.error().message, missing.string()));
}

}  // namespace
}  // namespace palvol

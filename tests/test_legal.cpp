// Legal for trade (daemon/palvold/legal.hpp, docs/legal-for-trade.md): L, W, H rounded half up to
// the scale interval d (hand values), each reason a result is not legal triggered by a case of its
// own, the [legal] section's refusals naming their field, and the software checksum against
// Python's zlib.crc32 of the same file.
#include "legal.hpp"

#include "palvol/platform/config_reader.hpp"
#include "palvol/platform/files.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <regex>
#include <string>

using namespace palvol;
using namespace palvol::daemon;

namespace {

// d = 5 mm, 200-2000 x 200-1500 x 50-1800 mm, calibration 0x1a2b3c4d sealed.
LegalSettings settings() {
  LegalSettings s;
  s.enabled = true;
  s.scale_interval_mm = 5;
  s.min_mm[0] = 200, s.min_mm[1] = 200, s.min_mm[2] = 50;
  s.max_mm[0] = 2000, s.max_mm[1] = 1500, s.max_mm[2] = 1800;
  s.sealed = true;
  s.calibration_id = 0x1a2b3c4d;
  return s;
}

// A valid height-map result of 1202 x 803 x 450 mm.
Measurement measurement() {
  Measurement m;
  MethodResult& r = m.methods[static_cast<std::size_t>(VolumeMethod::HeightMap)];
  r.computed = true;
  r.dims.length_m = 1.202f;
  r.dims.width_m = 0.803f;
  r.dims.height_m = 0.450f;
  m.best = VolumeMethod::HeightMap;
  return m;
}

constexpr std::uint32_t kSealed = 0x1a2b3c4d;

Box3 paper_volume() { return PipelineConfig{}.working_volume; }  // 1.9 x 1.5 x 2.0 m

Result<LegalSettings> read(const std::string& legal_section) {
  PALVOL_TRY(root, ConfigNode::parse_string(legal_section, "legal.toml"));
  PALVOL_TRY(s, read_legal(root));
  PALVOL_CHECK(check_legal_fits(s, paper_volume(), "legal.toml"));
  return s;
}

void expect_refused(const std::string& text, const std::string& pattern) {
  auto r = read(text);
  ASSERT_FALSE(r) << "accepted: " << text;
  EXPECT_TRUE(std::regex_search(r.error().message, std::regex(pattern))) << r.error().message << "\n  expected " << pattern;
}

constexpr const char* kGood =
    "[legal]\nscale_interval_mm = 5\nmin_length_mm = 200\nmin_width_mm = 200\nmin_height_mm = 50\n"
    "max_length_mm = 1800\nmax_width_mm = 1200\nmax_height_mm = 1800\n";

std::string with(const std::string& key, const std::string& value) {
  std::string t = kGood;
  const auto at = t.find(key + " = ");
  if (at == std::string::npos) return t + key + " = " + value + "\n";
  const auto end = t.find('\n', at);
  return t.replace(at, end - at, key + " = " + value);
}

}  // namespace

TEST(Legal, RoundsHalfUpToTheScaleInterval) {
  EXPECT_EQ(round_to_interval(1202.0, 5), 1200.0);
  EXPECT_EQ(round_to_interval(1203.0, 5), 1205.0);
  EXPECT_EQ(round_to_interval(1202.5, 5), 1205.0);
  EXPECT_EQ(round_to_interval(1202.49, 5), 1200.0);
  EXPECT_EQ(round_to_interval(1201.0, 2), 1202.0);
  EXPECT_EQ(round_to_interval(1200.9, 2), 1200.0);
  EXPECT_EQ(round_to_interval(1249.0, 50), 1250.0);
  EXPECT_EQ(round_to_interval(1224.9, 50), 1200.0);
  EXPECT_EQ(round_to_interval(803.4, 1), 803.0);
  // Through the verdict, from metres in floats: 1.2025 m is 1202.49998 mm as a float, and rounds
  // as the decimal value it stands for.
  Measurement m = measurement();
  m.methods[2].dims.length_m = 1.2025f;
  m.methods[2].dims.width_m = 0.8024f;
  m.methods[2].dims.height_m = 0.4475f;
  const LegalVerdict v = legal_for_trade(m, VolumeMethod::HeightMap, settings(), kSealed);
  EXPECT_EQ(v.rounded_mm[0], 1205);
  EXPECT_EQ(v.rounded_mm[1], 800);
  EXPECT_EQ(v.rounded_mm[2], 450);
}

TEST(Legal, LegalWhenEveryConditionHolds) {
  const LegalVerdict v = legal_for_trade(measurement(), VolumeMethod::HeightMap, settings(), kSealed);
  EXPECT_TRUE(v.legal);
  EXPECT_EQ(v.why_not, 0);
  EXPECT_EQ(v.rounded_mm[0], 1200);
  EXPECT_EQ(v.rounded_mm[1], 805);
  EXPECT_EQ(v.rounded_mm[2], 450);
  // Without a sealed calibration any calibration will do.
  LegalSettings s = settings();
  s.sealed = false;
  EXPECT_TRUE(legal_for_trade(measurement(), VolumeMethod::HeightMap, s, 0x12345678).legal);
}

// Each condition broken alone sets its bit, and only its bit (the drift also invalidates).
TEST(Legal, EachReasonHasItsBit) {
  struct Case {
    const char* what;
    std::uint16_t expect;
    void (*spoil)(Measurement&, LegalSettings&, std::uint32_t&, VolumeMethod&);
  };
  const Case cases[] = {
      {"disabled", kLegalDisabled, [](Measurement&, LegalSettings& s, std::uint32_t&, VolumeMethod&) { s = LegalSettings{}; }},
      {"invalid", kLegalInvalid,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.reasons = kLoadOutOfView; }},
      {"not computed", kLegalInvalid,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.methods[2].computed = false; }},
      {"deck assumed", kLegalWarning,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.reasons = kDeckAssumed; }},
      {"unseen", kLegalWarning,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.reasons = kFootprintPartlyUnseen; }},
      {"ambiguous", kLegalWarning,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.reasons = kAmbiguousLoad; }},
      {"too short", kLegalBelowMin,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.methods[2].dims.length_m = 0.19f; }},
      {"too low", kLegalBelowMin,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.methods[2].dims.height_m = 0.04f; }},
      {"too wide", kLegalAboveMax,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.methods[2].dims.width_m = 1.51f; }},
      {"too tall", kLegalAboveMax,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.methods[2].dims.height_m = 1.81f; }},
      {"other calibration", kLegalCalibration,
       [](Measurement&, LegalSettings&, std::uint32_t& id, VolumeMethod&) { id = 0x1a2b3c4e; }},
      {"drift", kLegalDrift | kLegalInvalid,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod&) { m.reasons = kCalibrationDrift; }},
      {"planes", kLegalMethod,
       [](Measurement& m, LegalSettings&, std::uint32_t&, VolumeMethod& method) {
         m.methods[1] = m.methods[2];
         method = VolumeMethod::Planes;
       }},
  };
  for (const Case& c : cases) {
    Measurement m = measurement();
    LegalSettings s = settings();
    std::uint32_t id = kSealed;
    VolumeMethod method = VolumeMethod::HeightMap;
    c.spoil(m, s, id, method);
    const LegalVerdict v = legal_for_trade(m, method, s, id);
    EXPECT_FALSE(v.legal) << c.what;
    EXPECT_EQ(v.why_not, c.expect) << c.what;
  }
  // At the bounds themselves (after rounding) it is legal: 1997.6 mm rounds to 2000, the maximum.
  Measurement m = measurement();
  m.methods[2].dims.length_m = 1.9976f;
  m.methods[2].dims.height_m = 0.0476f;  // 47.6 -> 50, the minimum
  EXPECT_TRUE(legal_for_trade(m, VolumeMethod::HeightMap, settings(), kSealed).legal);
}

TEST(Legal, ReadsTheSection) {
  auto none = read("");
  ASSERT_TRUE(none) << none.error().message;
  EXPECT_FALSE(none->enabled);
  EXPECT_EQ(legal_for_trade(measurement(), VolumeMethod::HeightMap, *none, kSealed).why_not, kLegalDisabled);
  auto s = read(with("calibration_id", "\"0x1A2B3C4D\""));
  ASSERT_TRUE(s) << s.error().message;
  EXPECT_TRUE(s->enabled);
  EXPECT_EQ(s->scale_interval_mm, 5);
  EXPECT_EQ(s->min_mm[2], 50);
  EXPECT_EQ(s->max_mm[1], 1200);
  EXPECT_TRUE(s->sealed);
  EXPECT_EQ(s->calibration_id, 0x1a2b3c4du);
  auto bare = read(with("calibration_id", "\"00ff\""));
  ASSERT_TRUE(bare) << bare.error().message;
  EXPECT_EQ(bare->calibration_id, 0xffu);
  for (const char* d : {"1", "2", "10", "20", "50", "100", "500"}) EXPECT_TRUE(read(with("scale_interval_mm", d))) << d;
}

TEST(Legal, RefusesEachBadField) {
  for (const char* d : {"3", "4", "15", "25", "0", "-5"})
    expect_refused(with("scale_interval_mm", d), "legal\\.scale_interval_mm: expected");
  expect_refused(with("scale_interval_mm", "3"), "1, 2 or 5 times a power of ten.*got 3");
  expect_refused(with("min_length_mm", "1800"), "legal\\.min_length_mm: expected less than max_length_mm \\(1800\\), got 1800");
  expect_refused(with("min_width_mm", "1300"), "legal\\.min_width_mm: expected less than max_width_mm");
  expect_refused(with("min_height_mm", "1900"), "legal\\.min_height_mm: expected less than max_height_mm");
  // The paper arch's working volume: 1900 x 1500 x 2000 mm.
  expect_refused(with("max_length_mm", "1901"), "legal\\.max_length_mm: expected at most 1900 mm.*got 1901");
  expect_refused(with("max_width_mm", "1501"), "legal\\.max_width_mm: expected at most 1500 mm");
  expect_refused(with("max_height_mm", "2001"), "legal\\.max_height_mm: expected at most 2000 mm");
  expect_refused(with("min_height_mm", "-1"), "legal\\.min_height_mm");
  for (const char* id : {"\"0x\"", "\"1g\"", "\"0x123456789\"", "\"-1\"", "\"\""})
    expect_refused(with("calibration_id", id), "legal\\.calibration_id: expected a 32-bit hexadecimal id");
  expect_refused(with("calibration_id", "12"), "legal\\.calibration_id");  // a number, not a string
  expect_refused(with("scale", "5"), "legal\\.scale");                     // unknown key
  std::string missing = kGood;
  missing.erase(missing.find("max_height_mm"));
  expect_refused(missing, "legal: missing field 'max_height_mm'");
}

// The CRC-32 of this test's own executable, as the daemon's would be of its own, against Python's
// zlib.crc32 of the same file.
TEST(Legal, SoftwareChecksumIsTheExecutablesCrc32) {
  auto crc = init_software_checksum();
  ASSERT_TRUE(crc) << crc.error().message;
  EXPECT_EQ(software_checksum(), *crc);
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe");
  const std::string cmd =
      "/usr/bin/python3 -c 'import sys, zlib; print(zlib.crc32(open(sys.argv[1], \"rb\").read()))' " + self.string();
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  unsigned long expected = 0;
  ASSERT_EQ(std::fscanf(p, "%lu", &expected), 1);
  ASSERT_EQ(::pclose(p), 0);
  EXPECT_EQ(*crc, static_cast<std::uint32_t>(expected));
  EXPECT_NE(*crc, 0u);
  auto missing = file_crc32("/nonexistent/palvold");
  ASSERT_FALSE(missing);
  EXPECT_NE(missing.error().message.find("/nonexistent/palvold: cannot open"), std::string::npos) << missing.error().message;
}

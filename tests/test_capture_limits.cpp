// Absurd sizes in a capture are refused before anything big is allocated: a PNG header that
// declares 2^31 pixels, or more rows than its file can hold, and a manifest that lists a million
// cameras (or more than its 16 MiB can hold). The PNGs are written byte by byte here (no codec), so this runs in every build.
#include "palvol/hal/capture.hpp"
#include "palvol/hal/png.hpp"
#include "palvol/platform/crc32.hpp"

#include "test_support.hpp"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstdint>
#include <fstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using palvol::testing::TempDir;

// The process's peak resident size, MiB: a refusal that allocated (and zeroed) gigabytes first
// would show here.
long peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024;
}

void put_be32(std::string& s, std::uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) s.push_back(static_cast<char>((v >> shift) & 0xFF));
}

std::string chunk(const std::string& type, const std::string& data) {
  std::string c;
  put_be32(c, static_cast<std::uint32_t>(data.size()));
  const std::string body = type + data;
  c += body;
  put_be32(c, palvol::crc32(std::as_bytes(std::span(body.data(), body.size()))));
  return c;
}

// A 16-bit grey PNG header of `w` x `h` and an IDAT of a few zero bytes (a zlib stream of 8 zeros).
std::string png_header_only(std::uint32_t w, std::uint32_t h) {
  std::string ihdr;
  put_be32(ihdr, w);
  put_be32(ihdr, h);
  ihdr += std::string("\x10\x00\x00\x00\x00", 5);  // 16 bits, grey, deflate, no filter variant, no interlace
  static const std::string kZeros("\x78\x9c\x63\x60\x80\x00\x00\x00\x08\x00\x01", 11);
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", kZeros) + chunk("IEND", "");
}

void save(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

TEST(PngLimits, HeaderOf2To31PixelsIsRefusedBeforeAllocating) {
  TempDir tmp;
  const fs::path p = tmp.path() / "huge.png";
  save(p, png_header_only(131072, 16384));  // 2^31 pixels, 4 GiB of 16-bit samples
  const long before = peak_rss_mib();
  const auto r = palvol::png::read(p);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("131072x16384 is outside 1x1 to 16384x16384"), std::string::npos) << r.error().message;
  EXPECT_LT(peak_rss_mib() - before, 64);
}

TEST(PngLimits, HeaderDeclaringMoreRowsThanTheFileHoldsIsRefusedBeforeAllocating) {
  TempDir tmp;
  const fs::path p = tmp.path() / "forged.png";
  save(p, png_header_only(16384, 16384));  // within the side limits: 512 MiB of rows in 90 bytes
  const long before = peak_rss_mib();
  const auto r = palvol::png::read(p);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("cannot be held by a file of"), std::string::npos) << r.error().message;
  EXPECT_LT(peak_rss_mib() - before, 64);
}

TEST(PngLimits, TruncatedSmallImageIsStillACorruptFile) {
  TempDir tmp;
  const fs::path p = tmp.path() / "short.png";
  save(p, png_header_only(64, 48));  // holds 8 of its 6192 bytes of rows
  const auto r = palvol::png::read(p);
  ASSERT_FALSE(r.has_value());
  EXPECT_FALSE(r.error().message.empty());
}

// A camera entry of the capture format, `name`'s depth image being d.png.
std::string camera(const std::string& name) {
  return R"({"name": ")" + name +
         R"(", "technology": "tof", "width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1, "cy": 1, "depth": "d.png",)"
         R"( "camera_to_world": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]})";
}

std::string manifest(const std::string& cameras) {
  return R"({"format": "palvol-capture/1", "timestamp_ns": 0, "cameras": [)" + cameras + "]}";
}

TEST(CaptureLimits, MillionCamerasAreRefusedBeforeTheDocumentIsBuilt) {
  TempDir tmp;
  std::string cams;
  for (int i = 0; i < 1'000'000; ++i) cams += i == 0 ? "{}" : ",{}";
  save(tmp.path() / "capture.json", manifest(cams));
  const long before = peak_rss_mib();
  const auto r = palvol::read_capture(tmp.path());
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("capture.json: cameras[99996]: more than 100000 values"), std::string::npos)
      << r.error().message;
  EXPECT_LT(peak_rss_mib() - before, 64);
}

TEST(CaptureLimits, HundredThousandFullCamerasAreRefusedByTheManifestSize) {
  TempDir tmp;
  {
    std::ofstream f(tmp.path() / "capture.json", std::ios::binary);
    f << R"({"format": "palvol-capture/1", "timestamp_ns": 0, "cameras": [)";
    for (int i = 0; i < 100'000; ++i) f << (i == 0 ? "" : ",") << camera("c" + std::to_string(i));
    f << "]}";
  }
  const long before = peak_rss_mib();
  const auto r = palvol::read_capture(tmp.path());
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("is too large for a manifest"), std::string::npos) << r.error().message;
  EXPECT_LT(peak_rss_mib() - before, 64);
}

TEST(CaptureLimits, SixtyFiveCamerasAreRefusedAndSixtyFourRead) {
  TempDir tmp;
  std::string depth(4 * 3 * 2, '\0');  // a 4x3 16-bit image, through the codec's writer
  std::vector<unsigned char> encoded;
  ASSERT_TRUE(palvol::png::encode({4, 3, 1, 16, std::vector<std::uint8_t>(depth.begin(), depth.end()), {}}, encoded).has_value());
  save(tmp.path() / "d.png", std::string(encoded.begin(), encoded.end()));
  std::string cams;
  for (int i = 0; i < 64; ++i) cams += (i == 0 ? "" : ",") + camera("c" + std::to_string(i));
  save(tmp.path() / "capture.json", manifest(cams));
  const auto ok = palvol::read_capture(tmp.path());
  ASSERT_TRUE(ok.has_value()) << ok.error().message;
  EXPECT_EQ(ok->cameras.size(), 64u);

  save(tmp.path() / "capture.json", manifest(cams + "," + camera("c64")));
  const auto r = palvol::read_capture(tmp.path());
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("cameras: expected at most 64 cameras, got 65"), std::string::npos) << r.error().message;
}

}  // namespace

// libpng reports errors by longjmp: every function that calls setjmp holds only trivially
// destructible locals, and the Image being filled lives in the caller, so no destructor is
// skipped when libpng jumps out.
#include "palvol/hal/png.hpp"

#include <png.h>
#include <sys/stat.h>

#include <algorithm>
#include <bit>
#include <csetjmp>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <string_view>

namespace palvol::png {

namespace {

// PNG stores 16-bit samples big-endian; Image holds them in native order.
constexpr bool kSwap16 = std::endian::native == std::endian::little;

// A tEXt key libpng writes: 1 to 79 Latin-1 printable characters, no leading, trailing or
// double space.
bool valid_key(std::string_view key) {
  if (key.empty() || key.size() > 79 || key.front() == ' ' || key.back() == ' ' || key.find("  ") != std::string_view::npos)
    return false;
  return std::all_of(key.begin(), key.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return (u >= 32 && u <= 126) || u >= 161;
  });
}

struct ReadTarget {
  Image image;
  char error[256] = {};
};

void on_error(png_structp png, png_const_charp msg) {
  auto* err = static_cast<char*>(png_get_error_ptr(png));
  std::snprintf(err, 256, "%s", msg);
  png_longjmp(png, 1);
}
void on_warning(png_structp, png_const_charp) {}

// Deflate expands at most 1032-fold, so a file of n bytes holds at most about 1032 n bytes of
// rows (and their filter bytes); a header that declares more is refused before the pixels are
// allocated (a truncated or forged file cannot make us allocate gigabytes).
constexpr std::uint64_t kMaxInflation = 1032;
constexpr std::uint64_t kInflationSlack = 64 * 1024;

// Returns false with target.error set; the pixels are allocated through target once the size is
// known and the file is large enough to hold them.
bool decode(std::FILE* file, std::uint64_t file_bytes, ReadTarget& target, png_bytep* rows_scratch, int max_side) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, target.error, on_error, on_warning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  png_bytep* rows = rows_scratch;
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
    return false;
  }
  png_init_io(png, file);
  png_read_info(png, info);
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  const int colour = png_get_color_type(png, info);
  int bits = png_get_bit_depth(png, info);
  if (w == 0 || h == 0 || w > static_cast<png_uint_32>(max_side) || h > static_cast<png_uint_32>(max_side)) {
    std::snprintf(target.error, sizeof target.error, "image of %ux%u is outside 1x1 to %dx%d", static_cast<unsigned>(w),
                  static_cast<unsigned>(h), max_side, max_side);
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  // Rows as stored (before expansion), each with its filter byte.
  const std::uint64_t stored = static_cast<std::uint64_t>(h) * (static_cast<std::uint64_t>(png_get_rowbytes(png, info)) + 1);
  if (stored > kMaxInflation * file_bytes + kInflationSlack) {
    std::snprintf(target.error, sizeof target.error,
                  "image of %ux%u cannot be held by a file of %llu bytes (corrupt or truncated)", static_cast<unsigned>(w),
                  static_cast<unsigned>(h), static_cast<unsigned long long>(file_bytes));
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  if (colour == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (colour == PNG_COLOR_TYPE_GRAY && bits < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  if (bits == 16 && kSwap16) png_set_swap(png);
  png_textp text = nullptr;
  int text_count = 0;
  png_get_text(png, info, &text, &text_count);
  for (int i = 0; i < text_count; ++i)
    if (valid_key(text[i].key)) target.image.text.emplace_back(text[i].key, text[i].text);
  png_read_update_info(png, info);
  bits = png_get_bit_depth(png, info);
  const int channels = png_get_channels(png, info);
  Image& image = target.image;
  image.width = static_cast<int>(w);
  image.height = static_cast<int>(h);
  image.channels = channels;
  image.depth = bits == 16 ? 16 : 8;
  image.data.resize(image.row_bytes() * h);
  for (png_uint_32 y = 0; y < h; ++y) rows[y] = image.data.data() + image.row_bytes() * y;
  png_read_image(png, rows);
  const int before = text_count;
  png_read_end(png, info);  // text after the pixels lands in info too, after the earlier chunks
  png_get_text(png, info, &text, &text_count);
  for (int i = before; i < text_count; ++i)
    if (valid_key(text[i].key)) target.image.text.emplace_back(text[i].key, text[i].text);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

struct WriteTarget {
  std::vector<unsigned char>* out;
  char error[256] = {};
};

void on_write(png_structp png, png_bytep data, png_size_t n) {
  auto* t = static_cast<WriteTarget*>(png_get_io_ptr(png));
  t->out->insert(t->out->end(), data, data + n);
}
void on_flush(png_structp) {}

bool encode_rows(const Image& image, WriteTarget& target, png_bytep* rows, png_textp text) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, target.error, on_error, on_warning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, info ? &info : nullptr);
    return false;
  }
  static constexpr int kColour[5] = {0, PNG_COLOR_TYPE_GRAY, PNG_COLOR_TYPE_GRAY_ALPHA, PNG_COLOR_TYPE_RGB,
                                     PNG_COLOR_TYPE_RGB_ALPHA};
  const int bits = image.depth;
  png_set_write_fn(png, &target, on_write, on_flush);
  // Fast compression: captures are written per pass and re-read by tools; size matters less.
  png_set_compression_level(png, 1);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), bits,
               kColour[image.channels], PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  if (!image.text.empty()) png_set_text(png, info, text, static_cast<int>(image.text.size()));
  png_write_info(png, info);
  if (bits == 16 && kSwap16) png_set_swap(png);
  // libpng takes non-const rows but only reads them when writing.
  for (int y = 0; y < image.height; ++y)
    rows[y] = const_cast<png_bytep>(image.data.data() + image.row_bytes() * static_cast<std::size_t>(y));
  png_write_image(png, rows);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

// Width and height at most this (the capture format's limit): at most 2^28 pixels.
constexpr int kMaxSide = 16384;

}  // namespace

Result<Image> read(const std::filesystem::path& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return fail(path.string() + ": cannot open");
  struct stat st {};
  const std::uint64_t file_bytes = ::fstat(::fileno(f), &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : 0;
  ReadTarget target;
  std::vector<png_bytep> rows(kMaxSide);
  const bool ok = decode(f, file_bytes, target, rows.data(), kMaxSide);
  std::fclose(f);
  if (!ok) return fail(std::string(target.error[0] ? target.error : "corrupt or truncated"));
  return std::move(target.image);
}

Result<> encode(const Image& image, std::vector<unsigned char>& out) {
  if (image.width <= 0 || image.height <= 0 || (image.depth != 8 && image.depth != 16) || image.channels < 1 ||
      image.channels > 4 || image.width > kMaxSide || image.height > kMaxSide)
    return fail("PNG encoding: expected an 8- or 16-bit image of 1 to 4 channels, at most 16384x16384");
  const std::size_t expected = image.row_bytes() * static_cast<std::size_t>(image.height);
  if (image.data.size() != expected)
    return fail("PNG encoding: a " + std::to_string(image.width) + "x" + std::to_string(image.height) + " " +
                std::to_string(image.depth) + "-bit image of " + std::to_string(image.channels) + " channels needs " +
                std::to_string(expected) + " bytes, got " + std::to_string(image.data.size()));
  std::vector<png_text> text(image.text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto& [key, value] = image.text[i];
    if (!valid_key(key))
      return fail(
          "PNG encoding: a tEXt key must be 1 to 79 printable Latin-1 characters without leading, trailing or "
          "double spaces, got \"" +
          key + "\"");
    text[i].compression = PNG_TEXT_COMPRESSION_NONE;
    text[i].key = const_cast<png_charp>(key.c_str());  // libpng only reads them
    text[i].text = const_cast<png_charp>(value.c_str());
    text[i].text_length = value.size();
  }
  out.clear();
  WriteTarget target{&out};
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.height));
  if (!encode_rows(image, target, rows.data(), text.data())) return fail(std::string("PNG encoding failed: ") + target.error);
  return {};
}

Result<> write(const std::filesystem::path& path, const Image& image) {
  std::vector<unsigned char> buf;
  if (auto r = encode(image, buf); !r) return fail(path.string() + ": " + r.error().message);
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  if (!file.flush()) return fail(path.string() + ": cannot write");
  return {};
}

}  // namespace palvol::png

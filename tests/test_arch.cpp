// The arch as the HAL reads it (docs/arch-format.md): the shipped paper arch file and the built-in
// paper_arch() describe the same arch, and a file with a mistake is refused naming the field.
#include "palvol/hal/arch.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace palvol {
namespace {

const std::filesystem::path kSource = PALVOL_SOURCE_DIR;

TEST(Arch, ThePaperArchFileIsTheBuiltInPaperArch) {
  auto file = load_arch(kSource / "etc/arch/paper.toml");
  ASSERT_TRUE(file) << file.error().message;
  const Arch built = paper_arch();
  EXPECT_EQ(file->name, built.name);
  ASSERT_EQ(file->cameras.size(), built.cameras.size());
  for (std::size_t i = 0; i < built.cameras.size(); ++i) {
    const ArchCamera& f = file->cameras[i];
    const ArchCamera& b = built.cameras[i];
    SCOPED_TRACE(b.model.name);
    EXPECT_EQ(f.model.name, b.model.name);
    EXPECT_EQ(f.model.technology, b.model.technology);
    EXPECT_EQ(f.model.has_color, b.model.has_color);
    EXPECT_EQ(f.model.has_intensity, b.model.has_intensity);
    EXPECT_EQ(f.model.intrinsics.width, b.model.intrinsics.width);
    EXPECT_EQ(f.model.intrinsics.height, b.model.intrinsics.height);
    EXPECT_NEAR(f.model.intrinsics.fx, b.model.intrinsics.fx, 1e-9);
    EXPECT_NEAR(f.model.intrinsics.fy, b.model.intrinsics.fy, 1e-9);
    EXPECT_NEAR(f.model.intrinsics.cx, b.model.intrinsics.cx, 1e-9);
    EXPECT_NEAR(f.model.intrinsics.cy, b.model.intrinsics.cy, 1e-9);
    EXPECT_TRUE(f.model.camera_to_world.matrix().isApprox(b.model.camera_to_world.matrix(), 1e-12));
    EXPECT_DOUBLE_EQ(f.min_range_m, b.min_range_m);
    EXPECT_DOUBLE_EQ(f.max_range_m, b.max_range_m);
    EXPECT_DOUBLE_EQ(f.baseline_m, b.baseline_m);
  }
  EXPECT_TRUE(file->working_volume.min.isApprox(built.working_volume.min));
  EXPECT_TRUE(file->working_volume.max.isApprox(built.working_volume.max));
}

TEST(Arch, AFileWithAMistakeIsRefusedNamingItsLineAndField) {
  const auto dir = std::filesystem::temp_directory_path() / "palvol-test-arch";
  std::filesystem::create_directories(dir);
  std::ifstream in(kSource / "etc/arch/paper.toml");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto at = text.find("width = 640");
  ASSERT_NE(at, std::string::npos);
  text.replace(at, 11, "width = 4");
  std::ofstream(dir / "bad.toml") << text;
  auto a = load_arch(dir / "bad.toml");
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("bad.toml:"), std::string::npos) << a.error().message;
  EXPECT_NE(a.error().message.find("camera[0].width: expected an integer in [8, 16384]"), std::string::npos) << a.error().message;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace palvol

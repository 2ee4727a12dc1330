// The reports' cv::Mat -> png::Image adapter (palvol/report/png_mat.hpp): what it writes,
// read back by OpenCV's own codec, is the Mat it was given (BGR stays BGR through the RGB file).
#include "palvol/report/png_mat.hpp"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include "test_support.hpp"

#include <string>

namespace palvol {
namespace {

using palvol::testing::TempDir;

::testing::AssertionResult same_mat(const cv::Mat& a, const cv::Mat& b) {
  if (a.type() != b.type() || a.size() != b.size())
    return ::testing::AssertionFailure() << "type/size " << cv::typeToString(a.type()) << " " << a.size() << " vs "
                                         << cv::typeToString(b.type()) << " " << b.size();
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  if (cv::countNonZero(diff.reshape(1)) != 0) return ::testing::AssertionFailure() << "pixels differ";
  return ::testing::AssertionSuccess();
}

cv::Mat pattern(int type) {
  cv::Mat m(5, 7, type);
  cv::randu(m, cv::Scalar::all(0), cv::Scalar::all(CV_MAT_DEPTH(type) == CV_16U ? 65536 : 256));
  return m;
}

TEST(PngMatAdapter, RoundTripsThroughOpenCvsReader) {
  TempDir tmp;
  for (const int type : {CV_8UC1, CV_8UC3, CV_8UC4, CV_16UC1, CV_16UC3}) {
    const cv::Mat m = pattern(type);
    const auto file = tmp.path() / ("m" + std::to_string(type) + ".png");
    ASSERT_TRUE(report::write_png(file, m).has_value()) << cv::typeToString(type);
    EXPECT_TRUE(same_mat(cv::imread(file.string(), cv::IMREAD_UNCHANGED), m)) << cv::typeToString(type);
  }
}

TEST(PngMatAdapter, PaddedRowsOfARoiArePacked) {
  TempDir tmp;
  const cv::Mat big = pattern(CV_8UC3);
  const cv::Mat roi = big(cv::Rect(1, 1, 4, 3));  // step > cols * 3
  ASSERT_TRUE(report::write_png(tmp.path() / "roi.png", roi).has_value());
  EXPECT_TRUE(same_mat(cv::imread((tmp.path() / "roi.png").string(), cv::IMREAD_UNCHANGED), roi));
}

TEST(PngMatAdapter, RejectsFloatImagesNamingTheType) {
  const auto r = report::to_png_image(cv::Mat(2, 2, CV_32FC1, cv::Scalar(1.0)));
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("CV_32FC1"), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace palvol

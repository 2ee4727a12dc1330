// OpenNI2 backend on a machine with no Xtion attached (as on CI): the real library is loaded and
// asked, start() fails with a message that names the camera and carries OpenNI's own reason, no
// crash, and the device list is empty. (The frame path needs a device; docs/hardware.md.)
#include "palvol/hal/openni2/openni2_camera.hpp"

#include <OpenNI.h>
#include <gtest/gtest.h>

namespace palvol::openni2 {
namespace {

OpenNi2Settings xtion(const char* name, bool color) {
  OpenNi2Settings s;
  s.model.name = name;
  s.model.intrinsics = {640, 480, 570.3, 570.3, 319.5, 239.5};
  s.model.has_color = color;
  return s;
}

TEST(OpenNi2, ListingDevicesWithNoneAttachedIsEmpty) {
  auto devices = list_devices();
  ASSERT_TRUE(devices) << devices.error().message;
  EXPECT_TRUE(devices->empty());
}

TEST(OpenNi2, StartWithNoDeviceFailsNamingTheCameraAndOpenNisReason) {
  // What OpenNI itself says when asked for any device here, asked directly.
  ASSERT_EQ(openni::OpenNI::initialize(), openni::STATUS_OK);
  openni::Device probe;
  ASSERT_NE(probe.open(openni::ANY_DEVICE), openni::STATUS_OK) << "an OpenNI device is attached";
  const std::string extended = openni::OpenNI::getExtendedError();
  openni::OpenNI::shutdown();
  ASSERT_FALSE(extended.empty());

  OpenNi2Camera cam(xtion("left", true));
  auto r = cam.start();
  ASSERT_FALSE(r);
  const std::string& msg = r.error().message;
  EXPECT_NE(msg.find("openni2 camera 'left'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("cannot open device (any)"), std::string::npos) << msg;
  EXPECT_NE(msg.find(extended), std::string::npos) << msg << " / " << extended;
  FrameBuffer buf = make_frame_buffer(cam.model());
  EXPECT_EQ(cam.grab(buf, std::chrono::milliseconds(10)), CameraStatus::Error);  // not started: no wait, no crash
  cam.stop();
  // A second start fails the same way (OpenNI was shut down and comes up again).
  EXPECT_FALSE(cam.start());
}

TEST(OpenNi2, ByUriOrSerialNamesWhatWasAskedFor) {
  OpenNi2Settings s = xtion("right", false);
  s.serial = "1210060123";
  auto r = OpenNi2Camera(s).start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("no device with serial 1210060123 (attached: none)"), std::string::npos) << r.error().message;
  s.serial.clear();
  s.uri = "1d27/0601@2/5";
  r = OpenNi2Camera(s).start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("cannot open device 1d27/0601@2/5"), std::string::npos) << r.error().message;
}

TEST(OpenNi2, AnIntensityImageIsRefusedBeforeTouchingTheDevice) {
  OpenNi2Settings s = xtion("top", false);
  s.model.has_intensity = true;
  auto r = OpenNi2Camera(s).start();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("has_intensity"), std::string::npos);
}

}  // namespace
}  // namespace palvol::openni2

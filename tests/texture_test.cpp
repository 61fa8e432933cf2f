// Texture images: PNG/JPEG headers read without OpenImageIO, and
// OpenImageIO (the plugin) loaded only by the runs that need it.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "amrg/texture.h"
#include "test_util.h"

namespace amrg {
namespace {

using test::ReadBytes;
using test::TempDir;
using test::WriteBytes;

std::vector<uint8_t> Gradient(int w, int h) {
  std::vector<uint8_t> rgb(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) rgb[(size_t(y) * w + x) * 3 + c] = static_cast<uint8_t>((x * 7 + y * 13 + c * 50) & 255);
  return rgb;
}

// Our PNG, read by our header parser and by OpenImageIO (the transcode
// decodes every pixel), gives the same size; so does the JPEG that comes
// back, through the JPEG header parser.
TEST(Texture, PngAndJpegHeadersGiveTheImagesSize) {
  TempDir dir;
  auto png = EncodePng(37, 5, Gradient(37, 5));
  ASSERT_TRUE(png.ok()) << png.status().ToString();
  WriteBytes(dir.File("t.png"), *png);
  auto info = InspectTexture(dir.File("t.png"));
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->width, 37);
  EXPECT_EQ(info->height, 5);
  EXPECT_EQ(info->channels, 3);
  EXPECT_EQ(info->format, "png");

  auto jpeg = TranscodeTextureToJpeg(dir.File("t.png"), 90);  // OpenImageIO decodes our PNG
  ASSERT_TRUE(jpeg.ok()) << jpeg.status().ToString();
  WriteBytes(dir.File("t.jpg"), *jpeg);
  auto jinfo = InspectTexture(dir.File("t.jpg"));
  ASSERT_TRUE(jinfo.ok()) << jinfo.status().ToString();
  EXPECT_EQ(jinfo->width, 37);
  EXPECT_EQ(jinfo->height, 5);
  EXPECT_EQ(jinfo->channels, 3);
  EXPECT_EQ(jinfo->format, "jpeg");

  EXPECT_FALSE(EncodePng(4, 4, Gradient(4, 3)).ok()) << "too few bytes for the size";
}

TEST(Texture, DamagedHeadersAndNonImagesAreNotReadableImages) {
  TempDir dir;
  std::string png = *EncodePng(8, 8, Gradient(8, 8));
  png[17] ^= 0x01;  // width: the IHDR CRC no longer matches
  WriteBytes(dir.File("crc.png"), png);
  auto bad = InspectTexture(dir.File("crc.png"));
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidData);
  EXPECT_NE(bad.status().message().find("not a readable image"), std::string::npos) << bad.status().message();

  const std::string jpeg = *TranscodeTextureToJpeg((WriteBytes(dir.File("ok.png"), *EncodePng(8, 8, Gradient(8, 8))),
                                                    dir.File("ok.png")), 90);
  WriteBytes(dir.File("cut.jpg"), jpeg.substr(0, 4));  // SOI and half a marker: no frame header
  EXPECT_FALSE(InspectTexture(dir.File("cut.jpg")).ok());
  WriteBytes(dir.File("text.png"), "not an image at all");
  EXPECT_FALSE(InspectTexture(dir.File("text.png")).ok());
  EXPECT_FALSE(InspectTexture(dir.File("missing.png")).ok());
  EXPECT_FALSE(InspectTexture(dir.path()).ok()) << "a directory";
}

// The dynamic loader's log of an encode names every library it maps: no
// OpenImageIO for an untextured or PNG-textured figure; OpenImageIO for
// --texture-quality (transcoding), which shows that the check can fail.
TEST(Texture, OnlyRunsThatTranscodeLoadOpenImageIO) {
  const std::string tools = AMRG_TOOLS_DIR;
  if (!std::filesystem::exists(tools + "/amrg-encode") || !std::filesystem::exists(tools + "/amrg-synth"))
    GTEST_SKIP() << "tools not built";
  TempDir dir;
  auto loads_oiio = [&](const std::string& frames, const std::string& extra) {
    const std::string log = dir.File("ld.log");
    const std::string cmd = "LD_DEBUG=files '" + tools + "/amrg-encode' '" + frames + "' -o '" + dir.File("x.amrg") +
                            "' --force -q " + extra + " > /dev/null 2> '" + log + "'";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    return ReadBytes(log).find("libOpenImageIO") != std::string::npos;
  };
  for (const char* variant : {"plain", "textured"}) {
    const std::string frames = dir.File(variant);
    const std::string cmd = "'" + tools + "/amrg-synth' '" + frames + "' --frames 2 --triangles 2000 -q" +
                            (std::string(variant) == "textured" ? " --texture --texture-size 64" : "");
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
  EXPECT_FALSE(loads_oiio(dir.File("plain"), ""));
  EXPECT_FALSE(loads_oiio(dir.File("textured"), "")) << "a PNG texture is checked from its header";
  EXPECT_TRUE(loads_oiio(dir.File("textured"), "--texture-quality 80")) << "transcoding needs OpenImageIO";
}

}  // namespace
}  // namespace amrg

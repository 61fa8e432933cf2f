// The base meshes' texture coordinates follow the texture's resolution
// (EncoderOptions::uv_bits): about one texel per quantisation step, so every
// decoded UV is within half a texel of its input, and no finer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/synth.h"
#include "cli_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::TempDir;

struct TexturedFigure {
  std::string dir;
  std::vector<Frame> frames;  // as read back from the files
};

TexturedFigure WriteTexturedFigure(const TempDir& tmp, const std::string& name, int texture_size, bool remesh) {
  SynthOptions options;
  options.frames = 3;
  options.triangles = 2000;
  options.texture = true;
  options.texture_size = texture_size;
  options.remesh = remesh;
  TexturedFigure fig;
  fig.dir = tmp.File(name);
  test::WriteFigureFrames(fig.dir, options);
  for (int t = 0; t < options.frames; ++t) {
    char file[64];
    std::snprintf(file, sizeof file, "/frame_%04d.obj", t);
    auto frame = ReadFrame(fig.dir + file);
    EXPECT_TRUE(frame.ok()) << frame.status().ToString();
    if (frame.ok()) fig.frames.push_back(std::move(frame).value());
  }
  return fig;
}

double UvRange(const Frame& f) {
  Vec2 lo = f.uvs[0], hi = f.uvs[0];
  for (const Vec2& uv : f.uvs) lo = lo.cwiseMin(uv), hi = hi.cwiseMax(uv);
  return std::max(hi.x() - lo.x(), hi.y() - lo.y());
}

// The largest distance (per component) between a decoded corner's UV and
// the input's, the two frames having the same faces (a consistent segment).
double LargestCornerUvError(const Frame& decoded, const Frame& input) {
  EXPECT_EQ(decoded.triangles, input.triangles);
  EXPECT_EQ(decoded.uv_triangles.size(), input.uv_triangles.size());
  double worst = 0;
  for (size_t f = 0; f < std::min(decoded.uv_triangles.size(), input.uv_triangles.size()); ++f)
    for (int c = 0; c < 3; ++c) {
      const Vec2 d = decoded.uvs[decoded.uv_triangles[f][c]] - input.uvs[input.uv_triangles[f][c]];
      worst = std::max({worst, std::fabs(d.x()), std::fabs(d.y())});
    }
  return worst;
}

std::optional<EncodedSequence> EncodeAndRead(const std::string& dir, const EncoderOptions& options,
                                             EncodeReport* rep) {
  auto bytes = EncodeToBytes(dir, options, rep);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  if (!bytes.ok()) return std::nullopt;
  auto read = ReadContainer(*bytes);
  EXPECT_TRUE(read.ok()) << read.status().ToString();
  if (!read.ok() || !BindSegments(*read).ok()) return std::nullopt;
  return std::move(read).value();
}

TEST(TextureCoordinates, BitsFollowTheTexturesSizeAndEveryUvIsWithinHalfATexel) {
  TempDir tmp;
  for (int size : {64, 256}) {
    SCOPED_TRACE("texture " + std::to_string(size));
    const TexturedFigure fig = WriteTexturedFigure(tmp, "fig" + std::to_string(size), size, /*remesh=*/false);
    ASSERT_EQ(fig.frames.size(), 3u);
    const double texels = UvRange(fig.frames[0]) * size;
    EncodeReport rep;
    const std::optional<EncodedSequence> seq = EncodeAndRead(fig.dir, EncoderOptions{}, &rep);
    ASSERT_TRUE(seq);
    // The fewest bits with 2^bits ≥ the texels the UVs span.
    EXPECT_GE(std::ldexp(1.0, rep.uv_bits), texels);
    EXPECT_LT(std::ldexp(1.0, rep.uv_bits - 1), texels);
    const double half_texel = 0.5 / size;
    for (uint32_t t = 0; t < 3; ++t) {
      auto frame = DecodeFrame(*seq, t, ReconstructMethod::kSkin);
      ASSERT_TRUE(frame.ok()) << frame.status().ToString();
      const double error = LargestCornerUvError(*frame, fig.frames[t]);
      // Half a step of range / (2^bits − 1), which is a texel to 0.1 % or less.
      EXPECT_LE(error, 1.001 * half_texel) << "frame " << t;
      // Not finer than needed either: half a texel is what the bits buy.
      EXPECT_GT(error, 0.25 * half_texel) << "frame " << t;
    }
  }
}

TEST(TextureCoordinates, ExplicitBitsAreKeptAndRemeshedSegmentsFollowTheTextureToo) {
  TempDir tmp;
  const TexturedFigure fig = WriteTexturedFigure(tmp, "fig", 64, /*remesh=*/false);
  EncoderOptions options;
  options.uv_bits = 14;
  EncodeReport rep;
  const std::optional<EncodedSequence> seq = EncodeAndRead(fig.dir, options, &rep);
  ASSERT_TRUE(seq);
  EXPECT_EQ(rep.uv_bits, 14);
  auto frame = DecodeFrame(*seq, 1, ReconstructMethod::kSkin);
  ASSERT_TRUE(frame.ok());
  EXPECT_LE(LargestCornerUvError(*frame, fig.frames[1]), 0.5 * UvRange(fig.frames[0]) / ((1 << 14) - 1) * 1.0001);

  // Remeshed frames: each segment's base mesh (Draco's UVs) takes the same bits.
  const TexturedFigure remeshed = WriteTexturedFigure(tmp, "remeshed", 64, /*remesh=*/true);
  EncodeReport by_texture, fine;
  ASSERT_TRUE(EncodeAndRead(remeshed.dir, EncoderOptions{}, &by_texture));
  EncoderOptions twelve;
  twelve.uv_bits = 12;
  ASSERT_TRUE(EncodeAndRead(remeshed.dir, twelve, &fine));
  EXPECT_LE(by_texture.uv_bits, 7);
  EXPECT_EQ(fine.uv_bits, 12);
  EXPECT_LT(by_texture.bytes_base_mesh, fine.bytes_base_mesh);
}

TEST(TextureCoordinates, UvsWithoutATextureImageKeepTheBaseMeshBits) {
  TempDir tmp;
  const TexturedFigure fig = WriteTexturedFigure(tmp, "fig", 64, /*remesh=*/false);
  // The MTL names no image now: the UVs stay, the texture goes.
  for (const auto& entry : std::filesystem::directory_iterator(fig.dir))
    if (entry.path().extension() == ".mtl") test::WriteBytes(entry.path().string(), "newmtl figure\n");
  EncodeReport rep;
  ASSERT_TRUE(EncodeAndRead(fig.dir, EncoderOptions{}, &rep));
  EXPECT_EQ(rep.bytes_texture, 0u);
  EXPECT_EQ(rep.uv_bits, BaseMeshOptions{}.uv_bits);
}

}  // namespace
}  // namespace amrg

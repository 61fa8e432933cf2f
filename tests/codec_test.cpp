// The codec end to end on a generated sequence: determinism of the encoder
// (twice, 1 vs 2 threads), bit-exact decode, and error bounds of both
// reconstructions against the original frames.
#include <gtest/gtest.h>

#include <cstdio>

#include "amrg/codec.h"
#include "amrg/io.h"
#include "amrg/synth.h"
#include "cli_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::TempDir;

// A small walking figure, written as OBJ frames.
std::string WriteFigure(const TempDir& dir, int frames, bool remesh) {
  SynthOptions options;
  options.frames = frames;
  options.triangles = 4000;
  options.remesh = remesh;
  const std::string frames_dir = dir.File("frames");
  test::WriteFigureFrames(frames_dir, options);
  return frames_dir;
}

TEST(Codec, EncodingIsDeterministicAcrossRunsAndThreadCounts) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, 6, false);
  EncoderOptions one, two;
  one.mu.threads = 1;
  two.mu.threads = 2;
  auto a = EncodeToBytes(frames, one), b = EncodeToBytes(frames, one), c = EncodeToBytes(frames, two);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok() && c.ok());
  EXPECT_EQ(*a, *b) << "same input, same bytes";
  EXPECT_EQ(*a, *c) << "1 and 2 threads give the same bytes";
  // Consistent segments that close mid-stream (each with a fitted frame
  // still to record when it closes: ConsistentSegment::Add overlaps the two).
  one.segment_every = two.segment_every = 4;
  auto d = EncodeToBytes(frames, one), e = EncodeToBytes(frames, two);
  ASSERT_TRUE(d.ok() && e.ok());
  EXPECT_NE(*d, *a) << "--segment-every 4 must split the 6 frames";
  EXPECT_EQ(*d, *e) << "1 and 2 threads give the same bytes with segments that close mid-stream";
}

TEST(Codec, DecodeIsBitExactAndCloseToTheOriginal) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, 8, false);
  EncodeReport report;
  auto bytes = EncodeToBytes(frames, {}, &report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_EQ(report.frames, 8u);
  EXPECT_GT(report.nodes, 10u);
  EXPECT_LT(report.bytes_total, report.input_bytes / 20);

  auto first = ReadContainer(*bytes), second = ReadContainer(*bytes);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  ASSERT_TRUE(BindSegments(*first).ok());
  ASSERT_TRUE(BindSegments(*second).ok());
  auto files = ListFrames(frames);
  ASSERT_TRUE(files.ok());
  for (uint32_t t = 0; t < 8; ++t) {
    for (ReconstructMethod method : {ReconstructMethod::kSkin, ReconstructMethod::kPaper}) {
      auto x = DecodeFrame(*first, t, method), y = DecodeFrame(*second, t, method);
      ASSERT_TRUE(x.ok() && y.ok());
      ASSERT_EQ(x->positions.size(), y->positions.size());
      for (size_t v = 0; v < x->positions.size(); ++v) ASSERT_EQ(x->positions[v], y->positions[v]) << "bit-exact";
    }
    // Consistent connectivity: the canonical base mesh has the original's
    // vertex count, so compare each decoded vertex with the nearest original
    // one through the base frame (vertex order may differ, Draco reorders).
    auto original = ReadFrame((*files)[t]);
    auto decoded = DecodeFrame(*first, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(original.ok() && decoded.ok());
    const double diag = BoundingBoxDiagonal(original->positions);
    double sum = 0;
    for (const Vec3& p : decoded->positions) {
      double best = 1e300;
      for (const Vec3& q : original->positions) best = std::min(best, (p - q).squaredNorm());
      sum += best;
    }
    const double rms = std::sqrt(sum / decoded->positions.size()) / diag;
    EXPECT_LT(rms, 0.01) << "frame " << t << ": decoded vertices lie within 1 % of the diagonal (RMS)";
    if (t == 0) {
      EXPECT_LT(rms, 1e-3) << "the base frame is the base mesh";
    }
  }
}

TEST(Codec, RejectsAFrameOutsideTheSequence) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, 3, false);
  auto seq = EncodeFrames(frames, {});
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  ASSERT_TRUE(BindSegments(*seq).ok());
  EXPECT_FALSE(DecodeFrame(*seq, 3, ReconstructMethod::kSkin).ok());
}

TEST(Codec, RemeshedSequenceEncodesWithOneBaseMesh) {
  TempDir dir;
  const std::string frames = WriteFigure(dir, 5, true);
  EncodeReport report;
  EncoderOptions options;
  options.restart_where_bound_missed = false;  // as tracked (restarts: surface_corrections_test.cpp)
  auto seq = EncodeFrames(frames, options, &report);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EXPECT_EQ(seq->segments.size(), 1u);
  ASSERT_TRUE(BindSegments(*seq).ok());
  auto f4 = DecodeFrame(*seq, 4, ReconstructMethod::kSkin);
  ASSERT_TRUE(f4.ok());
  EXPECT_EQ(f4->positions.size(), seq->segments[0].base_mesh.mesh.positions.size())
      << "every frame is the base mesh, deformed";
}

}  // namespace
}  // namespace amrg

// The pose layer's quantisation (segment_packing.h): as before pose-only and
// at fine bounds, coarser with corrections at coarse ones, and the bound
// holds on what is decoded.
#include <gtest/gtest.h>

#include <cmath>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/metrics.h"
#include "cli_test_util.h"
#include "segment_packing.h"
#include "test_util.h"

namespace amrg {
namespace {

using internal::PoseQuantisation;
using internal::PoseQuantisationFor;

PoseQuantisation For(double bound, bool pose_only = false, double step = 0) {
  EncoderOptions o;
  o.max_error_pct = bound;
  o.pose_only = pose_only;
  o.track_step_share = step;
  return PoseQuantisationFor(o);
}

TEST(PoseQuantisation, FollowsTheBoundWithCorrectionsOnly) {
  EXPECT_EQ(For(1.0, /*pose_only=*/true).step_share, 1e-4) << "the paper's mode keeps its step";
  EXPECT_EQ(For(1.0, /*pose_only=*/true).rotation_bits, 12);
  EXPECT_EQ(For(0.1).step_share, 1e-4) << "the default bound: as before";
  EXPECT_EQ(For(0.1).rotation_bits, 12);
  EXPECT_EQ(For(0.05).step_share, 1e-4) << "never finer than before";
  EXPECT_DOUBLE_EQ(For(0.5).step_share, 4e-4);
  EXPECT_EQ(For(0.5).rotation_bits, 11);
  EXPECT_DOUBLE_EQ(For(1.0).step_share, 8e-4);
  EXPECT_EQ(For(1.0).rotation_bits, 10);
  EXPECT_EQ(For(0.2).rotation_bits, 12);
  EXPECT_EQ(For(10.0).rotation_bits, 10) << "10 bits at least";
  // An explicit step is kept; the rotations still follow the bound.
  EXPECT_EQ(For(1.0, false, 2e-4).step_share, 2e-4);
  EXPECT_EQ(For(1.0, false, 2e-4).rotation_bits, 10);
  // The rule itself: the rotation error at a tenth of the diagonal within
  // half the step, and one bit fewer would not be.
  for (double bound : {0.5, 1.0}) {
    const PoseQuantisation q = For(bound);
    auto error = [](int bits) { return std::sqrt(3.0) * 0.1 / (std::sqrt(2.0) * ((1 << (bits - 1)) - 1)); };
    EXPECT_LE(error(q.rotation_bits), 0.5 * q.step_share) << bound;
    if (q.rotation_bits > 10) {
      EXPECT_GT(error(q.rotation_bits - 1), 0.5 * q.step_share) << bound;
    }
  }
}

// End to end on the generated figure (consistent connectivity) at E 1: the
// stored tracks have the coarser step and bits, and every decoded vertex is
// still within the bound of its input (the corrections take up the rest).
TEST(PoseQuantisation, CoarserTracksKeepTheBound) {
  test::TempDir dir;
  const std::string frames = dir.File("frames");
  test::WriteFigureFrames(frames, 6);
  EncoderOptions options;
  options.max_error_pct = 1.0;
  EncodeReport report;
  auto bytes = EncodeToBytes(frames, options, &report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto seq = ReadContainer(*bytes);
  ASSERT_TRUE(seq.ok());
  ASSERT_EQ(seq->segments.size(), 1u);
  const EncodedSegment& seg = seq->segments[0];
  EXPECT_EQ(seg.tracks.rotation_bits, 10);
  const double diagonal = BoundingBoxDiagonal(seg.base_mesh.mesh.positions);
  EXPECT_NEAR(seg.tracks.step / diagonal, 8e-4, 1e-4) << "8 % of the bound, of the base frame's diagonal";
  ASSERT_TRUE(BindSegments(*seq).ok());
  for (uint32_t t = 0; t < seq->frame_count; ++t) {
    auto input = ReadFrame(frames + "/" + seq->frame_names[t] + ".obj");
    ASSERT_TRUE(input.ok()) << input.status().ToString();
    auto decoded = DecodeFrame(*seq, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(decoded.ok());
    ASSERT_EQ(decoded->positions.size(), input->positions.size());
    const double frame_diagonal = BoundingBoxDiagonal(input->positions);
    double worst = 0;
    for (size_t v = 0; v < input->positions.size(); ++v)
      worst = std::max(worst, (decoded->positions[v] - input->positions[v]).norm());
    EXPECT_LE(100.0 * worst / frame_diagonal, options.max_error_pct) << "frame " << t;
  }
}

}  // namespace
}  // namespace amrg

// Stage 6c: corrections of remeshed (tracked) segments: base vertices moved
// along their local normal onto each frame's surface.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/corrections.h"
#include "amrg/io.h"
#include "amrg/metrics.h"
#include "amrg/surface_corrections.h"
#include "amrg/synth.h"
#include "synth_test_util.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::TempDir;

// Chosen so that the pose layer plus corrections misses it on some frames of
// the generated figure, not on all.
constexpr double kRestartTestBound = 0.3;

// The plane z = 0 as two big triangles.
Frame Plane() {
  Frame f;
  f.positions = {Vec3(-10, -10, 0), Vec3(10, -10, 0), Vec3(10, 10, 0), Vec3(-10, 10, 0)};
  f.triangles = {{0, 1, 2}, {0, 2, 3}};
  return f;
}

// A remeshed figure of `frames` frames (4000 triangles) written to `dir`.
StatusOr<std::vector<Frame>> WriteRemeshedFigure(int frames, const std::string& dir) {
  return test::WriteRemeshedFigure(frames, 4000, dir);
}

TEST(NormalOffsets, LandOnThePlaneAlongTheNormalAndRespectTheLimit) {
  const Frame plane = Plane();
  auto surface = SurfaceDistance::Build(plane.positions, plane.triangles);
  ASSERT_TRUE(surface.ok());
  const Vec3 tilted = Vec3(0.4, 0.0, 1.0).normalized();  // 22° off the plane's normal
  const std::vector<Vec3> posed = {Vec3(0, 0, 0.5), Vec3(1, 2, -0.3), Vec3(0, 0, 0.5), Vec3(0, 0, 5.0),
                                   Vec3(3, 3, 0.0)};
  const std::vector<Vec3> normals = {Vec3(0, 0, 1), Vec3(0, 0, 1), tilted, Vec3(0, 0, 1), Vec3(0, 0, 1)};
  SurfaceFitOptions fit;
  fit.max_offset = 1.0;
  const std::vector<double> s = NormalOffsetsToSurface(posed, normals, *surface, fit);
  ASSERT_EQ(s.size(), posed.size());
  EXPECT_NEAR(s[0], -0.5, 1e-12);
  EXPECT_NEAR(s[1], 0.3, 1e-12);
  // Along a tilted normal the line meets the plane at -0.5 / cos: Newton's
  // steps converge to it (three steps: within 1 % here).
  EXPECT_NEAR(s[2], -0.5 / tilted.z(), 0.01 * 0.5 / tilted.z());
  EXPECT_LT(std::fabs((posed[2] + s[2] * tilted).z()), 0.01);
  EXPECT_EQ(s[3], 0.0) << "5 away, more than max_offset: left where it is";
  EXPECT_EQ(s[4], 0.0) << "already on the surface";
}

// Two copies of one position with their own (different) normals, a vertex
// whose normal line runs parallel to the plane, one already on it.
TEST(SurfaceGoals, CopiesShareOneGoalAndAMissedNormalLineTakesTheClosestPoint) {
  const Frame plane = Plane();
  auto surface = SurfaceDistance::Build(plane.positions, plane.triangles);
  ASSERT_TRUE(surface.ok());
  Frame base;
  base.positions = {Vec3(0, 0, 0.5), Vec3(0, 0, 0.5), Vec3(2, 0, 0.5), Vec3(4, 0, 0)};
  base.triangles = {{0, 2, 3}, {1, 3, 2}};
  const CoincidentVertices coincident = FindCoincidentVertices(base, ComputeCorrectionFrames(base, SkinBinding{}));
  ASSERT_EQ(coincident.representative, (std::vector<uint32_t>{0, 0, 2, 3}));
  EXPECT_EQ(coincident.shared, (std::vector<uint32_t>{0, 1}));
  const std::vector<Vec3> normals = {Vec3(0.6, 0, 0.8), Vec3(-0.6, 0, 0.8), Vec3(1, 0, 0), Vec3(0, 0, 1)};
  SurfaceFitOptions fit;
  fit.max_offset = 2.0;
  fit.off_normal_distance = 0.05;
  auto goals = FitGoalsToSurface(base.positions, normals, coincident, *surface, fit);
  ASSERT_TRUE(goals.ok()) << goals.status().ToString();
  EXPECT_EQ(goals->goal[0], goals->goal[1]) << "copies land on one point: no tear";
  EXPECT_NEAR(goals->goal[0].z(), 0.0, 1e-9) << "a plane: one Newton step along the line";
  EXPECT_TRUE(goals->off_normal[0] && goals->off_normal[1]);
  EXPECT_TRUE(goals->off_normal[2]) << "its normal line never meets the plane";
  EXPECT_NEAR((goals->goal[2] - Vec3(2, 0, 0)).norm(), 0.0, 1e-9) << "its closest point";
  EXPECT_EQ(goals->closest_moves, 1u);
  EXPECT_FALSE(goals->off_normal[3]);
  EXPECT_EQ(goals->goal[3], base.positions[3]);
  fit.off_normal_distance = 0;  // normal moves only: the parallel line leaves it where it is
  auto normal_only = FitGoalsToSurface(base.positions, normals, coincident, *surface, fit);
  ASSERT_TRUE(normal_only.ok());
  EXPECT_EQ(normal_only->goal[2], base.positions[2]);
  EXPECT_EQ(normal_only->closest_moves, 0u);
}

// A remeshed figure: with corrections (the default) the base vertices end
// on each frame's surface, the surface RMS drops well below the pose
// layer's, and the file decodes to what the encoder measured (its closed
// loop); --pose-only has no CORR.
TEST(SurfaceCorrections, RemeshedFramesComeMuchCloserToTheirSurface) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = WriteRemeshedFigure(8, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions corrected, pose;
  corrected.restart_where_bound_missed = false;  // one segment: the corrections alone are under test
  pose.pose_only = true;
  EncodeReport report;
  auto with = EncodeToBytes(frames_dir, corrected, &report);
  auto without = EncodeToBytes(frames_dir, pose);
  ASSERT_TRUE(with.ok()) << with.status().ToString();
  ASSERT_TRUE(without.ok()) << without.status().ToString();
  auto a = ReadContainer(*with);
  auto b = ReadContainer(*without);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->segments.size(), 1u);
  ASSERT_EQ(report.consistent_frames, 0u) << "remeshed: tracked";
  ASSERT_TRUE(a->segments[0].corrections.has_value());
  EXPECT_FALSE(b->segments[0].corrections.has_value());
  EXPECT_GT(report.bytes_corrections, 0u);
  // Mostly normal moves; tangent components only where a vertex went to its
  // closest point (FitGoalsToSurface).
  size_t tangential = 0;
  for (const auto& q : a->segments[0].corrections->values) tangential += q[0] != 0 || q[1] != 0;
  EXPECT_LT(tangential, a->segments[0].corrections->values.size() / 5);
  ASSERT_TRUE(BindSegments(*a).ok());
  ASSERT_TRUE(BindSegments(*b).ok());

  double vertex_with = 0, vertex_without = 0, rms_with = 0, rms_without = 0;
  EvalOptions eval;
  eval.samples = 20000;
  for (uint32_t t = 1; t < a->frame_count; ++t) {
    auto fa = DecodeFrame(*a, t, ReconstructMethod::kSkin);
    auto fb = DecodeFrame(*b, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(fa.ok() && fb.ok());
    const Frame& input = (*seq)[t];
    auto da = DistancesToSurface(fa->positions, input.positions, input.triangles);
    auto db = DistancesToSurface(fb->positions, input.positions, input.triangles);
    ASSERT_TRUE(da.ok() && db.ok());
    double sa = 0, sb = 0;
    for (double d : *da) sa += d * d;
    for (double d : *db) sb += d * d;
    vertex_with += std::sqrt(sa / da->size());
    vertex_without += std::sqrt(sb / db->size());
    auto ea = CompareFrames(input, *fa, eval);
    auto eb = CompareFrames(input, *fb, eval);
    ASSERT_TRUE(ea.ok() && eb.ok());
    rms_with += ea->rms_pct;
    rms_without += eb->rms_pct;
  }
  std::printf("[ surface ] vertex-to-surface RMS %.5f vs %.5f (pose only), surface RMS %.4f %% vs %.4f %%, "
              "corrections %zu bytes\n",
              vertex_with, vertex_without, rms_with / 7, rms_without / 7, report.bytes_corrections);
  EXPECT_LT(vertex_with, 0.3 * vertex_without) << "the base vertices land on the surface";
  EXPECT_LT(rms_with, 0.85 * rms_without) << "and the surface, as far as the base mesh's triangles can follow";
}

// Where a remeshed frame, corrected, misses the bound in the segment it was
// tracked in, it starts a segment of its own: every decoded frame is then
// within the bound, measured with ten times the encoder's samples (the
// encoder restarts above 0.8 of the bound to cover what its 2000 samples
// miss). Without restarts some frames miss it, so the test has something to
// prove.
TEST(BoundRestarts, EveryRemeshedFrameMeetsTheBound) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = WriteRemeshedFigure(10, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions strict, lenient;
  strict.max_error_pct = lenient.max_error_pct = kRestartTestBound;
  lenient.restart_where_bound_missed = false;
  EncodeReport strict_report, lenient_report;
  auto a = EncodeToBytes(frames_dir, strict, &strict_report);
  auto b = EncodeToBytes(frames_dir, lenient, &lenient_report);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  auto decoded_a = ReadContainer(*a);
  auto decoded_b = ReadContainer(*b);
  ASSERT_TRUE(decoded_a.ok() && decoded_b.ok());
  ASSERT_TRUE(BindSegments(*decoded_a).ok() && BindSegments(*decoded_b).ok());
  EXPECT_EQ(lenient_report.bound_restarts, 0u);
  EXPECT_GT(strict_report.bound_restarts, 0u);
  EXPECT_EQ(decoded_a->segments.size(), strict_report.segments);
  EXPECT_GT(decoded_a->segments.size(), decoded_b->segments.size());
  EvalOptions eval;
  eval.samples = 20000;
  size_t lenient_misses = 0;
  for (uint32_t t = 0; t < decoded_a->frame_count; ++t) {
    auto fa = DecodeFrame(*decoded_a, t, ReconstructMethod::kSkin);
    auto fb = DecodeFrame(*decoded_b, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(fa.ok() && fb.ok());
    auto ea = CompareFrames((*seq)[t], *fa, eval);
    auto eb = CompareFrames((*seq)[t], *fb, eval);
    ASSERT_TRUE(ea.ok() && eb.ok());
    EXPECT_LE(ea->hausdorff_pct, kRestartTestBound) << "frame " << t;
    lenient_misses += eb->hausdorff_pct > kRestartTestBound;
  }
  EXPECT_GT(lenient_misses, 0u) << "every frame met the bound without restarts: nothing was tested";
  size_t still = 0;
  for (const EncodedSegment& seg : decoded_a->segments) {
    if (seg.frame_count != 1) continue;
    ++still;
    EXPECT_EQ(seg.tracks.node_count, 1u) << "a segment of one frame is still: one node";
    for (uint32_t node : seg.graph.vertex_node) ASSERT_EQ(node, 0u);
  }
  EXPECT_GT(still, 0u) << "no segment of one frame: the still path was not tested";
  std::printf("[ restarts ] bound %.2f %%: %zu restarts, %zu segments, %zu bytes; without: %zu frames over, %zu bytes\n",
              kRestartTestBound, strict_report.bound_restarts, strict_report.segments, a->size(), lenient_misses,
              b->size());
}

// With corrections every tracked frame is proven within the bound or not
// (proven_distance.h), so the samples (tracked_error_samples) change
// nothing: with 0 every frame is still measured, no warning, the same bytes.
// (Until 2026-12-22 the measure was sampled and 0 turned it off: no bound
// held.) A pose-only encode samples for its report alone: 0 leaves those
// frames unmeasured, and a warning counts them.
TEST(BoundRestarts, WithCorrectionsEveryFrameIsProvenWhateverTheSamples) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = WriteRemeshedFigure(4, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  auto warning = [](const EncodeReport& r) {
    for (const std::string& w : r.warnings)
      if (w.find("not measured") != std::string::npos) return w;
    return std::string();
  };
  auto unmeasured = [](const EncodeReport& r) {
    return static_cast<size_t>(std::count_if(r.frame_quality.begin(), r.frame_quality.end(),
                                             [](const FrameQuality& q) { return q.max_error_pct < 0; }));
  };
  EncoderOptions options;
  options.max_error_pct = kRestartTestBound;
  EncodeReport sampled, unsampled;
  auto a = EncodeToBytes(frames_dir, options, &sampled);
  options.tracked_error_samples = 0;
  auto b = EncodeToBytes(frames_dir, options, &unsampled);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b) << "the samples change no byte";
  for (const EncodeReport* r : {&sampled, &unsampled}) {
    EXPECT_EQ(warning(*r), "");
    EXPECT_EQ(unmeasured(*r), 0u);
    for (size_t t = 0; t < r->frame_quality.size(); ++t) {
      const FrameQuality& q = r->frame_quality[t];
      if (q.keyframe) continue;
      EXPECT_TRUE(q.proven) << "frame " << t;
      EXPECT_TRUE(q.within_bound) << "frame " << t;
      EXPECT_LE(q.max_error_pct, kRestartTestBound) << "frame " << t;
    }
  }
  options.pose_only = true;
  EncodeReport pose, pose_sampled;
  ASSERT_TRUE(EncodeToBytes(frames_dir, options, &pose).ok());
  const size_t count = unmeasured(pose);
  EXPECT_GT(count, 0u);
  EXPECT_EQ(warning(pose).rfind(std::to_string(count) + " of 4 frames were not measured", 0), 0u) << warning(pose);
  options.tracked_error_samples = 2000;
  ASSERT_TRUE(EncodeToBytes(frames_dir, options, &pose_sampled).ok());
  EXPECT_EQ(warning(pose_sampled), "") << "every pose-only frame sampled";
  EXPECT_EQ(unmeasured(pose_sampled), 0u);
  for (const FrameQuality& q : pose_sampled.frame_quality) EXPECT_TRUE(q.sampled && !q.proven);
}

// The generated figure remeshed per frame, in unwelded pieces (copies of
// one position along every seam, thin faces that coarse grids collapse),
// `frames` OBJ frames in `dir`; the frames into `seq`.
void WritePiecesFigure(int frames, const std::string& dir, std::vector<Frame>* seq) {
  SynthOptions synth;
  synth.frames = frames;
  synth.triangles = 4000;
  synth.remesh = true;
  synth.pieces = true;
  auto made = MakeFigureSequence(synth);
  ASSERT_TRUE(made.ok()) << made.status().ToString();
  *seq = std::move(made).value();
  std::filesystem::create_directories(dir);
  for (size_t t = 0; t < seq->size(); ++t)
    ASSERT_TRUE(WriteFrame((*seq)[t], dir + "/frame_000" + std::to_string(t) + ".obj", WriteOptions{}).ok());
}

// Format 1.7 (CORW): the copies of one rest position (seams Draco splits,
// the cracks of a figure in unwelded pieces) decode to one point, bit for
// bit, in every frame of every corrected segment. Without the weld the same
// values leave them apart: each copy rounds in its own local frame.
TEST(WeldedCorrections, CopiesOfOneRestPositionDecodeToOnePoint) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  std::vector<Frame> frames_in;
  ASSERT_NO_FATAL_FAILURE(WritePiecesFigure(6, frames_dir, &frames_in));
  EncoderOptions options;
  options.max_error_pct = 1.0;
  EncodeReport report;
  auto bytes = EncodeToBytes(frames_dir, options, &report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto decoded = ReadContainer(*bytes);
  ASSERT_TRUE(decoded.ok() && BindSegments(*decoded).ok());
  // The corrected frames themselves: a local patch (1.8) renumbers the
  // vertices of its frame (frame_patch_test.cpp checks those).
  for (EncodedSegment& seg : decoded->segments) seg.patches.clear();
  EncodedSequence unwelded = *decoded;
  size_t groups = 0, frames = 0, apart = 0;
  for (size_t s = 0; s < decoded->segments.size(); ++s) {
    const EncodedSegment& seg = decoded->segments[s];
    if (!seg.corrections) continue;
    EXPECT_TRUE(seg.welded_corrections) << "segment " << s << ": a remeshed segment's corrections are welded";
    unwelded.segments[s].welded_corrections = false;
    const auto coincident = CoincidentVertexGroups(seg.CorrectedMesh().positions);
    groups += coincident.size();
    for (uint32_t t = seg.first_frame; t < seg.first_frame + seg.frame_count; ++t) {
      auto frame = DecodeFrame(*decoded, t, ReconstructMethod::kSkin);
      auto open = DecodeFrame(unwelded, t, ReconstructMethod::kSkin);
      ASSERT_TRUE(frame.ok() && open.ok());
      ++frames;
      for (const auto& group : coincident)
        for (uint32_t v : group) {
          EXPECT_EQ(frame->positions[v], frame->positions[group[0]]) << "frame " << t << ", vertex " << v;
          apart += open->positions[v] != open->positions[group[0]];
        }
      // The mean of copies within the bound of their shared goal: the frame
      // as the encoder measured it.
      EXPECT_LE(report.frame_quality[t].max_error_pct, options.max_error_pct) << "frame " << t;
    }
  }
  EXPECT_GT(groups, 0u) << "no copies: nothing was tested";
  EXPECT_GT(frames, 1u) << "no corrected segment of several frames";
  EXPECT_GT(apart, 0u) << "the copies meet without the weld too: the test cannot tell";
}

// A remeshed keyframe (a segment of one frame, where tracking missed the
// bound) is quantised to the bound instead of corrected: no corrections, and
// the largest distance of a decoded vertex to the input vertex it stands for
// (faces matched one to one) bounds the Hausdorff distance, below the
// coarse bounds (0.25 %). Checked on a
// figure in unwelded pieces (copies of one position along every seam, thin
// faces that coarse grids collapse), with more samples than the encoder
// ever takes, every vertex and centroid too.
TEST(Keyframes, QuantisedToTheBoundNeedNoCorrectionsAndBoundTheSurface) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  std::vector<Frame> frames_in;
  ASSERT_NO_FATAL_FAILURE(WritePiecesFigure(4, frames_dir, &frames_in));
  const std::vector<Frame>* seq = &frames_in;
  for (double bound : {0.5, 0.2, 0.1, 0.02}) {
    EncoderOptions options;
    options.max_error_pct = bound;
    EncodeReport report;
    auto bytes = EncodeToBytes(frames_dir, options, &report);
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    auto decoded = ReadContainer(*bytes);
    ASSERT_TRUE(decoded.ok() && BindSegments(*decoded).ok());
    size_t keyframes = 0;
    for (const EncodedSegment& seg : decoded->segments) {
      const FrameQuality& q = report.frame_quality[seg.first_frame];
      if (!q.keyframe) continue;
      ++keyframes;
      EXPECT_EQ(seg.frame_count, 1u);
      EXPECT_FALSE(seg.corrections.has_value()) << "a keyframe quantised to the bound has no corrections";
      EXPECT_LE(q.max_error_pct, bound) << "frame " << seg.first_frame;
      auto frame = DecodeFrame(*decoded, seg.first_frame, ReconstructMethod::kSkin);
      ASSERT_TRUE(frame.ok());
      EvalOptions eval;
      eval.samples = 50000;
      eval.vertices_in_hausdorff = true;
      auto error = CompareFrames((*seq)[seg.first_frame], *frame, eval);
      ASSERT_TRUE(error.ok());
      EXPECT_LE(error->hausdorff_pct, q.max_error_pct * (1 + 1e-9)) << "bound " << bound << ", frame " << seg.first_frame;
      EXPECT_GT(error->hausdorff_pct, 0.2 * q.max_error_pct) << "the bound is not loose";
    }
    // Below the coarse bounds every segment of one frame is one; at 0.5 the
    // tracked segment holds the four frames (each proven within the bound).
    if (bound < 0.25) {
      EXPECT_GT(keyframes, 0u) << "bound " << bound << ": no keyframe, nothing was tested";
    }
    // At coarse bounds a segment of one frame is corrected (the lower RMS
    // for its bytes) unless that is not proven within the bound: then it is
    // quantised, as below them.
    for (const EncodedSegment& seg : decoded->segments) {
      const FrameQuality& q = report.frame_quality[seg.first_frame];
      if (seg.frame_count == 1 && !q.keyframe) {
        EXPECT_TRUE(q.proven && q.within_bound) << "a corrected keyframe not proven, frame " << seg.first_frame;
      }
    }
  }
}

// Where tracking keeps failing (a bound no pose layer of this figure holds),
// the probes turn the frames into keyframes, most of them without any
// analysis, and every one within the bound.
TEST(Probes, AnUntrackableStretchIsKeyframesMostlyNotAnalysed) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = WriteRemeshedFigure(24, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions options;
  options.max_error_pct = 0.02;
  EncodeReport report;
  auto bytes = EncodeToBytes(frames_dir, options, &report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_EQ(report.segments, seq->size()) << "every frame a keyframe";
  EXPECT_LT(report.analysed_frames, seq->size() / 2) << "the keyframe runs skip the analysis";
  EXPECT_GT(report.analysed_frames, 0u) << "the probes analyse";
  for (size_t t = 0; t < seq->size(); ++t) {
    EXPECT_GE(report.frame_quality[t].max_error_pct, 0) << "frame " << t << " measured";
    EXPECT_LE(report.frame_quality[t].max_error_pct, options.max_error_pct) << "frame " << t;
  }
  std::printf("[ probes ] %zu frames, %zu segments, %zu analysed, %zu bytes\n", seq->size(), report.segments,
              report.analysed_frames, bytes->size());
}

// The frames the encoder keeps for its restarts (read and analysed once) are
// a speed-up only: none kept, some kept or all kept, the bytes are the same.
TEST(BoundRestarts, KeptFramesChangeNoByte) {
  TempDir dir;
  const std::string frames_dir = dir.File("frames");
  auto seq = WriteRemeshedFigure(8, frames_dir);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EncoderOptions options;
  options.max_error_pct = kRestartTestBound;
  EncodeReport report;
  auto all = EncodeToBytes(frames_dir, options, &report);
  ASSERT_TRUE(all.ok()) << all.status().ToString();
  ASSERT_GT(report.bound_restarts, 0u) << "no restart: nothing was tested";
  for (size_t budget : {size_t{0}, (*seq)[0].positions.size() * 3}) {
    options.analysed_vertex_budget = budget;
    auto some = EncodeToBytes(frames_dir, options);
    ASSERT_TRUE(some.ok()) << some.status().ToString();
    EXPECT_TRUE(*some == *all) << "budget " << budget << " vertices";
  }
}

}  // namespace
}  // namespace amrg

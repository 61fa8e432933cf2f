// Stage 5b, consistent connectivity: detection, the vertex fit, and the
// codec end to end on consistent and mixed sequences (exact vertex order,
// faces and UVs back; a remeshed run after a consistent one is a segment of
// its own).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "amrg/codec.h"
#include "amrg/io.h"
#include "amrg/synth.h"
#include "amrg/vertex_fit.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::TempDir;

std::vector<Frame> Figure(int frames, bool remesh, uint64_t seed = 1) {
  SynthOptions options;
  options.texture = true;  // per-corner UVs (the image itself is not written)
  options.frames = frames;
  options.triangles = 4000;
  options.remesh = remesh;
  options.seed = seed;
  auto seq = MakeFigureSequence(options);
  EXPECT_TRUE(seq.ok()) << seq.status().ToString();
  return seq.ok() ? *seq : std::vector<Frame>{};
}

void WriteFrames(const std::vector<Frame>& frames, const std::string& dir, size_t first_name = 0) {
  std::filesystem::create_directories(dir);
  for (size_t t = 0; t < frames.size(); ++t) {
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%04zu.obj", first_name + t);
    ASSERT_TRUE(WriteFrame(frames[t], dir + name, WriteOptions{}).ok());
  }
}

TEST(SameConnectivity, ComparesVertexCountFacesAndCornerUvs) {
  const Frame cube = test::MakeCube();
  Frame moved = cube;
  for (Vec3& p : moved.positions) p += Vec3(1, 2, 3);
  EXPECT_TRUE(SameConnectivity(cube, moved)) << "positions may differ";
  Frame flipped = cube;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  EXPECT_FALSE(SameConnectivity(cube, flipped)) << "corner order is part of the face list";
  Frame reordered = cube;
  std::swap(reordered.triangles[0], reordered.triangles[1]);
  EXPECT_FALSE(SameConnectivity(cube, reordered)) << "face order is part of the face list";
  Frame extra = cube;
  extra.positions.push_back(Vec3::Zero());
  EXPECT_FALSE(SameConnectivity(cube, extra));
  Frame with_uvs = cube;
  with_uvs.uvs = {Vec2(0, 0), Vec2(1, 0), Vec2(0, 1)};
  with_uvs.uv_triangles.assign(cube.triangles.size(), Triangle{0, 1, 2});
  EXPECT_FALSE(SameConnectivity(cube, with_uvs));
  Frame other_uv = with_uvs;
  other_uv.uv_triangles[3] = Triangle{2, 1, 0};
  EXPECT_FALSE(SameConnectivity(with_uvs, other_uv));
}

// A bar of two rigid halves, one node each, hard weights: the fit recovers
// each half's rigid motion exactly.
TEST(VertexMotionFitter, RecoversRigidPartsExactly) {
  std::vector<Vec3> base;
  SkinBinding binding;
  for (int i = 0; i < 40; ++i) {
    base.emplace_back(0.1 * i, 0.3 * std::sin(i), 0.3 * std::cos(1.7 * i));
    std::array<SkinInfluence, 4> in{};
    in[0] = {static_cast<uint32_t>(i < 20 ? 0 : 1), binding.weight_one};
    binding.vertices.push_back(in);
  }
  VertexFitOptions exact;
  exact.temporal_bias = 0;  // the bias toward the previous rotation is the only thing between fit and truth
  auto fitter = VertexMotionFitter::Create(base, binding, {Vec3::Zero(), Vec3::Zero()}, exact);
  ASSERT_TRUE(fitter.ok()) << fitter.status().ToString();
  const Eigen::Quaterniond qa(Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()));
  const Eigen::Quaterniond qb(Eigen::AngleAxisd(-0.4, Vec3(0, 1, 0)));
  const Vec3 ta(0.3, -0.2, 1.0), tb(-1, 0.5, 0.25);
  std::vector<Vec3> frame(base.size());
  for (size_t v = 0; v < base.size(); ++v) frame[v] = v < 20 ? Vec3(qa * base[v] + ta) : Vec3(qb * base[v] + tb);
  auto motion = fitter->Fit(frame);
  ASSERT_TRUE(motion.ok());
  for (size_t v = 0; v < base.size(); ++v) {
    const size_t k = v < 20 ? 0 : 1;
    const NodeMotion& m = (*motion)[k];
    const Vec3 p = m.rotation * (base[v] - fitter->base_positions()[k]) + m.position;
    EXPECT_LT((p - frame[v]).norm(), 1e-9) << "vertex " << v;
  }
}

// Blended weights under one global rigid motion: every node's transform is
// that motion, so the blend is exact too.
TEST(VertexMotionFitter, BlendIsExactUnderAGlobalRigidMotion) {
  const std::vector<Frame> frames = Figure(2, false);
  ASSERT_EQ(frames.size(), 2u);
  const Frame& f = frames[0];
  // Three nodes along x, weights blended between neighbours.
  double lo = 1e300, hi = -1e300;
  for (const Vec3& p : f.positions) lo = std::min(lo, p.x()), hi = std::max(hi, p.x());
  SkinBinding binding;
  for (const Vec3& p : f.positions) {
    const double s = 2.0 * (p.x() - lo) / (hi - lo);  // 0..2
    const uint32_t a = s < 1 ? 0 : 1;
    const double w = s - a;
    std::array<SkinInfluence, 4> in{};
    const uint16_t wb = static_cast<uint16_t>(std::lround(w * binding.weight_one));
    in[0] = {a, static_cast<uint16_t>(binding.weight_one - wb)};
    if (wb > 0) in[1] = {a + 1, wb};
    if (in[0].weight == 0) in[0] = in[1], in[1] = {};
    binding.vertices.push_back(in);
  }
  VertexFitOptions exact;
  exact.temporal_bias = 0;
  auto fitter = VertexMotionFitter::Create(f.positions, binding, std::vector<Vec3>(3, Vec3::Zero()), exact);
  ASSERT_TRUE(fitter.ok()) << fitter.status().ToString();
  const Eigen::Quaterniond q(Eigen::AngleAxisd(1.1, Vec3(0.2, 1, -0.3).normalized()));
  std::vector<Vec3> moved;
  for (const Vec3& p : f.positions) moved.push_back(q * p + Vec3(2, -1, 0.5));
  auto motion = fitter->Fit(moved);
  ASSERT_TRUE(motion.ok());
  for (size_t k = 0; k < 3; ++k) EXPECT_LT((*motion)[k].rotation.angularDistance(q), 1e-9) << "node " << k;
}

TEST(VertexMotionFitter, RejectsMismatchedSizes) {
  SkinBinding binding;
  binding.vertices.resize(2);
  EXPECT_FALSE(VertexMotionFitter::Create({Vec3::Zero()}, binding, {Vec3::Zero()}).ok());
  binding.vertices.resize(1);
  binding.vertices[0][0] = {5, binding.weight_one};
  EXPECT_FALSE(VertexMotionFitter::Create({Vec3::Zero()}, binding, {Vec3::Zero()}).ok()) << "node out of range";
}

// The decoded frames of a consistent sequence replace the input frames:
// the same vertex count and order, the same faces, the same UV per corner.
TEST(ConsistentCodec, DecodedFramesHaveTheInputsLayoutAndFollowItsVertices) {
  TempDir dir;
  const std::vector<Frame> frames = Figure(8, false);
  ASSERT_TRUE(frames[0].has_uvs()) << "the generated figure is textured";
  WriteFrames(frames, dir.File("frames"));
  EncodeReport report;
  EncoderOptions pose_only;  // the pose layer's own fit (corrections_test.cpp covers the bound)
  pose_only.pose_only = true;
  auto bytes = EncodeToBytes(dir.File("frames"), pose_only, &report);
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  EXPECT_EQ(report.consistent_segments, 1u);
  EXPECT_EQ(report.consistent_frames, 8u);
  EXPECT_EQ(report.segments, 1u);
  auto seq = ReadContainer(*bytes);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  ASSERT_TRUE(BindSegments(*seq).ok());
  auto files = ListFrames(dir.File("frames"));
  ASSERT_TRUE(files.ok());
  double worst_rms = 0;
  for (uint32_t t = 0; t < 8; ++t) {
    auto original = ReadFrame((*files)[t]);
    auto decoded = DecodeFrame(*seq, t, ReconstructMethod::kSkin);
    ASSERT_TRUE(original.ok() && decoded.ok());
    ASSERT_EQ(decoded->positions.size(), original->positions.size());
    ASSERT_EQ(decoded->triangles, original->triangles) << "the same vertex indices per face, in order";
    ASSERT_EQ(decoded->uv_triangles, original->uv_triangles) << "the same UV index per corner";
    ASSERT_EQ(decoded->uvs.size(), original->uvs.size());
    for (size_t i = 0; i < original->uvs.size(); ++i)
      ASSERT_LT((decoded->uvs[i] - original->uvs[i]).norm(), 1e-3) << "UV " << i << " (12-bit quantisation)";
    const double diag = BoundingBoxDiagonal(original->positions);
    double sum = 0;
    for (size_t v = 0; v < original->positions.size(); ++v)
      sum += (decoded->positions[v] - original->positions[v]).squaredNorm();
    const double rms = std::sqrt(sum / original->positions.size()) / diag;
    worst_rms = std::max(worst_rms, rms);
    if (t == 0) {
      EXPECT_LT(rms, 1e-4) << "the base frame is the base mesh, vertex for vertex";
    }
  }
  EXPECT_LT(worst_rms, 0.005) << "vertex v decodes near input vertex v in every frame";
}

// A consistent take, then a remeshed one: two segments, the first in the
// input's layout, the second tracked.
TEST(ConsistentCodec, ARemeshedRunAfterAConsistentOneIsASegmentOfItsOwn) {
  TempDir dir;
  const std::vector<Frame> consistent = Figure(4, false);
  const std::vector<Frame> remeshed = Figure(4, true, 2);
  WriteFrames(consistent, dir.File("frames"));
  WriteFrames(remeshed, dir.File("frames"), consistent.size());
  EncodeReport report;
  EncoderOptions options;
  options.restart_where_bound_missed = false;  // the remeshed run as tracked: one segment
  auto seq = EncodeFrames(dir.File("frames"), options, &report);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  ASSERT_GE(seq->segments.size(), 2u);
  EXPECT_EQ(seq->segments[0].first_frame, 0u);
  EXPECT_EQ(seq->segments[0].frame_count, 4u) << "the consistent run ends where the connectivity changes";
  EXPECT_EQ(report.consistent_segments, 1u);
  EXPECT_EQ(report.consistent_frames, 4u);
  ASSERT_TRUE(BindSegments(*seq).ok());
  auto f2 = DecodeFrame(*seq, 2, ReconstructMethod::kSkin);
  auto f6 = DecodeFrame(*seq, 6, ReconstructMethod::kSkin);
  ASSERT_TRUE(f2.ok() && f6.ok());
  EXPECT_EQ(f2->triangles, consistent[2].triangles);
  EXPECT_EQ(f6->positions.size(), seq->segments.back().base_mesh.mesh.positions.size());
}

TEST(ConsistentCodec, CornerUvsAndSkinParametersRoundTripAndDamageIsRejected) {
  const std::vector<Frame> frames = Figure(1, false);
  BaseMeshOptions layout;
  layout.exact_layout = true;
  auto base = EncodeBaseMeshCanonical(frames[0], layout);
  ASSERT_TRUE(base.ok()) << base.status().ToString();
  ASSERT_FALSE(base->corner_uvs.empty());
  std::vector<Vec2> uvs;
  std::vector<Triangle> corners;
  ASSERT_TRUE(DecodeCornerUvs(base->corner_uvs, frames[0].triangles, &uvs, &corners).ok());
  EXPECT_EQ(corners, frames[0].uv_triangles);
  std::vector<Triangle> more = frames[0].triangles;
  more.push_back(more.back());
  EXPECT_FALSE(DecodeCornerUvs(base->corner_uvs, more, &uvs, &corners).ok()) << "one UV triangle per base triangle";
  EXPECT_FALSE(DecodeCornerUvs(base->corner_uvs.substr(0, base->corner_uvs.size() / 2), frames[0].triangles, &uvs,
                               &corners).ok())
      << "truncated";
  std::string damaged = base->corner_uvs;
  damaged[damaged.size() / 2] ^= 0x55;
  auto damaged_ok = DecodeCornerUvs(damaged, frames[0].triangles, &uvs, &corners);
  if (damaged_ok.ok()) {
    EXPECT_NE(corners, frames[0].uv_triangles) << "a flipped byte decodes to something else or is rejected";
  }
  for (size_t f = 0; f < corners.size() && damaged_ok.ok(); ++f)
    for (uint32_t t : corners[f]) ASSERT_LT(t, uvs.size()) << "never an index out of range";
  EXPECT_FALSE(EncodeBaseMesh(frames[0], layout).ok()) << "the UVs would be lost without their CUVS stream";

  SkinParameters p;
  p.spread_milli = 1234;
  p.max_steps = 77;
  auto bytes = EncodeSkinParameters(p);
  ASSERT_TRUE(bytes.ok());
  auto back = DecodeSkinParameters(*bytes);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->spread_milli, 1234u);
  EXPECT_EQ(back->max_steps, 77u);
  EXPECT_FALSE(DecodeSkinParameters(*bytes + std::string(1, '\0')).ok()) << "trailing byte";
  EXPECT_FALSE(DecodeSkinParameters(std::string("\x00\x05", 2)).ok()) << "spread 0";
  p.spread_milli = 0;
  EXPECT_FALSE(EncodeSkinParameters(p).ok());
}

}  // namespace
}  // namespace amrg

// Stage 6b: per-vertex corrections. The error bound on the decoded output,
// the closed loop (bit-exact decode of what the encoder measured), the CORR
// coder's round trip and its rejection of damaged payloads.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>

#include "amrg/codec.h"
#include "amrg/corrections.h"
#include "amrg/io.h"
#include "amrg/mesh.h"
#include "amrg/metrics.h"
#include "amrg/synth.h"
#include "test_util.h"

namespace amrg {
namespace {
using test::TempDir;

std::vector<Frame> Figure(int frames, uint64_t seed = 1, bool remesh = false) {
  SynthOptions options;
  options.remesh = remesh;
  options.texture = true;
  options.frames = frames;
  options.triangles = 4000;
  options.seed = seed;
  auto seq = MakeFigureSequence(options);
  EXPECT_TRUE(seq.ok()) << seq.status().ToString();
  return seq.ok() ? *seq : std::vector<Frame>{};
}

void WriteFrames(const std::vector<Frame>& frames, const std::string& dir) {
  std::filesystem::create_directories(dir);
  for (size_t t = 0; t < frames.size(); ++t) {
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%04zu.obj", t);
    ASSERT_TRUE(WriteFrame(frames[t], dir + name, WriteOptions{}).ok());
  }
}

double MaxVertexDistance(const Frame& a, const Frame& b) {
  double worst = 0;
  for (size_t v = 0; v < a.positions.size(); ++v) worst = std::max(worst, (a.positions[v] - b.positions[v]).norm());
  return worst;
}

// A small random mesh strip and smooth per-frame values, for the coder.
VertexCorrections RandomCorrections(uint32_t vertices, uint32_t frames, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 6);
  VertexCorrections k;
  k.vertex_count = vertices;
  k.frame_count = frames;
  for (uint32_t t = 0; t < frames; ++t) {
    k.steps.push_back({1e-3 * (1 + 0.01 * t), 1e-3 * (1 + 0.01 * t) * (t % 2 ? 2 : 1)});
    k.modes.push_back(static_cast<uint8_t>(t % 2));
  }
  std::vector<std::array<double, 3>> base(vertices);
  for (auto& b : base) b = {g(rng), g(rng), g(rng)};
  for (uint32_t t = 0; t < frames; ++t)
    for (uint32_t v = 0; v < vertices; ++v) {
      std::array<int32_t, 3> q;
      for (int c = 0; c < 3; ++c) q[c] = static_cast<int32_t>(std::lround(base[v][c] + 0.3 * t + g(rng) * 0.2));
      k.values.push_back(q);
    }
  k.values[5][1] = VertexCorrections::kMaxValue;  // the extremes survive
  k.values[6][2] = -VertexCorrections::kMaxValue;
  return k;
}

std::vector<Triangle> Strip(uint32_t vertices) {
  std::vector<Triangle> t;
  for (uint32_t v = 0; v + 2 < vertices; ++v) t.push_back({v, v + 1, v + 2});
  return t;
}

TEST(CorrectionCodec, RoundTripsExactlyAndReportsEachFramesBytes) {
  for (CorrectionCoding coding : {CorrectionCoding::kPerFrame, CorrectionCoding::kAdaptive}) {
    VertexCorrections k = RandomCorrections(300, 7, 3);
    k.coding = coding;
    const auto triangles = Strip(300);
    std::vector<size_t> frame_bytes;
    auto bytes = EncodeVertexCorrections(k, triangles, &frame_bytes);
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    ASSERT_EQ(frame_bytes.size(), 7u);
    size_t sum = 0;
    for (size_t b : frame_bytes) sum += b;
    EXPECT_LT(sum, bytes->size());
    EXPECT_GE(sum + 8, bytes->size()) << "the header is two varints";
    auto back = DecodeVertexCorrections(*bytes, triangles, coding);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->coding, coding);
    EXPECT_EQ(back->vertex_count, k.vertex_count);
    EXPECT_EQ(back->frame_count, k.frame_count);
    EXPECT_EQ(back->modes, k.modes);
    ASSERT_EQ(back->steps.size(), k.steps.size());
    for (size_t t = 0; t < k.steps.size(); ++t) {
      EXPECT_EQ(back->steps[t].normal, k.steps[t].normal);
      EXPECT_EQ(back->steps[t].tangent, k.steps[t].tangent);
    }
    EXPECT_TRUE(back->values == k.values);
  }
}

// EncodeVertexCorrections gives back its last payload for the same input
// (the encoder codes a segment twice): what it gives must be the payload of
// what it is asked, whatever came before, so changing one value, one step,
// the coding or the mesh is seen.
TEST(CorrectionCodec, ARememberedPayloadIsOnlyGivenForTheSameInput) {
  const VertexCorrections a = RandomCorrections(300, 5, 9);
  const auto strip = Strip(300);
  auto pa = EncodeVertexCorrections(a, strip);
  ASSERT_TRUE(pa.ok());
  auto check = [&](const VertexCorrections& k, const std::vector<Triangle>& triangles) {
    std::vector<size_t> frame_bytes;
    auto payload = EncodeVertexCorrections(k, triangles, &frame_bytes);
    ASSERT_TRUE(payload.ok());
    EXPECT_EQ(frame_bytes.size(), k.frame_count);
    auto back = DecodeVertexCorrections(*payload, triangles, k.coding);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_TRUE(back->values == k.values);
    EXPECT_EQ(back->steps[1].normal, k.steps[1].normal);
    EXPECT_EQ(back->modes, k.modes);
  };
  VertexCorrections b = a;
  b.values[1234][2] += 1;
  check(b, strip);
  check(b, strip);  // the same again: the remembered one
  VertexCorrections c = a;
  c.steps[1].normal *= 2;
  check(c, strip);
  VertexCorrections d = a;
  d.coding = CorrectionCoding::kPerFrame;
  check(d, strip);
  std::vector<Triangle> other = strip;
  std::swap(other[3][0], other[3][1]);  // the same vertices, other neighbours' order
  check(a, other);
  auto again = EncodeVertexCorrections(a, strip);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again, *pa) << "deterministic, remembered or not";
}

// CORA against CORR on what the encoder stores: values that mostly keep
// their last one and drift with their neighbours. The same values cost less
// once the models carry over the frames and the signs follow the neighbours.
TEST(CorrectionCodec, AdaptiveCodingCostsLessThanPerFrameModels) {
  const uint32_t n = 2000, frames = 12;
  VertexCorrections k;
  k.vertex_count = n;
  k.frame_count = frames;
  k.steps.assign(frames, {1e-3, 3e-3});
  k.modes.assign(frames, 0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (uint32_t t = 0; t < frames; ++t)
    for (uint32_t v = 0; v < n; ++v) {
      // A smooth field drifting over time, rounded: changes come in regions.
      const double x = 3 * std::sin(0.01 * v + 0.15 * t) + 0.3 * u(rng);
      k.values.push_back({int32_t(std::lround(x)), int32_t(std::lround(0.5 * x)), int32_t(std::lround(2 * x))});
    }
  const auto triangles = Strip(n);
  size_t bytes[2] = {0, 0};
  for (CorrectionCoding coding : {CorrectionCoding::kPerFrame, CorrectionCoding::kAdaptive}) {
    k.coding = coding;
    auto encoded = EncodeVertexCorrections(k, triangles);
    ASSERT_TRUE(encoded.ok());
    bytes[coding == CorrectionCoding::kAdaptive] = encoded->size();
    auto back = DecodeVertexCorrections(*encoded, triangles, coding);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_TRUE(back->values == k.values);
    auto misread = DecodeVertexCorrections(*encoded, triangles,
                                           coding == CorrectionCoding::kAdaptive ? CorrectionCoding::kPerFrame
                                                                                 : CorrectionCoding::kAdaptive);
    EXPECT_FALSE(misread.ok() && misread->values == k.values) << "the two codings are different streams";
  }
  std::cout << "[ corrections ] per-frame models " << bytes[0] << " B, adaptive " << bytes[1] << " B\n";
  EXPECT_LT(bytes[1], bytes[0] * 95 / 100);
}

TEST(CorrectionCodec, SmoothValuesCostFarLessThanTheirRange) {
  VertexCorrections k;
  k.vertex_count = 500;
  k.frame_count = 10;
  k.steps.assign(10, {1e-3, 1e-3});
  k.modes.assign(10, 0);
  for (uint32_t t = 0; t < 10; ++t)
    for (uint32_t v = 0; v < 500; ++v) k.values.push_back({int32_t(100 + v / 50), int32_t(-7), int32_t(t)});
  auto bytes = EncodeVertexCorrections(k, Strip(500));
  ASSERT_TRUE(bytes.ok());
  EXPECT_LT(bytes->size(), 500u * 10 * 3 / 8) << "under a third of a bit per value";
}

TEST(CorrectionCodec, RejectsEveryTruncationAndWrongMeshes) {
  for (CorrectionCoding coding : {CorrectionCoding::kPerFrame, CorrectionCoding::kAdaptive}) {
    VertexCorrections k = RandomCorrections(60, 3, 5);
    k.coding = coding;
    const auto triangles = Strip(60);
    auto bytes = EncodeVertexCorrections(k, triangles);
    ASSERT_TRUE(bytes.ok());
    for (size_t n = 0; n < bytes->size(); ++n)
      EXPECT_FALSE(DecodeVertexCorrections(std::string_view(*bytes).substr(0, n), triangles, coding).ok())
          << n << " bytes";
    EXPECT_FALSE(DecodeVertexCorrections(*bytes + std::string(1, '\0'), triangles, coding).ok()) << "a trailing byte";
    EXPECT_FALSE(DecodeVertexCorrections(*bytes, Strip(61), coding).ok()) << "triangles naming a vertex past the count";
    std::string count_changed = *bytes;
    count_changed[0] ^= 1;  // vertex_count 60 -> 61: the triangles no longer decide it
    EXPECT_FALSE(DecodeVertexCorrections(count_changed, triangles, coding).ok());
  }
}

TEST(CorrectionCodec, WriterRefusesWhatTheReaderWould) {
  VertexCorrections k = RandomCorrections(30, 2, 1);
  k.values.pop_back();
  EXPECT_FALSE(EncodeVertexCorrections(k, Strip(30)).ok()) << "values for fewer vertex-frames";
  k = RandomCorrections(30, 2, 1);
  k.steps[1].normal = 0;
  EXPECT_FALSE(EncodeVertexCorrections(k, Strip(30)).ok()) << "a zero step";
  k = RandomCorrections(30, 2, 1);
  k.values[3][0] = VertexCorrections::kMaxValue + 1;
  EXPECT_FALSE(EncodeVertexCorrections(k, Strip(30)).ok()) << "a value past 2^30";
}

// The size of the encoded corrections; they must decode to themselves.
size_t EncodedSizeAfterExactRoundTrip(const VertexCorrections& k, const std::vector<Triangle>& triangles) {
  auto encoded = EncodeVertexCorrections(k, triangles);
  EXPECT_TRUE(encoded.ok()) << encoded.status().ToString();
  if (!encoded.ok()) return 0;
  auto back = DecodeVertexCorrections(*encoded, triangles, k.coding);
  EXPECT_TRUE(back.ok() && back->values == k.values);
  return encoded->size();
}

// The quantiser keeps every component within max(slack, 1/2) steps of its
// target, and a larger slack leaves more values at their prediction.
TEST(CorrectionCodec, QuantiserStaysWithinItsSlackAndSticksMoreWithMore) {
  const uint32_t n = 400;
  const auto triangles = Strip(n);
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0, 1);
  std::vector<std::vector<std::array<double, 3>>> targets(5, std::vector<std::array<double, 3>>(n));
  for (uint32_t v = 0; v < n; ++v) {
    const double base = 20 * std::sin(v * 0.05);
    for (uint32_t t = 0; t < 5; ++t)
      for (int c = 0; c < 3; ++c) targets[t][v][c] = base + 0.2 * t + 0.6 * g(rng);
  }
  targets[2][7][1] = std::numeric_limits<double>::quiet_NaN();  // a vertex without a target
  size_t unchanged[2] = {0, 0}, bytes[2] = {0, 0};
  for (int i = 0; i < 2; ++i) {
    const double slack = i == 0 ? 0.5 : 1.5;
    VertexCorrections k;
    k.vertex_count = n;
    for (uint32_t t = 0; t < 5; ++t) {
      ASSERT_TRUE(AppendQuantizedFrame(&k, triangles, {1e-3, 2e-3}, targets[t], slack).ok());
      for (uint32_t v = 0; v < n; ++v)
        for (int c = 0; c < 3; ++c) {
          const double x = targets[t][v][c];
          const int32_t q = k.values[size_t{t} * n + v][c];
          if (std::isfinite(x)) {
            EXPECT_LE(std::fabs(q - x), std::max(slack, 0.5) + 1e-9) << t << " " << v << " " << c;
          }
          if (t > 0 && q == k.values[size_t{t - 1} * n + v][c]) ++unchanged[i];
        }
    }
    EXPECT_EQ(k.frame_count, 5u);
    ASSERT_EQ(k.modes.size(), 5u);
    bytes[i] = EncodedSizeAfterExactRoundTrip(k, triangles);
  }
  EXPECT_GT(unchanged[1], unchanged[0]);
  EXPECT_LT(bytes[1], bytes[0]);
}

// kPerVertex: each vertex's whole error (absolute, the three components
// together) stays within the radius of the per-component box's corner, a
// component may pass its own half-step, and more values keep their
// prediction than under kPerComponent, so the stream is smaller.
TEST(CorrectionCodec, PerVertexSlackKeepsTheVertexBoundAndSticksMore) {
  const uint32_t n = 400;
  const auto triangles = Strip(n);
  const CorrectionSteps steps{1e-3, 3e-3};
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 1);
  std::vector<std::vector<std::array<double, 3>>> targets(6, std::vector<std::array<double, 3>>(n));
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t t = 0; t < 6; ++t)
      for (int c = 0; c < 3; ++c) targets[t][v][c] = 8 * std::sin(v * 0.03 + c) + 0.3 * t + 0.4 * g(rng);
  targets[3][9][2] = std::numeric_limits<double>::quiet_NaN();  // falls back to the per-component rule
  const double radius = 0.5 * std::sqrt(2 * steps.tangent * steps.tangent + steps.normal * steps.normal);
  const double step[3] = {steps.tangent, steps.tangent, steps.normal};
  size_t unchanged[2] = {0, 0}, bytes[2] = {0, 0};
  bool beyond_half_step = false;
  for (int i = 0; i < 2; ++i) {
    const QuantiserSlack shape = i == 0 ? QuantiserSlack::kPerComponent : QuantiserSlack::kPerVertex;
    VertexCorrections k;
    k.vertex_count = n;
    for (uint32_t t = 0; t < 6; ++t) {
      ASSERT_TRUE(AppendQuantizedFrame(&k, triangles, steps, targets[t], 0.5, shape).ok());
      for (uint32_t v = 0; v < n; ++v) {
        double error2 = 0;
        bool finite = true;
        for (int c = 0; c < 3; ++c) {
          const double x = targets[t][v][c];
          const int32_t q = k.values[size_t{t} * n + v][c];
          if (!std::isfinite(x)) {
            finite = false;
            continue;
          }
          const double e = (q - x) * step[c];
          error2 += e * e;
          if (std::fabs(q - x) > 0.5 + 1e-9) beyond_half_step = beyond_half_step || i == 1;
          if (i == 0) {
            EXPECT_LE(std::fabs(q - x), 0.5 + 1e-9);
          }
          if (t > 0 && q == k.values[size_t{t - 1} * n + v][c]) ++unchanged[i];
        }
        if (finite) {
          EXPECT_LE(std::sqrt(error2), radius * (1 + 1e-9)) << t << " " << v;
        }
      }
    }
    bytes[i] = EncodedSizeAfterExactRoundTrip(k, triangles);
  }
  EXPECT_TRUE(beyond_half_step) << "the components share the bound, so some pass their own half-step";
  EXPECT_GT(unchanged[1], unchanged[0]);
  EXPECT_LT(bytes[1], bytes[0]);
}

TEST(Corrections, StepsMeetTheBoundTheyAreMadeFor) {
  for (double ratio : {0.5, 1.0, 2.0, 4.0}) {
    const CorrectionSteps s = StepsForBound(0.01, ratio);
    EXPECT_LE(BoundOfSteps(s), 0.01);
    EXPECT_GT(BoundOfSteps(s), 0.01 * (1 - 1e-5));
    EXPECT_NEAR(s.tangent / s.normal, ratio, 1e-12);
  }
}

TEST(Corrections, FramesAreOrthonormalWithTheNormalThird) {
  const Frame cube = test::MakeCube();
  SkinBinding binding;
  binding.vertices.resize(cube.positions.size());
  const CorrectionFrames frames = ComputeCorrectionFrames(cube, binding);
  ASSERT_EQ(frames.basis.size(), cube.positions.size());
  for (size_t v = 0; v < frames.basis.size(); ++v) {
    const Mat3& b = frames.basis[v];
    EXPECT_LT((b.transpose() * b - Mat3::Identity()).norm(), 1e-12);
    EXPECT_NEAR(b.determinant(), 1.0, 1e-12);
    // A cube corner's normal points out of the cube, along the diagonal.
    const Vec3 out = (cube.positions[v] - Vec3::Constant(0.5)).normalized();
    EXPECT_GT(b.col(2).dot(out), 0.5) << "vertex " << v;
    EXPECT_EQ(frames.node[v], kInvalidIndex) << "no influence: the world frame";
  }
}

// The bound, on the decoded output: every vertex of every decoded frame is
// within E % of the frame's diagonal of its input vertex, and the surface
// distance (amrg-eval's Hausdorff) is too; the encoder's own measurement is
// what the decoder gives; a tighter bound costs more and errs less.
// Both shapes of the quantiser's slack (per component, per vertex).
class EveryDecodedFrame : public ::testing::TestWithParam<bool> {};

TEST_P(EveryDecodedFrame, IsWithinTheBound) {
  TempDir dir;
  const std::vector<Frame> frames = Figure(6);
  WriteFrames(frames, dir.File("frames"));
  size_t previous_bytes = 0;
  for (double bound : {1.0, 0.1, 0.02}) {
    EncoderOptions options;
    options.max_error_pct = bound;
    options.correction_slack_per_vertex = GetParam();
    EncodeReport report;
    auto bytes = EncodeToBytes(dir.File("frames"), options, &report);
    ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
    EXPECT_GT(bytes->size(), previous_bytes) << "bound " << bound << ": a tighter bound costs more";
    previous_bytes = bytes->size();
    auto seq = ReadContainer(*bytes);
    ASSERT_TRUE(seq.ok()) << seq.status().ToString();
    ASSERT_TRUE(seq->segments[0].corrections.has_value());
    ASSERT_TRUE(BindSegments(*seq).ok());
    ASSERT_EQ(report.frame_quality.size(), frames.size());
    for (uint32_t t = 0; t < frames.size(); ++t) {
      auto decoded = DecodeFrame(*seq, t, ReconstructMethod::kSkin);
      ASSERT_TRUE(decoded.ok()) << decoded.status().ToString();
      const double diag = BoundingBoxDiagonal(frames[t].positions);
      const double worst = MaxVertexDistance(frames[t], *decoded);
      EXPECT_LE(worst, bound / 100 * diag) << "bound " << bound << " %, frame " << t;
      EXPECT_NEAR(report.frame_quality[t].max_error_pct, 100 * worst / diag, 1e-9)
          << "the encoder measured what the decoder gives";
      EXPECT_GT(report.frame_quality[t].correction_bytes, 0u);
      EvalOptions eval;
      eval.samples = 20000;
      auto error = CompareFrames(frames[t], *decoded, eval);
      ASSERT_TRUE(error.ok());
      EXPECT_LE(error->hausdorff_pct, bound) << "surface distance, both directions";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Corrections, EveryDecodedFrame, ::testing::Bool(),
                         [](const ::testing::TestParamInfo<bool>& param) {
                           return param.param ? std::string("SlackPerVertex") : std::string("SlackPerComponent");
                         });

// Frames of the figure exported with a seam: every vertex that the first
// half of the faces shares with the second is duplicated, the second half
// using the copy (as a UV seam in a glTF export), the copy at the same
// position in every frame; `part` moves the copies by that share of the
// diagonal in the frames after the first (a mesh that tears there).
std::vector<Frame> FigureWithSeam(int frames, double part = 0) {
  std::vector<Frame> seq = Figure(frames);
  if (seq.empty()) return seq;
  const size_t half = seq[0].triangles.size() / 2;
  std::vector<char> in_first(seq[0].positions.size(), 0);
  for (size_t f = 0; f < half; ++f)
    for (uint32_t v : seq[0].triangles[f]) in_first[v] = 1;
  std::vector<uint32_t> copy_of(seq[0].positions.size(), kInvalidIndex);
  uint32_t next = static_cast<uint32_t>(seq[0].positions.size());
  for (size_t f = half; f < seq[0].triangles.size(); ++f)
    for (uint32_t v : seq[0].triangles[f])
      if (in_first[v] && copy_of[v] == kInvalidIndex) copy_of[v] = next++;
  for (size_t t = 0; t < seq.size(); ++t) {
    Frame& frame = seq[t];
    const double shift = t == 0 ? 0.0 : part * BoundingBoxDiagonal(frame.positions);
    frame.positions.resize(next);
    for (uint32_t v = 0; v < copy_of.size(); ++v)
      if (copy_of[v] != kInvalidIndex) frame.positions[copy_of[v]] = frame.positions[v] + Vec3(shift, 0, 0);
    if (frame.has_colors()) frame.colors.resize(next);
    for (size_t f = half; f < frame.triangles.size(); ++f)
      for (uint32_t& v : frame.triangles[f])
        if (v < copy_of.size() && copy_of[v] != kInvalidIndex) v = copy_of[v];
  }
  return seq;
}

// A consistent segment whose input duplicates vertices (a UV seam) welds its
// copies (CORW at level 0): each copy is quantised within the bound of the
// same input point, so their mean is too, and the decoded copies are one
// point, bit for bit, in every frame; without the weld the same values
// leave them apart (a crack). Where the copies part after the first frame,
// their mean would leave the bound: not welded (CORA), still within it.
TEST(WeldedCorrections, ConsistentCopiesOfAnInputVertexDecodeToOnePointWithinTheBound) {
  for (double part : {0.0, 0.05}) {
    TempDir dir;
    const std::vector<Frame> frames = FigureWithSeam(5, part);
    ASSERT_FALSE(frames.empty());
    ASSERT_GT(frames[0].positions.size(), Figure(1)[0].positions.size()) << "the seam has copies";
    WriteFrames(frames, dir.File("frames"));
    for (double bound : {1.0, 0.2}) {
      EncoderOptions options;
      options.max_error_pct = bound;
      EncodeReport report;
      auto bytes = EncodeToBytes(dir.File("frames"), options, &report);
      ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
      auto seq = ReadContainer(*bytes);
      ASSERT_TRUE(seq.ok() && BindSegments(*seq).ok());
      ASSERT_EQ(seq->segments.size(), 1u);
      const EncodedSegment& seg = seq->segments[0];
      ASSERT_TRUE(seg.corrections.has_value());
      const bool welded = part == 0;
      EXPECT_EQ(seg.welded_corrections, welded) << "part " << part << ", bound " << bound;
      EXPECT_EQ(test::CountChunks(*bytes, "CORW"), welded ? 1u : 0u);
      EncodedSequence open = *seq;
      open.segments[0].welded_corrections = false;
      const auto groups = CoincidentVertexGroups(seg.base_mesh.mesh.positions);
      ASSERT_FALSE(groups.empty());
      size_t apart = 0;
      for (uint32_t t = 0; t < frames.size(); ++t) {
        auto decoded = DecodeFrame(*seq, t, ReconstructMethod::kSkin);
        auto unwelded = DecodeFrame(open, t, ReconstructMethod::kSkin);
        ASSERT_TRUE(decoded.ok() && unwelded.ok());
        const double diag = BoundingBoxDiagonal(frames[t].positions);
        const double worst = MaxVertexDistance(frames[t], *decoded);
        EXPECT_LE(worst, bound / 100 * diag) << "part " << part << ", bound " << bound << " %, frame " << t;
        EXPECT_NEAR(report.frame_quality[t].max_error_pct, 100 * worst / diag, 1e-9)
            << "the encoder measured what the decoder gives";
        for (const auto& group : groups)
          for (uint32_t v : group) {
            if (welded) {
              EXPECT_EQ(decoded->positions[v], decoded->positions[group[0]]) << "frame " << t << ", vertex " << v;
            }
            apart += unwelded->positions[v] != unwelded->positions[group[0]];
          }
      }
      if (welded) {
        EXPECT_GT(apart, 0u) << "the copies meet without the weld too: the test cannot tell";
      }
    }
  }
}

// EncoderOptions::store_binding stores the binding the decoder would derive
// (SKIN instead of SKNP or nothing): the same decoded frames bit for bit, on
// a consistent and on a remeshed figure, in a larger file.
TEST(StoredBinding, DecodesTheSameFramesAsTheDerivedOne) {
  for (bool remesh : {false, true}) {
    TempDir dir;
    const std::vector<Frame> frames = Figure(4, 3, remesh);
    ASSERT_FALSE(frames.empty());
    WriteFrames(frames, dir.File("frames"));
    EncoderOptions derived;
    derived.max_error_pct = remesh ? 1.0 : 0.2;
    derived.restart_where_bound_missed = false;  // tracked segments of several nodes on the remeshed figure
    EncoderOptions stored = derived;
    stored.store_binding = true;
    auto a = EncodeToBytes(dir.File("frames"), derived);
    auto b = EncodeToBytes(dir.File("frames"), stored);
    ASSERT_TRUE(a.ok() && b.ok()) << a.status().ToString() << " " << b.status().ToString();
    EXPECT_EQ(test::CountChunks(*a, "SKIN"), 0u) << "remesh " << remesh;
    EXPECT_GT(test::CountChunks(*b, "SKIN"), 0u) << "remesh " << remesh;
    EXPECT_EQ(test::CountChunks(*b, "SKNP"), 0u) << "a stored binding needs no parameters";
    EXPECT_GT(b->size(), a->size());
    auto sa = ReadContainer(*a);
    auto sb = ReadContainer(*b);
    ASSERT_TRUE(sa.ok() && sb.ok() && BindSegments(*sa).ok() && BindSegments(*sb).ok());
    ASSERT_EQ(sa->frame_count, sb->frame_count);
    for (uint32_t t = 0; t < sa->frame_count; ++t) {
      auto fa = DecodeFrame(*sa, t, ReconstructMethod::kSkin);
      auto fb = DecodeFrame(*sb, t, ReconstructMethod::kSkin);
      ASSERT_TRUE(fa.ok() && fb.ok());
      EXPECT_EQ(fa->positions, fb->positions) << "remesh " << remesh << ", frame " << t;
    }
  }
}

// The default quantiser follows the bound (docs/RECONSTRUCTION.md): from
// 0.25 % on stickiness 2 and tangent steps 3 normal steps, below 1 and 2;
// the same bytes as asking for them, and not those of the other setting.
TEST(Corrections, DefaultQuantiserFollowsTheBound) {
  TempDir dir;
  WriteFrames(Figure(4), dir.File("frames"));
  struct Case {
    double bound, lambda, ratio;
  };
  for (const Case& c : {Case{0.5, 2.0, 3.0}, Case{0.25, 2.0, 3.0}, Case{0.1, 1.0, 2.0}}) {
    EncoderOptions by_bound, explicit_setting, other;
    by_bound.max_error_pct = explicit_setting.max_error_pct = other.max_error_pct = c.bound;
    explicit_setting.correction_stickiness = c.lambda;
    explicit_setting.tangent_step_ratio = c.ratio;
    other.correction_stickiness = 3.0 - c.lambda;
    other.tangent_step_ratio = 5.0 - c.ratio;
    auto a = EncodeToBytes(dir.File("frames"), by_bound), b = EncodeToBytes(dir.File("frames"), explicit_setting),
         o = EncodeToBytes(dir.File("frames"), other);
    ASSERT_TRUE(a.ok() && b.ok() && o.ok());
    EXPECT_TRUE(*a == *b) << "E " << c.bound << ": the default is lambda " << c.lambda << ", ratio " << c.ratio;
    EXPECT_FALSE(*a == *o) << "E " << c.bound << ": and not the other setting";
  }
  EncoderOptions bad;
  bad.correction_stickiness = 0.5;
  EXPECT_FALSE(EncodeToBytes(dir.File("frames"), bad).ok()) << "stickiness 0 or 1..16";
  bad = EncoderOptions{};
  bad.tangent_step_ratio = 0.05;
  EXPECT_FALSE(EncodeToBytes(dir.File("frames"), bad).ok()) << "ratio 0 or 0.1..10";
}

TEST(Corrections, PoseOnlyStoresNoneAndDecodesThePoseLayer) {
  TempDir dir;
  const std::vector<Frame> frames = Figure(4);
  WriteFrames(frames, dir.File("frames"));
  EncoderOptions pose_only;
  pose_only.pose_only = true;
  EncodeReport pose_report;
  auto small = EncodeToBytes(dir.File("frames"), pose_only, &pose_report);
  auto full = EncodeToBytes(dir.File("frames"), EncoderOptions{});
  ASSERT_TRUE(small.ok() && full.ok());
  auto pose_seq = ReadContainer(*small);
  ASSERT_TRUE(pose_seq.ok());
  EXPECT_FALSE(pose_seq->segments[0].corrections.has_value());
  EXPECT_EQ(pose_report.bytes_corrections, 0u);
  EXPECT_GE(pose_report.frame_quality[3].max_error_pct, 0) << "pose-only frames are measured too";
  auto seq = ReadContainer(*full);
  ASSERT_TRUE(seq.ok());
  ASSERT_TRUE(BindSegments(*seq).ok());
  const EncodedSegment& s = seq->segments[0];
  std::vector<Vec3> skinned;
  ASSERT_TRUE(Reconstruct(s, 3, ReconstructMethod::kSkin, skinned).ok());
  auto pose = DecodeFrame(*seq, 3, ReconstructMethod::kSkin, /*pose_only=*/true);
  auto corrected = DecodeFrame(*seq, 3, ReconstructMethod::kSkin);
  ASSERT_TRUE(pose.ok() && corrected.ok());
  EXPECT_TRUE(pose->positions == skinned);
  EXPECT_GT(MaxVertexDistance(*pose, *corrected), 0);
}

// A 1.1 reader keeps CORR as an unknown chunk and decodes the pose layer:
// the file without the chunk is a valid file of the same frames.
TEST(Corrections, TheFileWithoutItsCorrChunkIsThePoseLayer) {
  TempDir dir;
  WriteFrames(Figure(3), dir.File("frames"));
  auto seq = EncodeFrames(dir.File("frames"), EncoderOptions{});
  ASSERT_TRUE(seq.ok());
  EncodedSequence stripped = *seq;
  stripped.segments[0].corrections.reset();
  auto a = WriteContainer(*seq), b = WriteContainer(stripped);
  ASSERT_TRUE(a.ok() && b.ok());
  auto chunks = ListChunks(*a);
  ASSERT_TRUE(chunks.ok());
  size_t corr = 0, trck = 0;
  for (size_t i = 0; i < chunks->size(); ++i) {
    if ((*chunks)[i].type == "CORA") corr = i;  // CORR before 1.5
    if ((*chunks)[i].type == "TRCK") trck = i;
  }
  ASSERT_GT(corr, 0u);
  EXPECT_EQ(corr, trck + 1) << "the corrections follow the tracks";
  EXPECT_EQ(a->size() - b->size(), (*chunks)[corr].length + 12u) << "the only difference is the chunk";
  auto back = ReadContainer(*a);
  ASSERT_TRUE(back.ok());
  EXPECT_TRUE(Equal(*seq, *back));
}

// A directory holding a cube and then a dancer (two takes): the tracker must
// not deform the cube into the figure; the area change starts a segment.
TEST(SceneCut, ACubeThenAFigureAreTwoSegments) {
  TempDir dir;
  std::vector<Frame> frames = {test::MakeCube(1.5)};
  for (Frame& f : Figure(3, 2, /*remesh=*/true)) frames.push_back(std::move(f));
  WriteFrames(frames, dir.File("frames"));
  EncodeReport report;
  auto seq = EncodeFrames(dir.File("frames"), EncoderOptions{}, &report);
  ASSERT_TRUE(seq.ok()) << seq.status().ToString();
  EXPECT_EQ(report.shape_cuts, 1u);
  ASSERT_GE(seq->segments.size(), 2u);
  EXPECT_EQ(seq->segments[0].frame_count, 1u) << "the cube is a segment of its own";
  EXPECT_EQ(seq->segments[1].first_frame, 1u);
  ASSERT_TRUE(BindSegments(*seq).ok());
  auto decoded = DecodeFrame(*seq, 2, ReconstructMethod::kSkin);
  ASSERT_TRUE(decoded.ok());
  EvalOptions eval;
  eval.samples = 5000;
  auto error = CompareFrames(frames[2], *decoded, eval);
  ASSERT_TRUE(error.ok());
  EXPECT_LT(error->hausdorff_pct, 10.0) << "the figure comes from the figure's base, not from the cube";
  EXPECT_GE(report.frame_quality[2].max_error_pct, 0) << "measured";
  EXPECT_TRUE(report.frame_quality[2].sampled || report.frame_quality[2].keyframe);
}

}  // namespace
}  // namespace amrg

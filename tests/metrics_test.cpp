// Stage 8 metrics: analytic cases, agreement with brute force, determinism,
// sequence aggregates, seams and jitter.
#include "amrg/metrics.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "amrg/io.h"
#include "amrg/shapes.h"

namespace amrg {
namespace {

// An n x n grid of the unit square in the plane z = z0, normal +Z.
Frame MakeSquare(int n, double z0 = 0.0) {
  Frame f;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) f.positions.emplace_back(double(i) / n, double(j) / n, z0);
  auto id = [n](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      f.triangles.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      f.triangles.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return f;
}

// `f` with one more triangle, on three new vertices.
Frame WithTriangle(Frame f, const Vec3& a, const Vec3& b, const Vec3& c) {
  const uint32_t n = static_cast<uint32_t>(f.positions.size());
  f.positions.insert(f.positions.end(), {a, b, c});
  f.triangles.push_back({n, n + 1, n + 2});
  return f;
}

Frame Translated(Frame f, const Vec3& d) {
  for (Vec3& p : f.positions) p += d;
  return f;
}

// Random small triangle soup in the unit cube.
Frame RandomSoup(int triangles, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Frame f;
  for (int t = 0; t < triangles; ++t) {
    const Vec3 c(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k)
      f.positions.push_back(c + 0.2 * Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5));
    const uint32_t b = static_cast<uint32_t>(3 * t);
    f.triangles.push_back({b, b + 1, b + 2});
  }
  return f;
}

EvalOptions Options(size_t samples = 20000) {
  EvalOptions o;
  o.samples = samples;
  return o;
}

TEST(ClosestPointOnTriangle, IsInTriangleAndNoGridPointIsCloser) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int it = 0; it < 200; ++it) {
    const Vec3 a(u(rng), u(rng), u(rng)), b(u(rng), u(rng), u(rng)), c(u(rng), u(rng), u(rng));
    const Vec3 p = 2.0 * Vec3(u(rng), u(rng), u(rng));
    const Vec3 q = ClosestPointOnTriangle(p, a, b, c);
    const double dq = (q - p).squaredNorm();
    // q lies in the triangle: its barycentric coordinates are in [0, 1].
    const Vec3 n = (b - a).cross(c - a);
    EXPECT_NEAR((q - a).dot(n), 0.0, 1e-12);
    const double wa = (b - q).cross(c - q).dot(n) / n.squaredNorm();
    const double wb = (c - q).cross(a - q).dot(n) / n.squaredNorm();
    EXPECT_GE(wa, -1e-9);
    EXPECT_GE(wb, -1e-9);
    EXPECT_GE(1.0 - wa - wb, -1e-9);
    for (int i = 0; i <= 40; ++i)
      for (int j = 0; i + j <= 40; ++j) {
        const Vec3 g = a + (b - a) * (i / 40.0) + (c - a) * (j / 40.0);
        EXPECT_LE(dq, (g - p).squaredNorm() + 1e-12);
      }
  }
}

TEST(SurfaceDistance, AgreesWithBruteForceToRoundoff) {
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    const Frame soup = RandomSoup(60, seed);
    auto tree = SurfaceDistance::Build(soup.positions, soup.triangles);
    ASSERT_TRUE(tree.ok()) << tree.status().ToString();
    std::mt19937 rng(seed + 100);
    std::uniform_real_distribution<double> u(-0.5, 1.5);
    for (int q = 0; q < 2000; ++q) {
      const Vec3 p(u(rng), u(rng), u(rng));
      double best = std::numeric_limits<double>::infinity();
      for (const Triangle& t : soup.triangles) {
        const Vec3 c = ClosestPointOnTriangle(p, soup.positions[t[0]], soup.positions[t[1]],
                                              soup.positions[t[2]]);
        best = std::min(best, (c - p).squaredNorm());
      }
      const SurfaceDistance::Closest got = tree->Query(p);
      EXPECT_NEAR(got.squared_distance, best, 1e-12 * std::max(best, 1e-3));
      ASSERT_LT(got.triangle, soup.triangles.size());
      const Triangle& t = soup.triangles[got.triangle];
      const Vec3 c = ClosestPointOnTriangle(p, soup.positions[t[0]], soup.positions[t[1]],
                                            soup.positions[t[2]]);
      EXPECT_NEAR((c - p).squaredNorm(), best, 1e-12 * std::max(best, 1e-3));
    }
  }
}

// A tree of thousands of triangles (many levels), with copies of one
// triangle (centroids that no split separates) and zero-area triangles (left
// out), against brute force: unhinted, hinted by the answer before (a near
// bound) and hinted by a far point's answer (a loose one).
TEST(SurfaceDistance, DeepTreesAndHintsAgreeWithBruteForce) {
  Frame soup = RandomSoup(3000, 9);
  for (int k = 0; k < 40; ++k) soup.triangles.push_back(soup.triangles[5]);
  const uint32_t b = static_cast<uint32_t>(soup.positions.size());
  soup.positions.insert(soup.positions.end(), {Vec3(0.5, 0.5, 0.5), Vec3(0.6, 0.5, 0.5), Vec3(0.7, 0.5, 0.5)});
  const uint32_t degenerate = static_cast<uint32_t>(soup.triangles.size());
  soup.triangles.push_back({b, b + 1, b + 2});
  auto tree = SurfaceDistance::Build(soup.positions, soup.triangles);
  ASSERT_TRUE(tree.ok()) << tree.status().ToString();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  SurfaceDistance::Closest previous = tree->Query(Vec3(0, 0, 0));
  const SurfaceDistance::Closest far = tree->Query(Vec3(5, -5, 5));
  for (int q = 0; q < 1500; ++q) {
    // Half the points near the one before, as the encoder asks.
    const Vec3 p = q % 2 ? Vec3(previous.point + 0.01 * Vec3(u(rng), u(rng), u(rng))) : Vec3(u(rng), u(rng), u(rng));
    double best = std::numeric_limits<double>::infinity();
    for (uint32_t f = 0; f < degenerate; ++f) {
      const Triangle& t = soup.triangles[f];
      best = std::min(best, (ClosestPointOnTriangle(p, soup.positions[t[0]], soup.positions[t[1]],
                                                    soup.positions[t[2]]) - p).squaredNorm());
    }
    for (const SurfaceDistance::Closest& got : {tree->Query(p), tree->Query(p, previous), tree->Query(p, far)}) {
      ASSERT_LT(got.triangle, degenerate);
      EXPECT_NEAR(got.squared_distance, best, 1e-12 * std::max(best, 1e-3));
      EXPECT_NEAR((got.point - p).squaredNorm(), got.squared_distance, 1e-15);
      const Triangle& t = soup.triangles[got.triangle];
      EXPECT_NEAR((ClosestPointOnTriangle(p, soup.positions[t[0]], soup.positions[t[1]], soup.positions[t[2]]) -
                   got.point).norm(), 0.0, 1e-12);
    }
    // With a floor: exact beyond it, some surface point within it below.
    for (double floor : {0.25 * best, best, 4.0 * best}) {
      const SurfaceDistance::Closest got = tree->QueryBeyond(p, previous, floor);
      ASSERT_LT(got.triangle, degenerate);
      if (best > floor) {
        EXPECT_NEAR(got.squared_distance, best, 1e-12 * std::max(best, 1e-3)) << "beyond the floor: exact";
      } else {
        EXPECT_LE(got.squared_distance, floor) << "within the floor: a point within it";
        EXPECT_GE(got.squared_distance, best * (1 - 1e-12));
      }
    }
    previous = tree->Query(p);
  }
}

// MatchedVertexBound: the largest vertex move bounds the surface distance
// when the faces correspond; it refuses where they do not, where a vertex
// has no match, and where a face collapsed to a segment that no face with
// area holds (the metrics leave zero-area faces out, so what maps onto it
// would be uncovered).
TEST(MatchedVertexBound, BoundsTheSurfaceOnlyWhereTheFacesCorrespond) {
  // Two triangles sharing the edge 1-2, a unit square folded a little.
  Frame input;
  input.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0.2)};
  input.triangles = {{0, 1, 2}, {1, 3, 2}};
  // Decoded: moved by at most 0.01, reordered, vertex 2 split in two copies.
  Frame decoded;
  decoded.positions = {Vec3(1, 1.01, 0.2), Vec3(0, 1, 0.005), Vec3(0.005, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0.005)};
  decoded.triangles = {{2, 3, 1}, {3, 0, 4}};
  const auto bound = MatchedVertexBound(input, decoded, 0.05);
  ASSERT_TRUE(bound.has_value());
  EXPECT_NEAR(*bound, 0.01, 1e-12);
  EvalOptions eval;
  eval.samples = 20000;
  eval.vertices_in_hausdorff = true;
  auto error = CompareFrames(input, decoded, eval);
  ASSERT_TRUE(error.ok());
  EXPECT_LE(error->hausdorff_pct / 100 * error->diagonal, *bound + 1e-12);

  Frame other_faces = decoded;
  other_faces.triangles = {{2, 3, 1}, {3, 0, 2}};  // a face the input does not have
  EXPECT_FALSE(MatchedVertexBound(input, other_faces, 0.05).has_value());
  EXPECT_FALSE(MatchedVertexBound(input, decoded, 0.004).has_value()) << "vertex 0 moved 0.005: no match";

  // A thin face whose far corner the grid puts on the opposite edge: it
  // collapses to a segment. With faces across each of its edges, the
  // segment lies on them; alone (its neighbours removed on both sides),
  // what maps onto it is uncovered.
  Frame sliver;
  sliver.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 0.004, 0), Vec3(0.5, -1, 0), Vec3(0.5, 1, 0)};
  sliver.triangles = {{0, 1, 2}, {0, 3, 1}, {1, 4, 2}, {2, 4, 0}};
  Frame collapsed = sliver;
  collapsed.positions[2] = Vec3(0.5, 0, 0);
  EXPECT_TRUE(MatchedVertexBound(sliver, collapsed, 0.01).has_value()) << "the segment lies on its neighbours";
  sliver.triangles = collapsed.triangles = {{0, 1, 2}, {0, 3, 1}};
  EXPECT_FALSE(MatchedVertexBound(sliver, collapsed, 0.01).has_value()) << "edges 1-2 and 2-0 are no face's edges (the check is conservative)";
  EXPECT_FALSE(MatchedVertexBound(sliver, collapsed, 0.01).has_value()) << "nothing with area holds the segment";
}

TEST(SurfaceDistance, RejectsMeshWithoutArea) {
  Frame f;
  f.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0)};
  f.triangles = {{0, 1, 2}};
  EXPECT_FALSE(SurfaceDistance::Build(f.positions, f.triangles).ok());
  f.positions[1].x() = std::nan("");
  EXPECT_EQ(SurfaceDistance::Build(f.positions, f.triangles).status().code(),
            StatusCode::kInvalidData);
}

TEST(SampleSurface, DeterministicFromSeed) {
  const Frame sphere = MakeIcosphere(2);
  const auto a = SampleSurface(sphere.positions, sphere.triangles, 5000, 42);
  const auto b = SampleSurface(sphere.positions, sphere.triangles, 5000, 42);
  const auto c = SampleSurface(sphere.positions, sphere.triangles, 5000, 43);
  ASSERT_EQ(a.size(), 5000u);
  size_t differ = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].position, b[k].position);
    EXPECT_EQ(a[k].triangle, b[k].triangle);
    if (a[k].position != c[k].position) ++differ;
  }
  EXPECT_GT(differ, 4900u);
}

TEST(SampleSurface, CountsFollowAreaAndPointsLieOnTheirTriangle) {
  Frame f;
  // Two triangles with areas 1 and 3 (stratified: counts within 1 of N·A/ΣA).
  f.positions = {Vec3(0, 0, 0), Vec3(2, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 5), Vec3(6, 0, 5),
                 Vec3(0, 1, 5)};
  f.triangles = {{0, 1, 2}, {3, 4, 5}};
  const size_t n = 10001;
  const auto s = SampleSurface(f.positions, f.triangles, n, 1);
  size_t first = 0;
  for (const SurfaceSample& p : s) {
    if (p.triangle == 0) {
      ++first;
      EXPECT_DOUBLE_EQ(p.position.z(), 0.0);
      EXPECT_LE(p.position.x() / 2.0 + p.position.y(), 1.0 + 1e-12);
    } else {
      EXPECT_DOUBLE_EQ(p.position.z(), 5.0);
      EXPECT_LE(p.position.x() / 6.0 + p.position.y(), 1.0 + 1e-12);
    }
    EXPECT_GE(p.position.x(), 0.0);
    EXPECT_GE(p.position.y(), 0.0);
    EXPECT_EQ(p.normal, Vec3(0, 0, 1));
  }
  EXPECT_NEAR(static_cast<double>(first), n / 4.0, 1.0);
}

TEST(CompareFrames, IdenticalMeshesHaveZeroErrorAndCappedPsnr) {
  const Frame sphere = MakeIcosphere(3);
  auto fe = CompareFrames(sphere, sphere, Options());
  ASSERT_TRUE(fe.ok()) << fe.status().ToString();
  EXPECT_EQ(fe->hausdorff_pct, 0.0);
  EXPECT_EQ(fe->rms_pct, 0.0);
  EXPECT_EQ(fe->mean_pct, 0.0);
  EXPECT_EQ(fe->overlap, 0.0);
  EXPECT_EQ(fe->d1_psnr_db, kPsnrCapDb);
  EXPECT_EQ(fe->d2_psnr_db, kPsnrCapDb);
}

TEST(CompareFrames, SquareTranslatedAlongItsNormal) {
  const Frame a = MakeSquare(8);
  const double d = 0.02;
  const Frame b = Translated(a, Vec3(0, 0, d));
  const double diag = std::sqrt(2.0);
  auto fe = CompareFrames(a, b, Options());
  ASSERT_TRUE(fe.ok()) << fe.status().ToString();
  EXPECT_NEAR(fe->diagonal, diag, 1e-15);
  const double pct = 100.0 * d / diag;
  EXPECT_NEAR(fe->hausdorff_pct, pct, 1e-9);
  EXPECT_NEAR(fe->rms_pct, pct, 1e-9);
  EXPECT_NEAR(fe->mean_pct, pct, 1e-9);
  EXPECT_NEAR(fe->original_to_decoded.hausdorff, d, 1e-12);
  EXPECT_NEAR(fe->decoded_to_original.hausdorff, d, 1e-12);
  // Same sampling pattern, shifted: each sample's nearest is its twin.
  EXPECT_NEAR(fe->d1_psnr_db, 10 * std::log10(diag * diag / (d * d)), 1e-6);
  EXPECT_NEAR(fe->d2_psnr_db, fe->d1_psnr_db, 1e-6);
  // Overlap: every sample is beyond tau when tau·diag < d, none when > d.
  EvalOptions lo = Options(), hi = Options();
  lo.tau = 0.9 * d / diag;
  hi.tau = 1.1 * d / diag;
  EXPECT_EQ(CompareFrames(a, b, lo)->overlap, 1.0);
  EXPECT_EQ(CompareFrames(a, b, hi)->overlap, 0.0);
}

TEST(CompareFrames, SphereOffsetRadially) {
  const Frame a = MakeIcosphere(4);  // radius 1
  const double d = 0.01;
  Frame b = a;
  for (Vec3& p : b.positions) p *= 1.0 + d;
  auto fe = CompareFrames(a, b, Options(50000));
  ASSERT_TRUE(fe.ok()) << fe.status().ToString();
  // Faces of the scaled polyhedron are parallel, at d · (plane distance of the
  // face) ∈ [0.99 d, d] for this subdivision.
  const double diag = fe->diagonal;
  EXPECT_LE(fe->hausdorff_pct, 100.0 * d * (1.0 + 1e-6) / diag);
  EXPECT_GE(fe->hausdorff_pct, 100.0 * 0.99 * d / diag);
  EXPECT_GE(fe->rms_pct, 100.0 * 0.99 * d / diag);
  EvalOptions lo = Options(50000), hi = Options(50000);
  lo.tau = 0.98 * d / diag;
  hi.tau = 1.02 * d / diag;
  EXPECT_EQ(CompareFrames(a, b, lo)->overlap, 1.0);
  EXPECT_EQ(CompareFrames(a, b, hi)->overlap, 0.0);
}

TEST(CompareFrames, OneSidedDefectIsSymmetrisedByTheLargerSide) {
  // Decoded = original plus a far-away extra triangle: only the decoded →
  // original direction sees it, and the symmetric Hausdorff is that side's.
  Frame a = MakeSquare(4);
  Frame b = WithTriangle(a, Vec3(0.5, 0.5, 0.3), Vec3(0.6, 0.5, 0.3), Vec3(0.5, 0.6, 0.3));
  auto fe = CompareFrames(a, b, Options());
  ASSERT_TRUE(fe.ok());
  EXPECT_EQ(fe->original_to_decoded.hausdorff, 0.0);  // below the rounding floor
  EXPECT_NEAR(fe->decoded_to_original.hausdorff, 0.3, 1e-12);
  EXPECT_NEAR(fe->hausdorff_pct, 100.0 * 0.3 / std::sqrt(2.0), 1e-9);
  EXPECT_GT(fe->overlap, 0.0);
  EXPECT_LT(fe->overlap, 0.01);
}

// A spike one vertex wide, a sliver, a triangle bridging a step: too small for 50
// samples, found by the encoder's measure (vertices_in_hausdorff).
TEST(CompareFrames, VerticesAndInteriorPointsCatchWhatFewSamplesMiss) {
  const Frame a = MakeSquare(40);  // the unit square, 40 x 40 cells
  Frame spike = a;
  spike.positions[20 * 41 + 20].z() = 0.2;
  // One thin triangle standing 0.3 up from the square.
  const Frame sliver = WithTriangle(a, Vec3(0.30, 0.30, 0.0), Vec3(0.31, 0.30, 0.0), Vec3(0.305, 0.30, 0.3));
  const double diagonal = std::sqrt(2.0);
  EvalOptions few = Options(50);
  EvalOptions with_vertices = few;
  with_vertices.vertices_in_hausdorff = true;
  for (const auto& [decoded, worst] : {std::pair<const Frame&, double>{spike, 0.2},
                                       std::pair<const Frame&, double>{sliver, 0.3}}) {
    auto sampled = CompareFrames(a, decoded, few);
    auto checked = CompareFrames(a, decoded, with_vertices);
    ASSERT_TRUE(sampled.ok() && checked.ok());
    EXPECT_LT(sampled->hausdorff_pct, 0.5 * 100.0 * worst / diagonal) << "50 samples see little of it";
    EXPECT_NEAR(checked->hausdorff_pct, 100.0 * worst / diagonal, 1e-9) << "its vertex";
    EXPECT_EQ(checked->rms_pct, sampled->rms_pct) << "the samples' alone";
  }
  // A sliver from the square up to a ledge 0.1 above it, every vertex on the
  // original: its centroid is a third of the way up, 0.1/3 from both, the
  // midpoints of its long edges halfway, 0.05 from both (the true largest).
  Frame ledge = a;
  const uint32_t m = static_cast<uint32_t>(ledge.positions.size());
  for (double y : {0.29, 0.31})
    for (double x : {0.295, 0.315}) ledge.positions.push_back(Vec3(x, y, 0.1));
  ledge.triangles.push_back({m, m + 1, m + 3});
  ledge.triangles.push_back({m, m + 3, m + 2});
  const Frame bridged = WithTriangle(ledge, Vec3(0.300, 0.30, 0.0), Vec3(0.302, 0.30, 0.0), Vec3(0.301, 0.30, 0.1));
  auto sampled = CompareFrames(ledge, bridged, few);
  auto checked = CompareFrames(ledge, bridged, with_vertices);
  ASSERT_TRUE(sampled.ok() && checked.ok());
  const double ledge_diagonal = BoundingBoxDiagonal(ledge.positions);
  EXPECT_LT(sampled->hausdorff_pct, 0.5 * 100.0 * (0.1 / 3) / ledge_diagonal);
  EXPECT_NEAR(checked->hausdorff_pct, 100.0 * 0.05 / ledge_diagonal, 1e-9) << "its long edges' midpoints";
}

TEST(CompareFrames, DeterministicAcrossRuns) {
  const Frame a = MakeIcosphere(3);
  Frame b = MakeIcosphere(3);
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 0.003);
  for (Vec3& p : b.positions) p += Vec3(g(rng), g(rng), g(rng));
  auto x = CompareFrames(a, b, Options());
  auto y = CompareFrames(a, b, Options());
  ASSERT_TRUE(x.ok() && y.ok());
  EXPECT_EQ(x->hausdorff_pct, y->hausdorff_pct);
  EXPECT_EQ(x->rms_pct, y->rms_pct);
  EXPECT_EQ(x->d1_psnr_db, y->d1_psnr_db);
  EXPECT_EQ(x->d2_psnr_db, y->d2_psnr_db);
  EXPECT_GT(x->d1_psnr_db, 0.0);
  EXPECT_LT(x->d2_psnr_db, kPsnrCapDb);
  // Point-to-plane removes the tangential part of the error.
  EXPECT_GE(x->d2_psnr_db, x->d1_psnr_db);
}

TEST(Psnr, PeakOverMseAndCap) {
  EXPECT_NEAR(Psnr(0.01, 1.0), 20.0, 1e-12);
  EXPECT_EQ(Psnr(0.0, 1.0), kPsnrCapDb);
  EXPECT_EQ(Psnr(1e-40, 1.0), kPsnrCapDb);
}

TEST(Seams, CoincidentGroupsAndGap) {
  const std::vector<Vec3> p = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 0, 0), Vec3(1, 0, 0),
                               Vec3(2, 0, 0), Vec3(1, 0, 0)};
  const auto groups = CoincidentVertexGroups(p);
  ASSERT_EQ(groups.size(), 2u);
  EXPECT_EQ(groups[0], (std::vector<uint32_t>{0, 2}));
  EXPECT_EQ(groups[1], (std::vector<uint32_t>{1, 3, 5}));
  std::vector<Vec3> moved = p;
  moved[5] += Vec3(0, 0.25, 0);
  moved[2] += Vec3(0.1, 0, 0);
  EXPECT_DOUBLE_EQ(SeamGap(groups, moved), 0.25);
  EXPECT_EQ(SeamGap(groups, p), 0.0);
}

// A sequence of `frames` spheres moving along x with constant acceleration.
std::vector<Frame> MovingSpheres(int frames) {
  std::vector<Frame> seq;
  for (int t = 0; t < frames; ++t) {
    Frame f = MakeIcosphere(2);
    for (Vec3& p : f.positions) p += Vec3(0.01 * t * t, 0, 0);
    seq.push_back(f);
  }
  return seq;
}

// The frames with Gaussian noise of standard deviation `sigma` on every
// coordinate (same seed, same noise).
std::vector<Frame> WithNoise(std::vector<Frame> frames, unsigned seed, double sigma) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, sigma);
  for (Frame& f : frames)
    for (Vec3& p : f.positions) p += Vec3(g(rng), g(rng), g(rng));
  return frames;
}

TEST(EvaluateSequence, IdenticalSequencesHaveZeroErrorJitterAndSeams) {
  auto orig = MakeVectorFrameSource(MovingSpheres(6));
  auto dec = MakeVectorFrameSource(MovingSpheres(6), 1000, 800);
  auto r = EvaluateSequence(*orig, *dec, Options(5000));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->frames.size(), 6u);
  EXPECT_EQ(r->sequence.hausdorff_pct, 0.0);
  EXPECT_EQ(r->sequence.d1_psnr_db, kPsnrCapDb);
  ASSERT_TRUE(r->sequence.jitter_pct.has_value());
  EXPECT_EQ(*r->sequence.jitter_pct, 0.0);
  EXPECT_FALSE(r->frames[0].jitter_pct.has_value());
  EXPECT_TRUE(r->frames[1].jitter_pct.has_value());
  EXPECT_FALSE(r->frames[5].jitter_pct.has_value());
  ASSERT_TRUE(r->sequence.seam_gap_pct.has_value());
  EXPECT_EQ(*r->sequence.seam_gap_pct, 0.0);
  // Sizes: canonical = Σ 12 V + 12 F; bpvf from the decoded bytes.
  const Frame s = MakeIcosphere(2);
  EXPECT_EQ(r->sizes.canonical_bytes, 6 * (12 * s.vertex_count() + 12 * s.triangle_count()));
  EXPECT_EQ(r->sizes.vertex_frames, 6 * s.vertex_count());
  ASSERT_TRUE(r->sizes.bpvf.has_value());
  EXPECT_DOUBLE_EQ(*r->sizes.bpvf, 8.0 * 1000 / (6.0 * s.vertex_count()));
  EXPECT_DOUBLE_EQ(*r->sizes.ratio_canonical_geometry, r->sizes.canonical_bytes / 800.0);
}

TEST(EvaluateSequence, JitterMeasuresAccelerationError) {
  std::vector<Frame> orig = MovingSpheres(5), dec = MovingSpheres(5);
  const double e = 0.001;
  for (Vec3& p : dec[2].positions) p.y() += e;  // one frame pushed sideways
  auto so = MakeVectorFrameSource(orig), sd = MakeVectorFrameSource(dec);
  auto r = EvaluateSequence(*so, *sd, Options(5000));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  // a_dec − a_orig at t = 1, 2, 3 is e, −2e, e (in y) for every vertex.
  const double diag = r->frames[2].diagonal;
  EXPECT_NEAR(*r->frames[1].jitter_pct, 100.0 * e / diag, 1e-9);
  EXPECT_NEAR(*r->frames[2].jitter_pct, 100.0 * 2 * e / diag, 1e-9);
  EXPECT_NEAR(*r->frames[3].jitter_pct, 100.0 * e / r->frames[3].diagonal, 1e-9);
  EXPECT_EQ(*r->sequence.jitter_worst_frame, 2u);
}

TEST(EvaluateSequence, JitterIsNullWithoutConsistentConnectivity) {
  std::vector<Frame> orig = MovingSpheres(4), dec = MovingSpheres(4);
  dec[2] = MakeIcosphere(3);
  auto so = MakeVectorFrameSource(orig), sd = MakeVectorFrameSource(dec);
  auto r = EvaluateSequence(*so, *sd, Options(2000));
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->sequence.jitter_pct.has_value());
  for (const FrameError& f : r->frames) EXPECT_FALSE(f.jitter_pct.has_value());
}

TEST(EvaluateSequence, SeamGapOfSplitVertices) {
  // Decoded: the square with its middle column of vertices duplicated (a
  // seam); in frame 1 one side of the seam moves up by 0.05.
  std::vector<Frame> orig(2, MakeSquare(2));
  Frame split = MakeSquare(2);
  const uint32_t dup = static_cast<uint32_t>(split.positions.size());
  for (int j = 0; j <= 2; ++j) split.positions.push_back(split.positions[j * 3 + 1]);
  for (Triangle& t : split.triangles) {
    const Vec3 c = (split.positions[t[0]] + split.positions[t[1]] + split.positions[t[2]]) / 3.0;
    if (c.x() > 0.5)
      for (uint32_t& v : t)
        if (v % 3 == 1 && v < dup) v = dup + v / 3;
  }
  std::vector<Frame> dec = {split, split};
  for (int j = 0; j <= 2; ++j) dec[1].positions[dup + j].z() += 0.05;
  auto so = MakeVectorFrameSource(orig), sd = MakeVectorFrameSource(dec);
  auto r = EvaluateSequence(*so, *sd, Options(2000));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(*r->frames[0].seam_gap_pct, 0.0);
  EXPECT_NEAR(*r->frames[1].seam_gap_pct, 100.0 * 0.05 / std::sqrt(2.0), 1e-9);
  EXPECT_EQ(*r->sequence.seam_gap_worst_frame, 1u);
}

TEST(EvaluateSequence, AggregatesFollowDesign) {
  std::vector<FrameError> f(3);
  const double h[3] = {1, 3, 2}, rms[3] = {1, 2, 2}, psnr[3] = {50, 40, 60};
  for (int i = 0; i < 3; ++i) {
    f[i].frame = i;
    f[i].hausdorff_pct = h[i];
    f[i].rms_pct = rms[i];
    f[i].mean_pct = rms[i] / 2;
    f[i].overlap = 0.1 * i;
    f[i].d1_psnr_db = psnr[i];
    f[i].d2_psnr_db = psnr[i] + 1;
  }
  const SequenceError s = SummarizeFrames(f);
  EXPECT_EQ(s.hausdorff_pct, 3.0);
  EXPECT_EQ(s.hausdorff_worst_frame, 1u);
  EXPECT_NEAR(s.rms_pct, std::sqrt((1.0 + 4.0 + 4.0) / 3.0), 1e-15);
  EXPECT_EQ(s.rms_worst_frame, 1u);
  EXPECT_NEAR(s.mean_pct, 5.0 / 6.0, 1e-15);
  EXPECT_NEAR(s.overlap, 0.1, 1e-15);
  EXPECT_EQ(s.overlap_worst_frame, 2u);
  EXPECT_NEAR(s.d1_psnr_db, 50.0, 1e-12);
  EXPECT_EQ(s.d1_worst_frame, 1u);
  EXPECT_FALSE(s.jitter_pct.has_value());
}

TEST(EvaluateSequence, SameNumbersForAnyThreadCount) {
  std::vector<Frame> orig = MovingSpheres(5), dec = WithNoise(MovingSpheres(5), 5, 0.002);
  EvalOptions one = Options(8000), many = Options(8000);
  one.threads = 1;
  many.threads = 4;
  auto a1 = MakeVectorFrameSource(orig), d1 = MakeVectorFrameSource(dec);
  auto a2 = MakeVectorFrameSource(orig), d2 = MakeVectorFrameSource(dec);
  auto r1 = EvaluateSequence(*a1, *d1, one);
  auto r2 = EvaluateSequence(*a2, *d2, many);
  ASSERT_TRUE(r1.ok() && r2.ok());
  for (size_t t = 0; t < r1->frames.size(); ++t) {
    EXPECT_EQ(r1->frames[t].hausdorff_pct, r2->frames[t].hausdorff_pct);
    EXPECT_EQ(r1->frames[t].rms_pct, r2->frames[t].rms_pct);
    EXPECT_EQ(r1->frames[t].overlap, r2->frames[t].overlap);
    EXPECT_EQ(r1->frames[t].d1_psnr_db, r2->frames[t].d1_psnr_db);
    EXPECT_EQ(r1->frames[t].d2_psnr_db, r2->frames[t].d2_psnr_db);
    EXPECT_EQ(r1->frames[t].jitter_pct, r2->frames[t].jitter_pct);
  }
}

// The unit square as 4 vertices, 2 triangles, scaled by `scale`.
Frame MakeQuad(double scale) {
  Frame f;
  f.positions = {Vec3(0, 0, 0), Vec3(scale, 0, 0), Vec3(0, scale, 0), Vec3(scale, scale, 0)};
  f.triangles = {{0, 1, 3}, {0, 3, 2}};
  return f;
}

// Frame 0: the unit quad, vertex 3 lifted by 0.8 (Σ d² = 0.64, diagonal √2,
// mean vertex (½, ½, 0), Σ |p − m|² = 4 · ½ = 2).
// Frame 1: the quad scaled by 2, every vertex moved by 1 in some direction
// (Σ d² = 4, diagonal 2√2, mean (1, 1, 0), Σ |p − m|² = 4 · 2 = 8).
// Frame 0 has the larger max, frame 1 the larger RMS.
std::vector<Frame> QuadOriginals() { return {MakeQuad(1), MakeQuad(2)}; }
std::vector<Frame> QuadDecoded() {
  std::vector<Frame> d = QuadOriginals();
  d[0].positions[3].z() += 0.8;
  d[1].positions[0] += Vec3(0, 0, 1);
  d[1].positions[1] += Vec3(0.6, 0.8, 0);
  d[1].positions[2] += Vec3(0, 0, -1);
  d[1].positions[3] += Vec3(0.8, 0, 0.6);
  return d;
}

TEST(VertexError, HandComputedFrameAndSequence) {
  auto so = MakeVectorFrameSource(QuadOriginals()), sd = MakeVectorFrameSource(QuadDecoded());
  auto r = EvaluateSequence(*so, *sd, Options(2000));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const double s2 = std::sqrt(2.0);
  ASSERT_TRUE(r->frames[0].vertex.has_value());
  ASSERT_TRUE(r->frames[1].vertex.has_value());
  const VertexError& f0 = *r->frames[0].vertex;
  const VertexError& f1 = *r->frames[1].vertex;
  EXPECT_NEAR(f0.rms_pct, 100.0 * std::sqrt(0.64 / 4) / s2, 1e-12);    // 28.28
  EXPECT_NEAR(f0.max_pct, 100.0 * 0.8 / s2, 1e-12);                    // 56.57
  EXPECT_NEAR(f1.rms_pct, 100.0 * std::sqrt(4.0 / 4) / (2 * s2), 1e-12);  // 35.36
  EXPECT_NEAR(f1.max_pct, 100.0 * 1.0 / (2 * s2), 1e-12);               // 35.36
  EXPECT_NEAR(f0.squared_deviation_sum, 2.0, 1e-15);
  EXPECT_NEAR(f1.squared_deviation_sum, 8.0, 1e-15);

  ASSERT_TRUE(r->sequence.vertex.has_value());
  const SequenceVertexError& v = *r->sequence.vertex;
  EXPECT_NEAR(v.rms_pct, std::sqrt((f0.rms_pct * f0.rms_pct + f1.rms_pct * f1.rms_pct) / 2),
              1e-12);
  EXPECT_EQ(v.rms_worst_frame, 1u);
  EXPECT_NEAR(v.max_pct, 100.0 * 0.8 / s2, 1e-12);
  EXPECT_EQ(v.max_worst_frame, 0u);
  // Per-frame means: a mean over the whole sequence would give Σ |p − m|² =
  // 2 + 8 + 8 · |(¼, ¼, 0)|² = 11 instead of 10.
  EXPECT_NEAR(v.kg_error, 100.0 * std::sqrt((0.64 + 4.0) / (2.0 + 8.0)), 1e-12);  // 68.12
}

TEST(VertexError, SummarizeFramesPoolsSumsAndNamesWorstFrames) {
  std::vector<FrameError> f(3);
  const double rms[3] = {1, 3, 2}, mx[3] = {4, 2, 5}, err[3] = {1, 4, 2}, dev[3] = {10, 20, 6};
  for (int i = 0; i < 3; ++i) {
    f[i].frame = i;
    f[i].vertex = VertexError{rms[i], mx[i], err[i], dev[i]};
  }
  SequenceError s = SummarizeFrames(f);
  ASSERT_TRUE(s.vertex.has_value());
  EXPECT_NEAR(s.vertex->rms_pct, std::sqrt((1.0 + 9.0 + 4.0) / 3.0), 1e-15);
  EXPECT_EQ(s.vertex->rms_worst_frame, 1u);
  EXPECT_EQ(s.vertex->max_pct, 5.0);
  EXPECT_EQ(s.vertex->max_worst_frame, 2u);
  EXPECT_NEAR(s.vertex->kg_error, 100.0 * std::sqrt(7.0 / 36.0), 1e-12);
  // One frame without the vertex error: no sequence value at all.
  f[1].vertex.reset();
  s = SummarizeFrames(f);
  EXPECT_FALSE(s.vertex.has_value());
}

TEST(VertexError, KarniGotsmanIsInvariantToAGlobalTranslation) {
  std::vector<Frame> orig = MovingSpheres(4), dec = WithNoise(MovingSpheres(4), 11, 0.003);
  const Vec3 shift(12.5, -7.25, 3.0);
  std::vector<Frame> orig_moved, dec_moved;
  for (const Frame& f : orig) orig_moved.push_back(Translated(f, shift));
  for (const Frame& f : dec) dec_moved.push_back(Translated(f, shift));
  auto a = MakeVectorFrameSource(orig), b = MakeVectorFrameSource(dec);
  auto am = MakeVectorFrameSource(orig_moved), bm = MakeVectorFrameSource(dec_moved);
  auto r = EvaluateSequence(*a, *b, Options(2000));
  auto rm = EvaluateSequence(*am, *bm, Options(2000));
  ASSERT_TRUE(r.ok() && rm.ok());
  ASSERT_TRUE(r->sequence.vertex.has_value() && rm->sequence.vertex.has_value());
  const double kg = r->sequence.vertex->kg_error;
  EXPECT_GT(kg, 0.1);  // noise 0.003 · √3 against a unit sphere: ≈ 0.5 %
  EXPECT_NEAR(rm->sequence.vertex->kg_error, kg, 1e-9 * kg);
  EXPECT_NEAR(rm->sequence.vertex->rms_pct, r->sequence.vertex->rms_pct,
              1e-9 * r->sequence.vertex->rms_pct);
  EXPECT_NEAR(rm->sequence.vertex->max_pct, r->sequence.vertex->max_pct,
              1e-9 * r->sequence.vertex->max_pct);
}

TEST(VertexError, AbsentWhenAnyFrameHasAnotherVertexCount) {
  std::vector<Frame> orig = MovingSpheres(4), dec = MovingSpheres(4);
  dec[2] = MakeIcosphere(3);
  auto so = MakeVectorFrameSource(orig), sd = MakeVectorFrameSource(dec);
  auto r = EvaluateSequence(*so, *sd, Options(2000));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->sequence.vertex.has_value());
  for (const FrameError& f : r->frames) EXPECT_FALSE(f.vertex.has_value()) << f.frame;
  // Frame by frame, CompareFrames still gives it where the counts agree.
  EXPECT_TRUE(CompareFrames(orig[1], dec[1], Options(2000))->vertex.has_value());
  EXPECT_FALSE(CompareFrames(orig[2], dec[2], Options(2000))->vertex.has_value());
}

TEST(VertexError, PresentWhenCountsAgreePerFrameButChangeOverTime) {
  // Unlike jitter, the count may change between frames.
  const std::vector<Frame> seq = {MakeIcosphere(2), MakeIcosphere(3)};
  auto so = MakeVectorFrameSource(seq), sd = MakeVectorFrameSource(seq);
  auto r = EvaluateSequence(*so, *sd, Options(2000));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->sequence.jitter_pct.has_value());
  ASSERT_TRUE(r->sequence.vertex.has_value());
  EXPECT_EQ(r->sequence.vertex->rms_pct, 0.0);
  EXPECT_EQ(r->sequence.vertex->max_pct, 0.0);
  EXPECT_EQ(r->sequence.vertex->kg_error, 0.0);
}

TEST(VertexError, PermutedVerticesAreAnErrorOnlyForTheVertexMetrics) {
  const Frame a = MakeIcosphere(3);
  // Same surface, vertices stored in reverse order, same triangle order.
  Frame b = a;
  const uint32_t n = static_cast<uint32_t>(a.vertex_count());
  for (uint32_t v = 0; v < n; ++v) b.positions[n - 1 - v] = a.positions[v];
  for (Triangle& t : b.triangles)
    for (uint32_t& v : t) v = n - 1 - v;
  auto fe = CompareFrames(a, b, Options());
  ASSERT_TRUE(fe.ok()) << fe.status().ToString();
  EXPECT_LT(fe->hausdorff_pct, 1e-9);
  ASSERT_TRUE(fe->vertex.has_value());
  EXPECT_GT(fe->vertex->rms_pct, 10.0);  // vertices land across a unit sphere
  EXPECT_GT(fe->vertex->max_pct, fe->vertex->rms_pct);
}

TEST(EvaluateSequence, RejectsFrameCountMismatch) {
  auto a = MakeVectorFrameSource(MovingSpheres(3));
  auto b = MakeVectorFrameSource(MovingSpheres(2));
  auto r = EvaluateSequence(*a, *b, Options(1000));
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidData);
}

TEST(OpenAmrgFrameSource, FailsOnAMissingFile) {
  auto s = OpenAmrgFrameSource("/nonexistent/x.amrg");
  EXPECT_FALSE(s.ok());
}

// amrg-synth → amrg-eval through the command line: JSON keys, zero error
// on identical input, error PLY readable, refusal to overwrite.
class ToolsEndToEnd : public ::testing::Test {
 protected:
  void SetUp() override {
    tools_ = AMRG_TOOLS_DIR;
    if (!std::filesystem::exists(tools_ + "/amrg-synth") ||
        !std::filesystem::exists(tools_ + "/amrg-eval"))
      GTEST_SKIP() << "tools not built";
    dir_ = (std::filesystem::temp_directory_path() /
            ("amrg_eval_e2e_" + std::to_string(::getpid())))
               .string();
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) std::filesystem::remove_all(dir_);
  }
  int Run(const std::string& args) {
    const std::string cmd = args + " >" + dir_ + "/out.txt 2>" + dir_ + "/err.txt";
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  }
  std::string tools_, dir_;
};

TEST_F(ToolsEndToEnd, SynthThenEval) {
  const std::string synth = tools_ + "/amrg-synth", eval = tools_ + "/amrg-eval";
  ASSERT_EQ(Run(synth + " " + dir_ + "/a --frames 4 --triangles 2000 --texture"), 0);
  ASSERT_EQ(Run(synth + " " + dir_ + "/b --frames 4 --triangles 2000 --remesh --format ply"), 0);
  // Refuses to overwrite without --force.
  EXPECT_EQ(Run(synth + " " + dir_ + "/a --frames 4 --triangles 2000"), 2);
  EXPECT_EQ(Run(synth + " " + dir_ + "/a --frames 3 --triangles 2000 --force"), 0);
  EXPECT_FALSE(std::filesystem::exists(dir_ + "/a/frame_0003.obj"));  // old frames removed
  ASSERT_EQ(Run(synth + " " + dir_ + "/a --frames 4 --triangles 2000 --texture --force"), 0);
  EXPECT_TRUE(std::filesystem::exists(dir_ + "/a/figure_texture.png"));
  EXPECT_TRUE(std::filesystem::exists(dir_ + "/a/figure.mtl"));

  ASSERT_EQ(Run(eval + " " + dir_ + "/a " + dir_ + "/a --samples 5000 --json " + dir_ +
                "/same.json --csv " + dir_ + "/same.csv"),
            0);
  nlohmann::json j;
  std::ifstream(dir_ + "/same.json") >> j;
  const auto& seq = j.at("sequence");
  for (const char* key :
       {"frames", "bytes", "bytes_geometry", "ratio_input", "ratio_canonical", "bpvf",
        "hausdorff_pct", "rms_pct", "mean_pct", "overlap", "d1_psnr_db", "d2_psnr_db",
        "seam_gap_pct", "jitter_pct"})
    EXPECT_TRUE(seq.contains(key)) << key;
  EXPECT_EQ(seq["frames"], 4);
  EXPECT_EQ(seq["hausdorff_pct"], 0.0);
  EXPECT_EQ(seq["d1_psnr_db"], kPsnrCapDb);
  EXPECT_EQ(seq["jitter_pct"], 0.0);
  EXPECT_DOUBLE_EQ(seq["ratio_input_geometry"].get<double>(), 1.0);
  ASSERT_EQ(j.at("frames").size(), 4u);
  for (const char* key : {"frame", "hausdorff_pct", "rms_pct", "mean_pct", "overlap",
                          "d1_psnr_db", "d2_psnr_db"})
    EXPECT_TRUE(j["frames"][0].contains(key)) << key;
  std::ifstream csv(dir_ + "/same.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 5);

  // Different tessellations of (nearly) the same surface; --bytes override.
  ASSERT_EQ(Run(eval + " " + dir_ + "/a " + dir_ + "/b --samples 5000 --bytes 1000 --json " +
                dir_ + "/ab.json --error-ply 2 " + dir_ + "/err.ply"),
            0);
  std::ifstream(dir_ + "/ab.json") >> j;
  EXPECT_GT(j["sequence"]["hausdorff_pct"].get<double>(), 0.0);
  EXPECT_LT(j["sequence"]["hausdorff_pct"].get<double>(), 3.0);
  EXPECT_TRUE(j["sequence"]["jitter_pct"].is_null());
  EXPECT_EQ(j["sequence"]["bytes"], 1000);
  auto err = ReadFrame(dir_ + "/err.ply");
  ASSERT_TRUE(err.ok()) << err.status().ToString();
  EXPECT_TRUE(err->has_colors());
  // Existing outputs are not overwritten.
  EXPECT_EQ(Run(eval + " " + dir_ + "/a " + dir_ + "/b --samples 1000 --json " + dir_ +
                "/ab.json"),
            2);
  // .amrg input: reported, not crashed.
  std::ofstream(dir_ + "/x.amrg") << "AMRG";
  EXPECT_NE(Run(eval + " " + dir_ + "/a " + dir_ + "/x.amrg"), 0);
  std::ifstream e(dir_ + "/err.txt");
  std::string first;
  std::getline(e, first);
  EXPECT_EQ(first.rfind("error: ", 0), 0u) << first;
}

// The hand-computed quads of VertexError.HandComputedFrameAndSequence as OBJ
// files: amrg-eval carries the same numbers into its summary, JSON and CSV,
// and nulls / empty cells / one reason line when a vertex count differs.
TEST_F(ToolsEndToEnd, EvalVertexMetrics) {
  auto write_sequence = [&](const std::string& name, const std::vector<Frame>& frames) {
    std::filesystem::create_directories(dir_ + "/" + name);
    for (size_t t = 0; t < frames.size(); ++t) {
      std::ofstream obj(dir_ + "/" + name + "/frame_" + std::to_string(t) + ".obj");
      obj.precision(17);
      for (const Vec3& p : frames[t].positions)
        obj << "v " << p.x() << " " << p.y() << " " << p.z() << "\n";
      for (const Triangle& tri : frames[t].triangles)
        obj << "f " << tri[0] + 1 << " " << tri[1] + 1 << " " << tri[2] + 1 << "\n";
    }
  };
  auto read_lines = [](const std::string& path) {
    std::vector<std::string> lines;
    std::ifstream in(path);
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    return lines;
  };
  auto split = [](const std::string& line) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    return cells;
  };
  std::vector<Frame> other = QuadDecoded();
  // Frame 1 with a centre vertex: 5 vertices where the original has 4.
  other[1].positions.push_back(Vec3(1, 1, 0));
  other[1].triangles = {{0, 1, 4}, {1, 3, 4}, {3, 2, 4}, {2, 0, 4}};
  write_sequence("orig", QuadOriginals());
  write_sequence("dec", QuadDecoded());
  write_sequence("other", other);
  const std::string eval = tools_ + "/amrg-eval";

  ASSERT_EQ(Run(eval + " " + dir_ + "/orig " + dir_ + "/dec --samples 1000 --json " + dir_ +
                "/v.json --csv " + dir_ + "/v.csv"),
            0);
  nlohmann::json j;
  std::ifstream(dir_ + "/v.json") >> j;
  const auto& seq = j.at("sequence");
  const double s2 = std::sqrt(2.0);
  const double rms0 = 100.0 * 0.4 / s2, max0 = 100.0 * 0.8 / s2, rms1 = 100.0 / (2 * s2);
  EXPECT_NEAR(seq.at("vertex_rms_pct").get<double>(), std::sqrt((rms0 * rms0 + rms1 * rms1) / 2),
              1e-9);
  EXPECT_NEAR(seq.at("vertex_rms_pct_worst").get<double>(), rms1, 1e-9);
  EXPECT_EQ(seq.at("vertex_rms_pct_worst_frame"), 1);
  EXPECT_NEAR(seq.at("vertex_max_pct").get<double>(), max0, 1e-9);
  EXPECT_EQ(seq.at("vertex_max_pct_worst_frame"), 0);
  EXPECT_NEAR(seq.at("vertex_kg_error").get<double>(), 100.0 * std::sqrt(0.464), 1e-9);
  EXPECT_NEAR(j.at("frames")[0].at("vertex_max_pct").get<double>(), max0, 1e-9);
  EXPECT_NEAR(j.at("frames")[1].at("vertex_rms_pct").get<double>(), rms1, 1e-9);
  std::vector<std::string> csv = read_lines(dir_ + "/v.csv");
  ASSERT_EQ(csv.size(), 3u);
  std::vector<std::string> header = split(csv[0]);
  ASSERT_GE(header.size(), 2u);
  EXPECT_EQ(header[header.size() - 2], "vertex_rms_pct");
  EXPECT_EQ(header.back(), "vertex_max_pct");
  std::vector<std::string> row0 = split(csv[1]);
  ASSERT_EQ(row0.size(), header.size());
  EXPECT_NEAR(std::stod(row0[row0.size() - 2]), rms0, 1e-7);
  EXPECT_NEAR(std::stod(row0.back()), max0, 1e-7);
  std::vector<std::string> out = read_lines(dir_ + "/out.txt");
  auto has_line = [&](const std::string& prefix) {
    return std::any_of(out.begin(), out.end(), [&](const std::string& l) {
      return l.find(prefix) != std::string::npos;
    });
  };
  EXPECT_TRUE(has_line("vertex RMS"));
  EXPECT_TRUE(has_line("vertex KG error (%)"));
  EXPECT_FALSE(has_line("not computed"));

  ASSERT_EQ(Run(eval + " " + dir_ + "/orig " + dir_ + "/other --samples 1000 --json " + dir_ +
                "/o.json --csv " + dir_ + "/o.csv"),
            0);
  std::ifstream(dir_ + "/o.json") >> j;
  for (const char* key : {"vertex_rms_pct", "vertex_rms_pct_worst", "vertex_rms_pct_worst_frame",
                          "vertex_max_pct", "vertex_max_pct_worst_frame", "vertex_kg_error"}) {
    ASSERT_TRUE(j["sequence"].contains(key)) << key;
    EXPECT_TRUE(j["sequence"][key].is_null()) << key;
  }
  for (const auto& frame : j.at("frames")) {
    EXPECT_TRUE(frame.at("vertex_rms_pct").is_null());
    EXPECT_TRUE(frame.at("vertex_max_pct").is_null());
  }
  csv = read_lines(dir_ + "/o.csv");
  ASSERT_EQ(csv.size(), 3u);
  for (size_t i = 1; i < csv.size(); ++i) {
    const std::vector<std::string> row = split(csv[i]);
    ASSERT_EQ(row.size(), header.size()) << csv[i];
    EXPECT_EQ(row[row.size() - 2], "");
    EXPECT_EQ(row.back(), "");
  }
  out = read_lines(dir_ + "/out.txt");
  EXPECT_TRUE(has_line("vertex metrics: not computed (frame 1: 4 original vs 5 decoded vertices)"));
  EXPECT_FALSE(has_line("vertex RMS"));
}

}  // namespace
}  // namespace amrg

// The proven surface distance (stage 8b): what it proves holds, it is tight
// where the distance is known, and it sees what samples of vertices miss.
#include "amrg/proven_distance.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "amrg/metrics.h"

namespace amrg {
namespace {

// A square [0, side]² at height z, as an n × n grid of cells, each split
// into two triangles along the diagonal `flip` picks.
Frame Grid(int n, double side, double z, bool flip = false) {
  Frame f;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) f.positions.emplace_back(side * i / n, side * j / n, z);
  auto at = [n](int i, int j) { return static_cast<uint32_t>(j * (n + 1) + i); };
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      if (flip) {
        f.triangles.push_back({at(i, j), at(i + 1, j), at(i, j + 1)});
        f.triangles.push_back({at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)});
      } else {
        f.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
        f.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
      }
    }
  return f;
}

StatusOr<ProvenFrameDistance> Prove(const Frame& input, const Frame& decoded, double limit) {
  AMRG_ASSIGN_OR_RETURN(SurfaceDistance surface, SurfaceDistance::Build(input.positions, input.triangles));
  return ProveFrameDistance(input, surface, decoded, limit);
}

// Two parallel squares of different tessellations, δ apart: the Hausdorff
// distance is δ exactly. The proof holds 10 % above it and fails 10 % below,
// and what it measured is δ.
TEST(ProvenDistance, IsTightBetweenParallelTessellations) {
  constexpr double kDelta = 0.05;
  const Frame input = Grid(7, 1.0, 0.0), decoded = Grid(10, 1.0, kDelta, /*flip=*/true);
  auto above = Prove(input, decoded, 1.1 * kDelta);
  ASSERT_TRUE(above.ok()) << above.status().ToString();
  EXPECT_TRUE(above->within);
  EXPECT_EQ(above->decoded.beyond_count() + above->input.beyond_count(), 0u);
  EXPECT_NEAR(above->largest_measured, kDelta, 1e-12);
  EXPECT_NEAR(above->vertex_rms, kDelta, 1e-12);
  auto below = Prove(input, decoded, 0.9 * kDelta);
  ASSERT_TRUE(below.ok());
  EXPECT_FALSE(below->within);
  EXPECT_EQ(below->decoded.beyond_count(), decoded.triangles.size()) << "every triangle is δ away";
  EXPECT_EQ(below->input.beyond_count(), input.triangles.size());
  // One surface against itself: within a limit well below its edges (1 % of
  // the side, a 14th of an edge; the closest points round to ~1e-16). (At
  // 1e-3 it is not proven: the splits stop at 1/64 of an edge, and the
  // corners' closest triangles tie along the edges.)
  auto same = Prove(input, input, 1e-2);
  ASSERT_TRUE(same.ok());
  EXPECT_TRUE(same->within);
  EXPECT_LT(same->largest_measured, 1e-12);
}

// A valley (two slopes meeting below the rim) and one flat triangle across
// its rim: every corner of the triangle lies on the valley's surface, so a
// measure at vertices sees 0, but its middle hangs over the valley. The
// proof finds it: beyond a limit below that gap, within one above it.
TEST(ProvenDistance, SeesATriangleWhoseCornersLieOnTheSurfaceButNotItsInside) {
  Frame valley;
  // Rim at z = 0 along x = 0 and x = 2, bottom at z = -1 along x = 1; y in [0, 2].
  valley.positions = {{0, 0, 0}, {0, 2, 0}, {1, 0, -1}, {1, 2, -1}, {2, 0, 0}, {2, 2, 0}};
  valley.triangles = {{0, 2, 1}, {1, 2, 3}, {2, 4, 3}, {3, 4, 5}};
  Frame bridge;  // corners on the rim
  bridge.positions = {{0, 0, 0}, {2, 0, 0}, {0, 2, 0}};
  bridge.triangles = {{0, 1, 2}};
  auto surface = SurfaceDistance::Build(valley.positions, valley.triangles);
  ASSERT_TRUE(surface.ok());
  // The bridge's deepest points, over the valley's bottom: (1, y, 0) for y in
  // [0, 1], 1/√2 from either slope.
  const double gap = 1.0 / std::sqrt(2.0);
  const ProvenTriangles low = ProveTrianglesWithin(bridge.positions, bridge.triangles, *surface, 0.9 * gap);
  EXPECT_EQ(low.beyond, std::vector<uint8_t>{1});
  EXPECT_GT(low.largest_measured, 0.5 * gap) << "the split points reach into the gap";
  const ProvenTriangles high = ProveTrianglesWithin(bridge.positions, bridge.triangles, *surface, 1.05 * gap);
  EXPECT_EQ(high.beyond, std::vector<uint8_t>{0});
  EXPECT_EQ(high.vertex_rms, 0.0) << "the corners lie on the surface";
  // The sampled measure at the vertices alone sees nothing.
  std::vector<double> at_corners;
  for (const Vec3& p : bridge.positions) at_corners.push_back(surface->Distance(p));
  for (double d : at_corners) EXPECT_NEAR(d, 0.0, 1e-12);
}

// One vertex of the decoded grid lifted by h: the triangles around it are
// beyond h/2 and no other; every triangle is within h (plus a little).
TEST(ProvenDistance, NamesExactlyTheTrianglesAroundABump) {
  constexpr double kHeight = 0.02;
  const Frame input = Grid(8, 1.0, 0.0);
  Frame decoded = input;
  const uint32_t lifted = 4 * 9 + 4;  // (4, 4), an inner vertex
  decoded.positions[lifted].z() += kHeight;
  auto surface = SurfaceDistance::Build(input.positions, input.triangles);
  ASSERT_TRUE(surface.ok());
  const ProvenTriangles half = ProveTrianglesWithin(decoded.positions, decoded.triangles, *surface, 0.5 * kHeight);
  for (size_t f = 0; f < decoded.triangles.size(); ++f) {
    const Triangle& t = decoded.triangles[f];
    const bool around = t[0] == lifted || t[1] == lifted || t[2] == lifted;
    EXPECT_EQ(half.beyond[f], around ? 1 : 0) << "triangle " << f;
  }
  EXPECT_NEAR(half.largest_measured, kHeight, 1e-12);
  auto both = Prove(input, decoded, 1.01 * kHeight);
  ASSERT_TRUE(both.ok());
  EXPECT_TRUE(both->within);
  // The input's side: its vertex under the bump is h / √(1 + …) from the
  // lifted triangles, less than h; the proof holds both ways at 1.01 h.
  EXPECT_LE(both->input.largest_measured, kHeight);
}

// The proof bounds what amrg-eval's samples measure, on a deformed pair.
TEST(ProvenDistance, BoundsTheSampledHausdorffDistance) {
  const Frame input = Grid(12, 1.0, 0.0);
  Frame decoded = Grid(9, 1.0, 0.0, /*flip=*/true);
  for (Vec3& p : decoded.positions) p.z() = 0.03 * std::sin(7 * p.x()) * std::cos(5 * p.y());
  EvalOptions eval;
  eval.samples = 20000;
  eval.vertices_in_hausdorff = true;
  auto sampled = CompareFrames(input, decoded, eval);
  ASSERT_TRUE(sampled.ok());
  const double diagonal = BoundingBoxDiagonal(input.positions);
  const double hausdorff = sampled->hausdorff_pct / 100.0 * diagonal;
  ASSERT_GT(hausdorff, 0.01);
  auto proof = Prove(input, decoded, 1.02 * hausdorff);
  ASSERT_TRUE(proof.ok());
  EXPECT_TRUE(proof->within) << "within 2 % above the sampled maximum";
  EXPECT_LE(proof->largest_measured, 1.02 * hausdorff);
  auto under = Prove(input, decoded, 0.98 * hausdorff);
  ASSERT_TRUE(under.ok());
  EXPECT_FALSE(under->within) << "a point the samples found is beyond this";
}

// The Lipschitz test's radius: no point of a triangle is farther from its
// nearest corner (sampled densely over acute, right, obtuse and needle
// triangles), some point comes within 2 % of it (it is tight), and it never
// exceeds the longest edge / √3 (the equilateral triangle's, reached).
TEST(ProvenDistance, CornerCoverRadiusIsTheFarthestPointsDistanceToItsNearestCorner) {
  const std::vector<std::array<Vec3, 3>> triangles = {
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, std::sqrt(3.0) / 2, 0)},  // equilateral
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.4, 0.7, 0.1)},               // acute
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)},                     // right
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.3, 0.2, 0)},                 // obtuse
      {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 1e-4, 0)},                // needle
      {Vec3(0.2, -1, 3), Vec3(1.7, 0.4, 2.2), Vec3(0.9, 1.1, 3.8)},      // tilted
  };
  for (const auto& t : triangles) {
    const double radius = CornerCoverRadius(t[0], t[1], t[2]);
    const double longest =
        std::sqrt(std::max({(t[0] - t[1]).squaredNorm(), (t[1] - t[2]).squaredNorm(), (t[2] - t[0]).squaredNorm()}));
    EXPECT_LE(radius, longest / std::sqrt(3.0) * (1 + 1e-9));
    double farthest = 0;
    constexpr int kSteps = 400;
    for (int i = 0; i <= kSteps; ++i)
      for (int j = 0; i + j <= kSteps; ++j) {
        const double u = double(i) / kSteps, v = double(j) / kSteps;
        const Vec3 p = (1 - u - v) * t[0] + u * t[1] + v * t[2];
        farthest = std::max(farthest, std::min({(p - t[0]).norm(), (p - t[1]).norm(), (p - t[2]).norm()}));
      }
    EXPECT_LE(farthest, radius);
    EXPECT_GE(farthest, 0.98 * radius) << "the radius is tight (a dense grid comes within 2 %)";
  }
  // The equilateral triangle: the uniform bound itself.
  EXPECT_NEAR(CornerCoverRadius(triangles[0][0], triangles[0][1], triangles[0][2]), 1 / std::sqrt(3.0), 1e-9);
  // Right: half the hypotenuse. Obtuse: where the bisector of the edge to
  // (1, 0) meets the longest edge, 0.53 / 1.4 from (1, 0); the needle: a
  // quarter of its length.
  EXPECT_NEAR(CornerCoverRadius(triangles[2][0], triangles[2][1], triangles[2][2]), std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(CornerCoverRadius(triangles[3][0], triangles[3][1], triangles[3][2]), 0.53 / 1.4, 1e-9);
  EXPECT_NEAR(CornerCoverRadius(triangles[4][0], triangles[4][1], triangles[4][2]), 0.25, 1e-6);
  // A degenerate triangle (a point): 0.
  EXPECT_EQ(CornerCoverRadius(Vec3(1, 2, 3), Vec3(1, 2, 3), Vec3(1, 2, 3)), 0.0);
}

}  // namespace
}  // namespace amrg

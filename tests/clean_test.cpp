// Stage 1b: welding and cleaning rules (include/amrg/clean.h).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "amrg/clean.h"
#include "test_util.h"

namespace amrg {
namespace {

// A unit square split into two triangles along a UV seam: vertices 2 and 3
// are copies of 1 and 0 (as a glTF export writes them).
Frame SeamSquare() {
  Frame f;
  f.positions = {Vec3(0, 0, 0), Vec3(1, 1, 0), Vec3(1, 1, 0), Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  f.triangles = {{0, 4, 1}, {3, 2, 5}};
  return f;
}

TEST(CleanFrame, WeldsSeamDuplicatesToTheLowestFrameVertex) {
  const Frame f = SeamSquare();
  StatusOr<CleanMesh> c = CleanFrame(f);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->positions.size(), 4u);
  EXPECT_EQ(c->report.welded_vertices, 2u);
  EXPECT_EQ(c->frame_to_welded[3], c->frame_to_welded[0]);
  EXPECT_EQ(c->frame_to_welded[2], c->frame_to_welded[1]);
  EXPECT_EQ(c->welded_to_frame[c->frame_to_welded[3]], 0u);
  EXPECT_EQ(c->welded_to_frame[c->frame_to_welded[2]], 1u);
  // Welded ids follow the first frame vertex of each: 0, 1, 4, 5.
  EXPECT_EQ(c->welded_to_frame, (std::vector<uint32_t>{0, 1, 4, 5}));
  // The seam edge is now shared: 4 boundary edges (the square's outline), not 6.
  EXPECT_EQ(test::CountBoundaryEdges(f), 6u);
  EXPECT_EQ(c->report.boundary_edges, 4u);
  EXPECT_EQ(c->report.components, 1u);
  EXPECT_DOUBLE_EQ(c->total_area, 1.0);
  EXPECT_EQ(c->triangle_to_frame, (std::vector<uint32_t>{0, 1}));
}

TEST(CleanFrame, WeldToleranceIsRelativeToTheDiagonal) {
  Frame f = test::MakeCube(10.0);  // diagonal 10*sqrt(3)
  const double diag = 10.0 * std::sqrt(3.0);
  CleanOptions o;
  o.weld_tolerance = 1e-4;
  const double tol = o.weld_tolerance * diag;
  f.positions.push_back(f.positions[0] + Vec3(0.6 * tol, 0, 0));        // within: welds
  f.positions.push_back(f.positions[7] + Vec3(0, 2.0 * tol, 0));        // outside: stays
  f.positions.push_back(f.positions[5] + Vec3(0.5, 0.5, 0.5).normalized() * 0.99 * tol);  // diagonal, within
  f.triangles.push_back({8, 9, 10});
  StatusOr<CleanMesh> c = CleanFrame(f, o);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c->frame_to_welded[8], c->frame_to_welded[0]);
  EXPECT_NE(c->frame_to_welded[9], c->frame_to_welded[7]);
  EXPECT_EQ(c->frame_to_welded[10], c->frame_to_welded[5]);
  EXPECT_EQ(c->report.welded_vertices, 2u);
}

TEST(CleanFrame, ExactlyEqualPositionsWeldEvenWithZeroTolerance) {
  Frame f = SeamSquare();
  f.positions[3] = Vec3(-0.0, 0.0, -0.0);  // -0 equals +0
  CleanOptions o;
  o.weld_tolerance = 0;
  StatusOr<CleanMesh> c = CleanFrame(f, o);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->positions.size(), 4u);
  // A tiny difference does not weld with tolerance 0.
  f.positions[2].x() = std::nextafter(1.0, 2.0);
  c = CleanFrame(f, o);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->positions.size(), 5u);
}

TEST(CleanFrame, DropsFacesOfNonFiniteVertices) {
  Frame f = test::MakeCube();
  f.positions[7] = Vec3(std::nan(""), 0, 0);
  StatusOr<CleanMesh> c = CleanFrame(f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->report.nonfinite_vertices, 1u);
  EXPECT_EQ(c->report.nonfinite_faces, 3u);  // vertex 7 is in 3 of the cube's triangles
  EXPECT_EQ(c->triangles.size(), 9u);
  EXPECT_EQ(c->frame_to_welded[7], kInvalidIndex);
  EXPECT_EQ(c->positions.size(), 7u);
  for (const Vec3& p : c->positions) EXPECT_TRUE(p.allFinite());
  EXPECT_EQ(c->report.boundary_edges, 3u);  // the hole around the missing corner
}

TEST(CleanFrame, DropsDegenerateAndDuplicateFaces) {
  Frame f = test::MakeCube();
  f.positions.push_back(Vec3(0.5, 0, 0));      // 8: on the edge 0-1
  f.positions.push_back(f.positions[3]);       // 9: copy of 3
  f.triangles.push_back({0, 1, 8});            // collinear: zero area
  f.triangles.push_back({3, 9, 5});            // 3 and 9 weld: repeated index
  f.triangles.push_back({2, 1, 0});            // duplicate of {0,2,1}, other orientation
  f.triangles.push_back({9, 6, 7});            // duplicate of {3,6,7} after welding
  StatusOr<CleanMesh> c = CleanFrame(f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->report.degenerate_faces, 2u);
  EXPECT_EQ(c->report.duplicate_faces, 2u);
  ASSERT_EQ(c->triangles.size(), 12u);
  // The earliest copy is kept, in frame order.
  for (uint32_t t = 0; t < 12; ++t) EXPECT_EQ(c->triangle_to_frame[t], t);
  EXPECT_EQ(c->report.boundary_edges, 0u);
  EXPECT_EQ(c->report.nonmanifold_edges, 0u);
  EXPECT_EQ(c->report.isolated_vertices, 1u);  // vertex 8 is used by no kept face
}

TEST(CleanFrame, CountsNonManifoldEdges) {
  Frame f;
  f.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.5, 1, 0), Vec3(0.5, -1, 0), Vec3(0.5, 0, 1)};
  f.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  StatusOr<CleanMesh> c = CleanFrame(f);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->report.nonmanifold_edges, 1u);
  EXPECT_EQ(c->report.boundary_edges, 6u);
  EXPECT_EQ(c->triangles.size(), 3u);  // kept, only reported
}

TEST(CleanFrame, ComponentsAreOrderedByLowestVertexAndTinyOnesLeaveTheGraph) {
  // Vertices 0..2: a tiny triangle far away; then a big cube; then a small
  // but not tiny cube.
  Frame f;
  f.positions = {Vec3(100, 0, 0), Vec3(100.001, 0, 0), Vec3(100, 0.001, 0)};
  f.triangles = {{0, 1, 2}};
  auto append = [&f](const Frame& g) {
    const uint32_t base = uint32_t(f.positions.size());
    f.positions.insert(f.positions.end(), g.positions.begin(), g.positions.end());
    for (const Triangle& t : g.triangles) f.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  };
  append(test::MakeCube(1.0));
  append(test::MakeCube(0.2, Vec3(5, 5, 5)));
  f.positions.push_back(Vec3(50, 50, 50));  // isolated vertex
  CleanOptions o;
  o.tiny_component_share = 0.01;
  StatusOr<CleanMesh> c = CleanFrame(f, o);
  ASSERT_TRUE(c.ok()) << c.status().message();
  ASSERT_EQ(c->report.components, 4u);
  EXPECT_EQ(c->component[0], 0u);
  EXPECT_EQ(c->component[3], 1u);
  EXPECT_EQ(c->component[11], 2u);
  EXPECT_EQ(c->component[19], 3u);
  EXPECT_NEAR(c->component_area[1], 6.0, 1e-12);
  EXPECT_NEAR(c->component_area[2], 6 * 0.04, 1e-12);
  EXPECT_NEAR(c->total_area, 6.24 + 0.0000005, 1e-9);
  EXPECT_EQ(c->component_in_graph, (std::vector<bool>{false, true, true, false}));
  EXPECT_EQ(c->report.tiny_components, 2u);
  EXPECT_EQ(c->report.tiny_component_faces, 1u);
  EXPECT_EQ(c->report.isolated_vertices, 1u);
  // With a higher share the small cube (3.8 % of the area) is tiny too.
  o.tiny_component_share = 0.05;
  c = CleanFrame(f, o);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->component_in_graph, (std::vector<bool>{false, true, false, false}));
  EXPECT_EQ(c->report.tiny_component_faces, 13u);
}

TEST(CleanFrame, CarriesColoursOfTheFirstFrameVertex) {
  Frame f = SeamSquare();
  for (uint8_t i = 0; i < 6; ++i) f.colors.push_back(Rgb8{i, 0, 0});
  StatusOr<CleanMesh> c = CleanFrame(f);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->colors.size(), 4u);
  EXPECT_EQ(c->colors[c->frame_to_welded[3]].r, 0);
  EXPECT_EQ(c->colors[c->frame_to_welded[2]].r, 1);
}

TEST(CleanFrame, IsDeterministicAndIndependentOfHashOrder) {
  // Many near-duplicate points: the result must not depend on anything but the input.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  Frame f;
  for (int i = 0; i < 3000; ++i) {
    const Vec3 p(u(rng), u(rng), u(rng));
    f.positions.push_back(p);
    f.positions.push_back(p + Vec3(1e-9, -1e-9, 0));
  }
  for (uint32_t i = 0; i + 4 < f.positions.size(); i += 3) f.triangles.push_back({i, i + 2, i + 4});
  CleanOptions o;
  o.weld_tolerance = 1e-6;
  StatusOr<CleanMesh> a = CleanFrame(f, o);
  StatusOr<CleanMesh> b = CleanFrame(f, o);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->frame_to_welded, b->frame_to_welded);
  EXPECT_EQ(a->triangles, b->triangles);
  EXPECT_EQ(a->component, b->component);
  EXPECT_EQ(a->positions.size(), 3000u);
  for (uint32_t i = 0; i < 6000; i += 2) EXPECT_EQ(a->frame_to_welded[i + 1], a->frame_to_welded[i]);
}

TEST(CleanFrame, FailsWhenNothingUsableIsLeft) {
  Frame f;
  f.positions = {Vec3(std::nan(""), 0, 0), Vec3(INFINITY, 0, 0), Vec3(0, 0, 0)};
  f.triangles = {{0, 1, 2}};
  EXPECT_EQ(CleanFrame(f).status().code(), StatusCode::kInvalidData);
  Frame g;
  g.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0)};
  g.triangles = {{0, 1, 2}};  // collinear only
  EXPECT_EQ(CleanFrame(g).status().code(), StatusCode::kInvalidData);
  Frame h = test::MakeCube();
  h.triangles.push_back({0, 1, 99});
  EXPECT_EQ(CleanFrame(h).status().code(), StatusCode::kInvalidArgument);
  CleanOptions o;
  o.weld_tolerance = -1;
  EXPECT_EQ(CleanFrame(test::MakeCube(), o).status().code(), StatusCode::kInvalidArgument);
}

// WeldFrame (rules 1-3, what a one-node skin binding needs) fails where
// CleanFrame fails and welds as it does: on every failing frame above, on
// a frame of duplicate faces only (rule 4 keeps one, so both succeed), and
// on seams, non-finite vertices and a welded degenerate face.
TEST(CleanFrame, WeldFrameFailsWhereCleanFrameFailsAndWeldsTheSame) {
  std::vector<std::pair<Frame, CleanOptions>> cases;
  Frame nonfinite;
  nonfinite.positions = {Vec3(std::nan(""), 0, 0), Vec3(INFINITY, 0, 0), Vec3(0, 0, 0)};
  nonfinite.triangles = {{0, 1, 2}};
  cases.push_back({nonfinite, {}});
  Frame collinear;
  collinear.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0)};
  collinear.triangles = {{0, 1, 2}};
  cases.push_back({collinear, {}});
  Frame out_of_range = test::MakeCube();
  out_of_range.triangles.push_back({0, 1, 99});
  cases.push_back({out_of_range, {}});
  CleanOptions negative;
  negative.weld_tolerance = -1;
  cases.push_back({test::MakeCube(), negative});
  Frame duplicates;
  duplicates.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  duplicates.triangles = {{0, 1, 2}, {2, 1, 0}, {1, 2, 0}};
  cases.push_back({duplicates, {}});
  Frame mixed = SeamSquare();
  mixed.positions.push_back(Vec3(std::nan(""), 0, 0));
  mixed.positions.push_back(Vec3(0, 0, 1e-12));  // welds onto vertex 0
  mixed.triangles.push_back({4, 6, 0});
  mixed.triangles.push_back({4, 5, 7});
  cases.push_back({mixed, {}});
  size_t succeeded = 0;
  for (const auto& [frame, options] : cases) {
    const auto clean = CleanFrame(frame, options);
    const auto weld = WeldFrame(frame, options);
    ASSERT_EQ(weld.status().code(), clean.status().code()) << clean.status().ToString();
    if (!clean.ok()) continue;
    ++succeeded;
    EXPECT_EQ(weld->frame_to_welded, clean->frame_to_welded);
    EXPECT_EQ(weld->welded_to_frame, clean->welded_to_frame);
    EXPECT_EQ(weld->positions, clean->positions);
  }
  EXPECT_EQ(succeeded, 2u);
}

}  // namespace
}  // namespace amrg

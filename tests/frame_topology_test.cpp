// Stage 1, topology (src/frame_topology.h): the oriented-manifold test that
// lets the reader skip OpenMesh's importer gives the importer's own result.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "amrg/shapes.h"
#include "frame_topology.h"

namespace amrg {
namespace {

struct Split {
  std::vector<Triangle> triangles;
  std::vector<uint32_t> duplicate_of;
};

Split ThroughOpenMesh(size_t nv, std::vector<Triangle> triangles) {
  StatusOr<std::vector<uint32_t>> d = SplitFacesThroughOpenMesh(nv, triangles, "test");
  EXPECT_TRUE(d.ok()) << d.status().message();
  return {std::move(triangles), d.ok() ? *d : std::vector<uint32_t>{}};
}

Split WithShortcut(size_t nv, std::vector<Triangle> triangles) {
  StatusOr<std::vector<uint32_t>> d = SplitNonManifoldFaces(nv, triangles, "test");
  EXPECT_TRUE(d.ok()) << d.status().message();
  return {std::move(triangles), d.ok() ? *d : std::vector<uint32_t>{}};
}

std::vector<Frame> Shapes() {
  return {MakeIcosphere(3), MakeCylinder(1.0, 3.0, 24, 10), MakeCube(6), MakeStarFigure(2)};
}

TEST(FrameTopology, ManifoldShapesInAnyFaceOrderAreTakenAsTheyAre) {
  std::mt19937 rng(7);
  for (const Frame& shape : Shapes()) {
    const size_t nv = shape.positions.size();
    ASSERT_TRUE(IsOrientedManifold(nv, shape.triangles));
    std::vector<Triangle> t = shape.triangles;
    for (int order = 0; order < 40; ++order) {
      std::shuffle(t.begin(), t.end(), rng);
      for (Triangle& f : t) std::rotate(f.begin(), f.begin() + rng() % 3, f.end());  // same orientation
      ASSERT_TRUE(IsOrientedManifold(nv, t));
      const Split s = ThroughOpenMesh(nv, t);
      EXPECT_TRUE(s.duplicate_of.empty()) << "order " << order << ": OpenMesh split " << s.duplicate_of.size() / 3;
      EXPECT_EQ(s.triangles, t);
    }
  }
}

TEST(FrameTopology, RecognisesWhatIsNotAnOrientedManifold) {
  // Two triangles sharing only vertex 0 (a bowtie): two fans at one vertex.
  EXPECT_FALSE(IsOrientedManifold(5, {{0, 1, 2}, {0, 3, 4}}));
  // Three triangles on one edge.
  EXPECT_FALSE(IsOrientedManifold(5, {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}}));
  // Orientation conflict: edge 0→1 twice.
  EXPECT_FALSE(IsOrientedManifold(4, {{0, 1, 2}, {0, 1, 3}}));
  // A corner named twice.
  EXPECT_FALSE(IsOrientedManifold(3, {{0, 1, 1}}));
  // Two closed fans around one vertex: two tetrahedra sharing vertex 0.
  EXPECT_FALSE(IsOrientedManifold(7, {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {1, 3, 2},
                                      {0, 4, 5}, {0, 5, 6}, {0, 6, 4}, {4, 6, 5}}));
  // Still manifold: one triangle, a strip, a closed tetrahedron, isolated vertices.
  EXPECT_TRUE(IsOrientedManifold(3, {{0, 1, 2}}));
  EXPECT_TRUE(IsOrientedManifold(4, {{0, 1, 2}, {2, 1, 3}}));
  EXPECT_TRUE(IsOrientedManifold(9, {{0, 1, 2}, {0, 2, 3}, {0, 3, 1}, {1, 3, 2}}));
}

// Random damage to manifold shapes (faces removed, flipped, repeated, glued
// onto existing edges, bowties): whatever the shortcut decides, the result
// is the importer's, face for face.
TEST(FrameTopology, DamagedShapesGiveTheImportersResult) {
  std::mt19937 rng(11);
  size_t manifold_cases = 0, split_cases = 0;
  for (const Frame& shape : Shapes()) {
    const uint32_t nv = static_cast<uint32_t>(shape.positions.size());
    for (int trial = 0; trial < 60; ++trial) {
      std::vector<Triangle> t;
      static const unsigned kDropPerMille[] = {0, 2, 20, 200};
      for (const Triangle& f : shape.triangles)
        if (rng() % 1000 >= kDropPerMille[trial % 4]) t.push_back(f);
      const int edits = trial % 5;
      for (int e = 0; e < edits && !t.empty(); ++e) {
        Triangle& f = t[rng() % t.size()];
        switch (rng() % 4) {
          case 0: std::swap(f[1], f[2]); break;                  // flip one face
          case 1: t.push_back(t[rng() % t.size()]); break;       // a face twice
          case 2: t.push_back({f[1], f[0], static_cast<uint32_t>(rng() % nv)}); break;  // on an edge
          default: t.push_back({f[0], static_cast<uint32_t>(rng() % nv), static_cast<uint32_t>(rng() % nv)});
        }
      }
      t.erase(std::remove_if(t.begin(), t.end(),
                             [](const Triangle& f) { return f[0] == f[1] || f[1] == f[2] || f[2] == f[0]; }),
              t.end());
      std::shuffle(t.begin(), t.end(), rng);
      const bool manifold = IsOrientedManifold(nv, t);
      const Split reference = ThroughOpenMesh(nv, t);
      const Split shortcut = WithShortcut(nv, t);
      EXPECT_EQ(shortcut.triangles, reference.triangles) << "trial " << trial;
      EXPECT_EQ(shortcut.duplicate_of, reference.duplicate_of) << "trial " << trial;
      if (manifold) {
        EXPECT_TRUE(reference.duplicate_of.empty()) << "trial " << trial;
      }
      manifold_cases += manifold;
      split_cases += !reference.duplicate_of.empty();
    }
  }
  // Both branches were exercised.
  EXPECT_GT(manifold_cases, 20u);
  EXPECT_GT(split_cases, 20u);
}

}  // namespace
}  // namespace amrg

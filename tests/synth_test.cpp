// The test figure: determinism, connectivity modes, closed manifold surface,
// one component, star shape, hand-hip contact, texture.
#include "amrg/synth.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numeric>
#include <set>

namespace amrg {
namespace {

SynthOptions Small(bool remesh = false, bool contact = false) {
  SynthOptions o;
  o.frames = 20;
  o.triangles = 6000;
  o.remesh = remesh;
  o.contact = contact;
  return o;
}

struct Topology {
  bool closed = true;          // every edge has exactly two triangles
  bool oriented = true;        // every directed edge appears once
  bool vertex_manifold = true; // the triangles around each vertex form one fan
  int components = 0;
  long euler = 0;              // V - E + F
  double volume = 0;           // signed; > 0 for outward normals
};

Topology Analyse(const Frame& f) {
  Topology t;
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (const Triangle& tr : f.triangles)
    for (int c = 0; c < 3; ++c) directed[{tr[c], tr[(c + 1) % 3]}]++;
  for (const auto& [e, n] : directed) {
    if (n != 1) t.oriented = false;
    if (!directed.count({e.second, e.first})) t.closed = false;
  }
  const long edges = static_cast<long>(directed.size()) / 2;
  t.euler = static_cast<long>(f.vertex_count()) - edges + static_cast<long>(f.triangle_count());
  // Vertex fans: around v, link edges (a -> b) of its triangles form one cycle.
  std::vector<std::map<uint32_t, uint32_t>> link(f.vertex_count());
  for (const Triangle& tr : f.triangles)
    for (int c = 0; c < 3; ++c) link[tr[c]][tr[(c + 1) % 3]] = tr[(c + 2) % 3];
  for (size_t v = 0; v < f.vertex_count(); ++v) {
    if (link[v].empty()) {
      t.vertex_manifold = false;  // unused vertex
      continue;
    }
    uint32_t start = link[v].begin()->first, cur = start;
    size_t steps = 0;
    do {
      auto it = link[v].find(cur);
      if (it == link[v].end()) break;
      cur = it->second;
      ++steps;
    } while (cur != start && steps <= link[v].size());
    if (cur != start || steps != link[v].size()) t.vertex_manifold = false;
  }
  // Components by union-find.
  std::vector<uint32_t> parent(f.vertex_count());
  std::iota(parent.begin(), parent.end(), 0u);
  std::function<uint32_t(uint32_t)> find = [&](uint32_t x) {
    return parent[x] == x ? x : parent[x] = find(parent[x]);
  };
  for (const Triangle& tr : f.triangles) {
    parent[find(tr[1])] = find(tr[0]);
    parent[find(tr[2])] = find(tr[0]);
  }
  std::set<uint32_t> roots;
  for (uint32_t v = 0; v < f.vertex_count(); ++v) roots.insert(find(v));
  t.components = static_cast<int>(roots.size());
  for (const Triangle& tr : f.triangles)
    t.volume += f.positions[tr[0]].dot(f.positions[tr[1]].cross(f.positions[tr[2]])) / 6.0;
  return t;
}

bool IsBone(FigureBone b, std::initializer_list<FigureBone> set) {
  for (FigureBone x : set)
    if (b == x) return true;
  return false;
}

// Smallest distance between a vertex following one of `a` and one of `b`.
double MinDistance(const FigureFrame& ff, std::initializer_list<FigureBone> a,
                   std::initializer_list<FigureBone> b) {
  const Frame& f = ff.frame;
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < f.vertex_count(); ++i) {
    if (!IsBone(ff.truth.vertex_bone[i], a)) continue;
    for (size_t j = 0; j < f.vertex_count(); ++j)
      if (IsBone(ff.truth.vertex_bone[j], b))
        best = std::min(best, (f.positions[i] - f.positions[j]).norm());
  }
  return best;
}

TEST(Synth, SameSeedGivesIdenticalFrames) {
  for (bool remesh : {false, true}) {
    SynthOptions o = Small(remesh, true);
    o.texture = true;
    o.frames = 4;
    auto a = MakeFigureSequence(o);
    auto b = MakeFigureSequence(o);
    ASSERT_TRUE(a.ok() && b.ok());
    for (size_t t = 0; t < a->size(); ++t) {
      EXPECT_EQ((*a)[t].positions, (*b)[t].positions);
      EXPECT_EQ((*a)[t].triangles, (*b)[t].triangles);
      EXPECT_EQ((*a)[t].uvs, (*b)[t].uvs);
      EXPECT_EQ((*a)[t].uv_triangles, (*b)[t].uv_triangles);
    }
    o.seed = 2;
    auto c = MakeFigureSequence(o);
    ASSERT_TRUE(c.ok());
    EXPECT_NE((*a)[1].positions, (*c)[1].positions);
  }
}

TEST(Synth, FramesCanBeMadeInAnyOrder) {
  const SynthOptions o = Small(true);
  auto gen = FigureGenerator::Create(o);
  ASSERT_TRUE(gen.ok());
  auto late = gen->MakeFrame(7);
  auto seq = MakeFigureSequence(o);
  ASSERT_TRUE(late.ok() && seq.ok());
  EXPECT_EQ(late->frame.positions, (*seq)[7].positions);
  auto one = MakeFigureFrame(o, 7);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->frame.triangles, (*seq)[7].triangles);
  EXPECT_FALSE(gen->MakeFrame(20).ok());
  EXPECT_FALSE(gen->MakeFrame(-1).ok());
}

TEST(Synth, ConsistentModeKeepsConnectivity) {
  const SynthOptions o = Small();
  auto seq = MakeFigureSequence(o);
  ASSERT_TRUE(seq.ok());
  ASSERT_EQ(seq->size(), 20u);
  for (const Frame& f : *seq) {
    EXPECT_EQ(f.triangles, (*seq)[0].triangles);
    EXPECT_EQ(f.vertex_count(), (*seq)[0].vertex_count());
  }
  EXPECT_NE((*seq)[0].positions, (*seq)[5].positions);  // it moves
}

TEST(Synth, RemeshModeChangesVertexCounts) {
  auto seq = MakeFigureSequence(Small(true));
  ASSERT_TRUE(seq.ok());
  std::set<size_t> counts;
  for (const Frame& f : *seq) counts.insert(f.vertex_count());
  EXPECT_GE(counts.size(), 15u);  // 20 frames, nearly all different
}

TEST(Synth, TriangleCountFollowsTheTarget) {
  for (size_t target : {3000u, 20000u}) {
    for (bool remesh : {false, true}) {
      SynthOptions o = Small(remesh);
      o.triangles = target;
      auto f = MakeFigureFrame(o, 0);
      ASSERT_TRUE(f.ok());
      EXPECT_NEAR(static_cast<double>(f->frame.triangle_count()), double(target), 0.05 * target)
          << "remesh " << remesh;
    }
  }
}

TEST(Synth, EveryFrameIsAClosedOrientedManifoldInOneComponent) {
  for (bool remesh : {false, true}) {
    SynthOptions o = Small(remesh, true);
    auto gen = FigureGenerator::Create(o);
    ASSERT_TRUE(gen.ok());
    for (int t = 0; t < o.frames; t += 3) {
      auto ff = gen->MakeFrame(t);
      ASSERT_TRUE(ff.ok());
      const Topology topo = Analyse(ff->frame);
      EXPECT_TRUE(topo.closed) << "frame " << t;
      EXPECT_TRUE(topo.oriented) << "frame " << t;
      EXPECT_TRUE(topo.vertex_manifold) << "frame " << t;
      EXPECT_EQ(topo.components, 1) << "frame " << t;
      EXPECT_GT(topo.volume, 0.03) << "outward normals, frame " << t;
      EXPECT_LT(topo.volume, 0.08) << "frame " << t;
    }
  }
}

TEST(Synth, FigureIsAboutHumanSized) {
  auto ff = MakeFigureFrame(Small(), 0);
  ASSERT_TRUE(ff.ok());
  Vec3 lo = ff->frame.positions[0], hi = lo;
  for (const Vec3& p : ff->frame.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  EXPECT_NEAR(hi.y() - lo.y(), 1.7, 0.06);
  EXPECT_GT(hi.x() - lo.x(), 1.0);  // arms held out
  EXPECT_NEAR(lo.y(), 0.0, 0.06);   // standing on y = 0
}

TEST(Synth, StarShapeWithArmsAwayFromTheBody) {
  for (bool remesh : {false, true}) {
    SynthOptions o = Small(remesh);
    auto gen = FigureGenerator::Create(o);
    ASSERT_TRUE(gen.ok());
    for (int t = 0; t < o.frames; t += 4) {
      auto ff = gen->MakeFrame(t);
      ASSERT_TRUE(ff.ok());
      const FigureTruth& g = ff->truth;
      using FB = FigureBone;
      // Five extremities far from each other and from the pelvis.
      const Vec3 ends[5] = {g.bone_tail[int(FB::kHead)], g.hand_left, g.hand_right,
                            g.bone_tail[int(FB::kFootL)], g.bone_tail[int(FB::kFootR)]};
      for (int i = 0; i < 5; ++i) {
        EXPECT_GT((ends[i] - g.bone_head[int(FB::kPelvis)]).norm(), 0.5);
        for (int j = i + 1; j < 5; ++j) EXPECT_GT((ends[i] - ends[j]).norm(), 0.1);
      }
      // Forearms and hands clear of the torso, hips and legs.
      const double gap = MinDistance(*ff, {FB::kForearmL, FB::kForearmR},
                                     {FB::kSpine, FB::kPelvis, FB::kThighL, FB::kThighR});
      EXPECT_GT(gap, 0.1) << "remesh " << remesh << " frame " << t;
    }
  }
}

TEST(Synth, ContactBringsTheHandToTheHip) {
  for (bool remesh : {false, true}) {
    SynthOptions o = Small(remesh, true);
    o.frames = 21;  // frames 8..12 are in full contact (40 %..60 %)
    auto gen = FigureGenerator::Create(o);
    ASSERT_TRUE(gen.ok());
    for (int t : {0, 4, 8, 10, 12, 16, 20}) {
      auto ff = gen->MakeFrame(t);
      ASSERT_TRUE(ff.ok());
      const double diag = BoundingBoxDiagonal(ff->frame.positions);
      const double d = MinDistance(*ff, {FigureBone::kForearmL},
                                   {FigureBone::kPelvis, FigureBone::kThighL});
      const Topology topo = Analyse(ff->frame);
      if (t >= 8 && t <= 12) {
        EXPECT_EQ(ff->truth.contact, 1.0);
        EXPECT_LT(d, 0.01 * diag) << "remesh " << remesh << " frame " << t;
        EXPECT_LT((ff->truth.hand_left - ff->truth.hip_left).norm(), 0.06);
        // Remeshed, the hand merges with the hip: genus 1.
        EXPECT_EQ(topo.euler, remesh ? 0 : 2) << "frame " << t;
      } else {
        EXPECT_EQ(ff->truth.contact, 0.0);
        EXPECT_GT(d, 0.1 * diag) << "remesh " << remesh << " frame " << t;
        EXPECT_EQ(topo.euler, 2) << "frame " << t;
      }
    }
  }
}

TEST(Synth, WithoutContactTheHandStaysAway) {
  auto gen = FigureGenerator::Create(Small());
  ASSERT_TRUE(gen.ok());
  auto ff = gen->MakeFrame(10);
  ASSERT_TRUE(ff.ok());
  EXPECT_EQ(ff->truth.contact, 0.0);
  EXPECT_GT((ff->truth.hand_left - ff->truth.hip_left).norm(), 0.25);
}

TEST(Synth, GroundTruthFollowsTheMesh) {
  // The hand point lies inside the hand: the forearm's vertices surround it.
  auto gen = FigureGenerator::Create(Small());
  ASSERT_TRUE(gen.ok());
  for (int t : {0, 9, 19}) {
    auto ff = gen->MakeFrame(t);
    ASSERT_TRUE(ff.ok());
    double best = 1e9;
    for (size_t v = 0; v < ff->frame.vertex_count(); ++v)
      best = std::min(best, (ff->frame.positions[v] - ff->truth.hand_left).norm());
    EXPECT_GT(best, 0.015);
    EXPECT_LT(best, 0.05);
    EXPECT_EQ(ff->truth.vertex_bone.size(), ff->frame.vertex_count());
    // Bone chain: each bone's head is where its parent's tail is, except
    // the branches that start inside their parent.
    EXPECT_NEAR((ff->truth.bone_head[int(FigureBone::kForearmL)] -
                 ff->truth.bone_tail[int(FigureBone::kUpperArmL)]).norm(),
                0.0, 1e-12);
  }
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

uint32_t BigEndian32(const std::string& s, size_t at) {
  return (uint32_t(uint8_t(s[at])) << 24) | (uint32_t(uint8_t(s[at + 1])) << 16) |
         (uint32_t(uint8_t(s[at + 2])) << 8) | uint32_t(uint8_t(s[at + 3]));
}

TEST(Synth, TextureUvsAndImage) {
  for (bool remesh : {false, true}) {
    SynthOptions o = Small(remesh);
    o.texture = true;
    o.texture_size = 256;
    o.frames = 3;
    auto gen = FigureGenerator::Create(o);
    ASSERT_TRUE(gen.ok());
    auto ff = gen->MakeFrame(2);
    ASSERT_TRUE(ff.ok());
    const Frame& f = ff->frame;
    ASSERT_TRUE(f.has_uvs());
    ASSERT_EQ(f.uv_triangles.size(), f.triangle_count());
    for (const Vec2& uv : f.uvs) {
      EXPECT_GE(uv.x(), 0.0);
      EXPECT_LE(uv.x(), 1.0);
      EXPECT_GE(uv.y(), 0.0);
      EXPECT_LE(uv.y(), 1.0);
    }
    for (const Triangle& t : f.uv_triangles)
      for (uint32_t i : t) ASSERT_LT(i, f.uvs.size());
    EXPECT_EQ(f.texture_path, kFigureTextureFile);

    const std::string dir = (std::filesystem::temp_directory_path() /
                             ("amrg_synth_tex_" + std::to_string(::getpid())))
                                .string();
    std::filesystem::create_directories(dir);
    const std::string a = dir + "/a.png", b = dir + "/b.png";
    ASSERT_TRUE(gen->WriteTexture(a).ok());
    ASSERT_TRUE(gen->WriteTexture(b).ok());
    const std::string bytes = ReadAll(a);
    ASSERT_GT(bytes.size(), 33u);
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
    EXPECT_EQ(bytes.substr(12, 4), "IHDR");
    EXPECT_EQ(BigEndian32(bytes, 16), 256u);
    EXPECT_EQ(BigEndian32(bytes, 20), 256u);
    EXPECT_EQ(bytes, ReadAll(b));  // deterministic
    std::filesystem::remove_all(dir);
  }
}

TEST(Synth, VertexColours) {
  SynthOptions o = Small(true);
  o.vertex_colors = true;
  auto ff = MakeFigureFrame(o, 1);
  ASSERT_TRUE(ff.ok());
  EXPECT_EQ(ff->frame.colors.size(), ff->frame.vertex_count());
  EXPECT_FALSE(ff->frame.has_uvs());
}

TEST(Synth, RejectsBadOptions) {
  SynthOptions o = Small();
  o.frames = 0;
  EXPECT_EQ(FigureGenerator::Create(o).status().code(), StatusCode::kInvalidArgument);
  o = Small();
  o.triangles = 10;
  EXPECT_EQ(FigureGenerator::Create(o).status().code(), StatusCode::kInvalidArgument);
  o = Small();
  o.fps = 0;
  EXPECT_EQ(FigureGenerator::Create(o).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace amrg

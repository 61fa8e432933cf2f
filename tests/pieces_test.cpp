// Characters in many pieces (issue 10): pieces that touch or nearly touch
// are one shape for μ and the Reeb graph (gap bridges), small pieces follow
// the body they sit on, and after encode/decode no piece drifts apart.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <set>

#include "amrg/clean.h"
#include "amrg/codec.h"
#include "amrg/gap_bridges.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/metrics.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"
#include "amrg/synth.h"
#include "test_util.h"

namespace amrg {
namespace {

Frame Join(const Frame& a, const Frame& b) {
  Frame out = a;
  const uint32_t base = static_cast<uint32_t>(a.positions.size());
  out.positions.insert(out.positions.end(), b.positions.begin(), b.positions.end());
  for (const Triangle& t : b.triangles) out.triangles.push_back({base + t[0], base + t[1], base + t[2]});
  return out;
}

// `frame` cut into pieces by `piece_of_triangle`: each piece gets its own
// copies of its vertices (an unwelded export); the seam copies of odd pieces
// are pushed `push` along the vertex normal, so those seams nearly touch.
// `source` gets the original vertex of every copy.
Frame CutIntoPieces(const Frame& frame, const std::vector<uint32_t>& piece_of_triangle, double push,
                    std::vector<uint32_t>* source, std::vector<uint32_t>* piece_of_vertex) {
  const size_t n = frame.positions.size();
  std::vector<Vec3> normal(n, Vec3::Zero());
  std::vector<std::set<uint32_t>> pieces_at(n);
  for (size_t f = 0; f < frame.triangles.size(); ++f) {
    const Triangle& t = frame.triangles[f];
    const Vec3 nf = (frame.positions[t[1]] - frame.positions[t[0]]).cross(frame.positions[t[2]] - frame.positions[t[0]]);
    for (uint32_t v : t) normal[v] += nf, pieces_at[v].insert(piece_of_triangle[f]);
  }
  const uint32_t pieces = *std::max_element(piece_of_triangle.begin(), piece_of_triangle.end()) + 1;
  Frame out;
  source->clear();
  piece_of_vertex->clear();
  std::vector<uint32_t> copy(n);
  for (uint32_t p = 0; p < pieces; ++p) {
    std::fill(copy.begin(), copy.end(), kInvalidIndex);
    for (size_t f = 0; f < frame.triangles.size(); ++f) {
      if (piece_of_triangle[f] != p) continue;
      Triangle t;
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = frame.triangles[f][c];
        if (copy[v] == kInvalidIndex) {
          copy[v] = static_cast<uint32_t>(out.positions.size());
          const bool seam = pieces_at[v].size() > 1 && (p % 2 == 1);
          out.positions.push_back(frame.positions[v] + (seam ? push : 0.0) * normal[v].normalized());
          source->push_back(v);
          piece_of_vertex->push_back(p);
        }
        t[c] = copy[v];
      }
      out.triangles.push_back(t);
    }
  }
  return out;
}

// The generated figure's frame 0 and the same frame cut by bone.
struct CutFigure {
  Frame whole, cut;
  std::vector<uint32_t> source, piece;
  double diagonal = 0;
};

CutFigure MakeCutFigure(double push_share) {
  SynthOptions o;
  o.frames = 1;
  o.triangles = 6000;
  auto ff = MakeFigureFrame(o, 0);
  EXPECT_TRUE(ff.ok()) << ff.status().ToString();
  CutFigure c;
  c.whole = ff->frame;
  c.diagonal = BoundingBoxDiagonal(c.whole.positions);
  std::vector<uint32_t> piece_of_triangle;
  for (const Triangle& t : c.whole.triangles)
    piece_of_triangle.push_back(static_cast<uint32_t>(ff->truth.vertex_bone[t[0]]));
  c.cut = CutIntoPieces(c.whole, piece_of_triangle, push_share * c.diagonal, &c.source, &c.piece);
  return c;
}

struct Analysed {
  CleanMesh mesh;
  MuField mu;
  ReebGraph graph;
};

Analysed Analyse(const Frame& frame, const CleanOptions& clean = {}) {
  Analysed a;
  auto mesh = CleanFrame(frame, clean);
  EXPECT_TRUE(mesh.ok()) << mesh.status().ToString();
  a.mesh = *mesh;
  auto mu = ComputeMu(a.mesh);
  EXPECT_TRUE(mu.ok()) << mu.status().ToString();
  a.mu = *mu;
  auto graph = BuildReebGraph(a.mesh, a.mu);
  EXPECT_TRUE(graph.ok()) << graph.status().ToString();
  a.graph = *graph;
  return a;
}

TEST(GapBridges, JoinPiecesWithinTheGapAndNotBeyond) {
  const Frame a = test::MakeCube(1.0);
  // Diagonal about 2.4: a gap of 0.002 is 0.08 %, of 0.1 is 4 %.
  for (const auto& [gap, joined] : {std::pair<double, bool>{0.002, true}, {0.1, false}}) {
    const Frame two = Join(a, test::MakeCube(1.0, Vec3(1.0 + gap, 0.2, 0.1)));
    auto mesh = CleanFrame(two);
    ASSERT_TRUE(mesh.ok());
    EXPECT_EQ(mesh->report.pieces, 2u);
    EXPECT_EQ(mesh->report.components, joined ? 1u : 2u) << "gap " << gap;
    EXPECT_EQ(mesh->report.bridges > 0, joined) << "gap " << gap;
    for (const GapBridge& b : mesh->bridges) {
      EXPECT_LT(b.a, b.b);
      EXPECT_NE(mesh->piece[b.a], mesh->piece[b.b]);
      EXPECT_NEAR(b.length, (mesh->positions[b.a] - mesh->positions[b.b]).norm(), 1e-12);
    }
  }
  // Bridges off: two components whatever the gap.
  CleanOptions none;
  none.bridge_gap = 0;
  auto mesh = CleanFrame(Join(a, test::MakeCube(1.0, Vec3(1.002, 0, 0))), none);
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->report.components, 2u);
  EXPECT_TRUE(mesh->bridges.empty());
}

TEST(GapBridges, OnePieceHasNone) {
  auto mesh = CleanFrame(MakeIcosphere(2));
  ASSERT_TRUE(mesh.ok());
  EXPECT_EQ(mesh->report.pieces, 1u);
  EXPECT_TRUE(mesh->bridges.empty());
}

TEST(Pieces, MuOfAFigureCutWithASmallGapIsCloseToTheWeldedFigure) {
  // Seams pushed 0.1 % of the diagonal apart: below the bridge gap.
  const CutFigure c = MakeCutFigure(0.001);
  const Analysed whole = Analyse(c.whole);
  CleanOptions no_bridges;
  no_bridges.bridge_gap = 0;
  double mean_without_bridges = 0;
  for (const CleanOptions& clean : {CleanOptions(), no_bridges}) {
    const Analysed cut = Analyse(c.cut, clean);
    EXPECT_GE(cut.mesh.report.pieces, 10u);
    double sum = 0, worst = 0;
    for (size_t v = 0; v < c.cut.positions.size(); ++v) {
      const double mu_cut = cut.mu.mu[cut.mesh.frame_to_welded[v]];
      const double mu_whole = whole.mu.mu[whole.mesh.frame_to_welded[c.source[v]]];
      sum += std::abs(mu_cut - mu_whole);
      worst = std::max(worst, std::abs(mu_cut - mu_whole));
    }
    if (clean.bridge_gap == 0) {
      mean_without_bridges = sum / c.cut.positions.size();
      continue;
    }
    EXPECT_EQ(cut.mesh.report.components, 1u);
    EXPECT_LT(sum / c.cut.positions.size(), 0.02);
    EXPECT_LT(worst, 0.1);
  }
  // Normalised per piece (what μ was before gap bridges), every piece spans
  // [0, 1]: far from the welded figure's μ.
  EXPECT_GT(mean_without_bridges, 0.1);
}

bool GraphIsConnected(const ReebGraph& graph) {
  const auto& nodes = graph.finest().nodes;
  std::vector<int> seen(nodes.size(), 0);
  std::vector<int> stack{0};
  seen[0] = 1;
  while (!stack.empty()) {
    const int k = stack.back();
    stack.pop_back();
    for (int m : nodes[k].neighbors)
      if (!seen[m]) seen[m] = 1, stack.push_back(m);
  }
  return std::accumulate(seen.begin(), seen.end(), 0) == static_cast<int>(nodes.size());
}

TEST(Pieces, GraphNodesSpanPiecesAndTheGraphIsConnected) {
  const CutFigure c = MakeCutFigure(0.001);
  const Analysed whole = Analyse(c.whole), cut = Analyse(c.cut);
  const auto& nodes = cut.graph.finest().nodes;
  std::vector<std::set<uint32_t>> pieces_of_node(nodes.size());
  for (size_t v = 0; v < c.cut.positions.size(); ++v) {
    const uint32_t node = cut.graph.vertex_node[cut.mesh.frame_to_welded[v]];
    ASSERT_NE(node, kInvalidIndex);
    pieces_of_node[node].insert(c.piece[v]);
  }
  size_t spanning = 0;
  for (const auto& p : pieces_of_node) spanning += p.size() > 1;
  EXPECT_GE(spanning, 5u) << "nodes spanning two or more pieces";
  // One connected graph, as for the welded figure, with a similar size;
  // without bridges the pieces whose seams were pushed apart fall apart.
  EXPECT_TRUE(GraphIsConnected(cut.graph));
  CleanOptions no_bridges;
  no_bridges.bridge_gap = 0;
  EXPECT_FALSE(GraphIsConnected(Analyse(c.cut, no_bridges).graph));
  const double ratio = static_cast<double>(nodes.size()) / whole.graph.finest().nodes.size();
  EXPECT_GT(ratio, 0.7);
  EXPECT_LT(ratio, 1.4);
}

TEST(Pieces, UnweldedExportWithNonManifoldEdgesIsNormalInput) {
  SynthOptions o;
  o.frames = 1;
  o.triangles = 4000;
  o.pieces = true;
  auto ff = MakeFigureFrame(o, 0);
  ASSERT_TRUE(ff.ok()) << ff.status().ToString();
  auto mesh = CleanFrame(ff->frame);
  ASSERT_TRUE(mesh.ok()) << mesh.status().ToString();
  const CleanReport& r = mesh->report;
  EXPECT_GE(r.pieces, 60u);
  EXPECT_GT(r.welded_vertices, 0u);    // exactly duplicated seams
  EXPECT_GT(r.nonmanifold_edges, 0u);  // feathers on body edges
  EXPECT_GT(r.bridges, 0u);
  // Everything within the gap is one shape; only the decorations placed
  // beyond it stay apart (every tenth of 44).
  EXPECT_LE(r.components, 1u + 4u);
  EXPECT_TRUE(ComputeMu(*mesh).ok());
}

TEST(Pieces, SmallPieceBeyondTheGapTakesTheNodeOfTheNearestBodyVertex) {
  Frame sphere = MakeIcosphere(3);
  // A 2 cm cube 0.1 off a unit sphere: 4 % of the diagonal, not bridged,
  // and tiny (left out of the graph).
  const Frame both = Join(sphere, test::MakeCube(0.02, Vec3(1.1, 0.0, 0.0)));
  const Analysed a = Analyse(both);
  EXPECT_EQ(a.mesh.report.tiny_components, 1u);
  const std::vector<uint32_t> nodes = VertexNodesWithHosts(a.mesh, a.graph);
  for (uint32_t w = 0; w < a.mesh.positions.size(); ++w) {
    if (a.graph.vertex_node[w] != kInvalidIndex) {
      EXPECT_EQ(nodes[w], a.graph.vertex_node[w]);
      continue;
    }
    uint32_t nearest = kInvalidIndex;
    double best = 1e300;
    for (uint32_t g = 0; g < a.mesh.positions.size(); ++g) {
      if (a.graph.vertex_node[g] == kInvalidIndex) continue;
      const double d = (a.mesh.positions[g] - a.mesh.positions[w]).squaredNorm();
      if (d < best) best = d, nearest = g;
    }
    EXPECT_EQ(nodes[w], a.graph.vertex_node[nearest]) << "vertex " << w;
  }
}

// ---------------------------------------------------------------- round trip

struct RoundTrip {
  std::vector<FigureFrame> original;
  std::vector<Frame> decoded;
  double diagonal = 0;
};

RoundTrip EncodeDecode(const SynthOptions& o, const EncoderOptions& eo = {}) {
  RoundTrip rt;
  test::TempDir dir;
  auto gen = FigureGenerator::Create(o);
  EXPECT_TRUE(gen.ok()) << gen.status().ToString();
  for (int t = 0; t < o.frames; ++t) {
    auto ff = gen->MakeFrame(t);
    EXPECT_TRUE(ff.ok());
    char name[32];
    std::snprintf(name, sizeof name, "/frame_%04d.obj", t);
    EXPECT_TRUE(WriteFrame(ff->frame, dir.path() + name, WriteOptions{}).ok());
    rt.original.push_back(std::move(*ff));
  }
  rt.diagonal = BoundingBoxDiagonal(rt.original[0].frame.positions);
  auto bytes = EncodeToBytes(dir.path(), eo);
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto seq = ReadContainer(*bytes);
  EXPECT_TRUE(seq.ok()) << seq.status().ToString();
  EXPECT_TRUE(BindSegments(*seq).ok());
  for (int t = 0; t < o.frames; ++t) {
    auto f = DecodeFrame(*seq, static_cast<uint32_t>(t), ReconstructMethod::kSkin);
    EXPECT_TRUE(f.ok()) << f.status().ToString();
    rt.decoded.push_back(*f);
  }
  return rt;
}

SynthOptions RoundTripOptions(bool pieces, bool remesh) {
  SynthOptions o;
  o.frames = 8, o.triangles = 4000, o.pieces = pieces, o.remesh = remesh;
  return o;
}

// Largest vertex error of the worst piece over all frames (consistent
// input: decoded vertex v is original vertex v), % of the diagonal.
double WorstPieceVertexError(const RoundTrip& rt, std::vector<double>* per_piece) {
  double worst = 0;
  per_piece->clear();
  for (size_t t = 0; t < rt.decoded.size(); ++t) {
    const FigureFrame& o = rt.original[t];
    EXPECT_EQ(rt.decoded[t].positions.size(), o.frame.positions.size());
    for (size_t v = 0; v < o.frame.positions.size() && v < rt.decoded[t].positions.size(); ++v) {
      const double e = 100.0 * (rt.decoded[t].positions[v] - o.frame.positions[v]).norm() / rt.diagonal;
      const uint32_t p = o.truth.vertex_piece.empty() ? 0 : o.truth.vertex_piece[v];
      if (per_piece->size() <= p) per_piece->resize(p + 1, 0.0);
      (*per_piece)[p] = std::max((*per_piece)[p], e);
      worst = std::max(worst, e);
    }
  }
  return worst;
}

TEST(Pieces, NoPieceDriftsAfterEncodeDecodeConsistent) {
  std::vector<double> one_piece, pieces;
  const double whole = WorstPieceVertexError(EncodeDecode(RoundTripOptions(false, false)), &one_piece);
  const double worst = WorstPieceVertexError(EncodeDecode(RoundTripOptions(true, false)), &pieces);
  ASSERT_GE(pieces.size(), 60u);
  // Within a bound comparable to the one-piece figure's largest error.
  const double bound = 1.5 * whole + 0.5;
  RecordProperty("one_piece_max_pct", std::to_string(whole));
  RecordProperty("pieces_max_pct", std::to_string(worst));
  for (size_t p = 0; p < pieces.size(); ++p) EXPECT_LT(pieces[p], bound) << "piece " << p;
  EXPECT_LT(worst, bound) << "one piece: " << whole << " %";
}

// Remeshed input: the decoded frames are the base mesh moved, so each of its
// pieces (face-connected, as decoded) is measured against the original
// frame's surface.
double WorstPieceSurfaceError(const RoundTrip& rt, size_t* piece_count) {
  double worst = 0;
  *piece_count = 0;
  for (size_t t = 0; t < rt.decoded.size(); ++t) {
    const Frame& d = rt.decoded[t];
    std::vector<uint32_t> parent(d.positions.size());
    std::iota(parent.begin(), parent.end(), 0u);
    auto find = [&](uint32_t x) {
      while (parent[x] != x) x = parent[x] = parent[parent[x]];
      return x;
    };
    for (const Triangle& tri : d.triangles)
      for (int c = 1; c < 3; ++c) parent[std::max(find(tri[0]), find(tri[c]))] = std::min(find(tri[0]), find(tri[c]));
    auto distance = DistancesToSurface(d.positions, rt.original[t].frame.positions, rt.original[t].frame.triangles);
    EXPECT_TRUE(distance.ok());
    std::map<uint32_t, double> per_piece;
    for (uint32_t v = 0; v < d.positions.size(); ++v) {
      double& e = per_piece[find(v)];
      e = std::max(e, 100.0 * (*distance)[v] / rt.diagonal);
    }
    *piece_count = std::max(*piece_count, per_piece.size());
    for (const auto& [root, e] : per_piece) worst = std::max(worst, e);
  }
  return worst;
}

TEST(Pieces, NoPieceDriftsAfterEncodeDecodeRemeshed) {
  size_t one_count = 0, count = 0, corrected_count = 0;
  EncoderOptions pose;
  pose.pose_only = true;  // the pose layer: what the pieces follow
  const double whole = WorstPieceSurfaceError(EncodeDecode(RoundTripOptions(false, true), pose), &one_count);
  const double worst = WorstPieceSurfaceError(EncodeDecode(RoundTripOptions(true, true), pose), &count);
  EXPECT_GE(count, 60u);
  RecordProperty("one_piece_max_pct", std::to_string(whole));
  RecordProperty("pieces_max_pct", std::to_string(worst));
  // The tracked figure's own error is larger here (remeshed every frame);
  // before gap bridges pieces left behind reached tens of % (issue 10).
  EXPECT_LT(worst, 2.0 * whole + 0.5) << "one piece: " << whole << " %";
  // The surface corrections (the default) bring the pieces closer still
  // (measured: 2.04 -> 1.67 %; the one-piece figure 1.14 -> 0.50 %).
  const double corrected = WorstPieceSurfaceError(EncodeDecode(RoundTripOptions(true, true)), &corrected_count);
  RecordProperty("pieces_corrected_max_pct", std::to_string(corrected));
  EXPECT_LT(corrected, worst) << "corrections moved a piece away from its surface";
}

}  // namespace
}  // namespace amrg

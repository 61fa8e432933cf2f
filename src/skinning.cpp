// Stage 6 (default): skin binding, node transforms, linear blend skinning.
// See include/amrg/reconstruct.h.
#include <Eigen/SVD>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>
#include <string>

#include "amrg/clean.h"
#include "amrg/reconstruct.h"
#include "point_grid.h"

namespace amrg {

std::vector<std::vector<uint32_t>> NodeNeighbors(const GraphDescription& graph) {
  std::vector<std::vector<uint32_t>> adj(graph.nodes.size());
  for (uint32_t k = 0; k < graph.nodes.size(); ++k)
    for (uint32_t j : graph.nodes[k].lower_neighbors) {
      if (j >= graph.nodes.size() || j == k) continue;
      adj[k].push_back(j);
      adj[j].push_back(k);
    }
  for (auto& list : adj) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  return adj;
}

namespace {
constexpr int kHops = 3;                 // neighbourhood of a node's rotation fit
constexpr double kIdentityBias = 0.01;   // relative weight of the identity in the fit
}  // namespace

std::vector<RigidTransform> NodeTransforms(const NodeTracks& tracks, const GraphDescription& graph,
                                           uint32_t frame) {
  const uint32_t n = tracks.node_count;
  std::vector<RigidTransform> transforms(n);
  const bool stored_rotations = !tracks.rotations.empty();  // observed by the tracker and stored
  // The neighbourhoods are needed only where the rotations are fitted.
  const auto adj = frame == 0 || stored_rotations ? std::vector<std::vector<uint32_t>>{} : NodeNeighbors(graph);
  std::vector<uint32_t> ring;
  std::vector<uint32_t> in_ring(frame == 0 || stored_rotations ? 0 : std::max<size_t>(n, graph.nodes.size()),
                                kInvalidIndex);  // k: in node k's ring
  for (uint32_t k = 0; k < n; ++k) {
    RigidTransform& T = transforms[k];
    T.from = tracks.position(0, k);
    T.to = tracks.position(frame, k);
    if (frame == 0 || k >= graph.nodes.size()) continue;
    if (stored_rotations) {
      T.rotation = tracks.rotations[tracks.index(frame, k)].normalized().toRotationMatrix();
      continue;
    }
    // Neighbours within kHops hops (breadth first), in a fixed order.
    ring.assign(1, k);
    in_ring[k] = k;
    size_t begin = 0;
    for (int hop = 0; hop < kHops; ++hop) {
      const size_t end = ring.size();
      for (size_t i = begin; i < end; ++i)
        for (uint32_t j : adj[ring[i]])
          if (in_ring[j] != k) in_ring[j] = k, ring.push_back(j);
      begin = end;
    }
    ring.erase(ring.begin());
    std::sort(ring.begin(), ring.end());
    if (ring.empty()) continue;
    Mat3 H = Mat3::Zero();
    double scale = 0;
    for (uint32_t j : ring) {
      const Vec3 a = tracks.position(0, j) - T.from;
      const Vec3 b = tracks.position(frame, j) - T.to;
      const double len = a.norm();
      if (len <= 0) continue;
      H += (a * b.transpose()) / len;
      scale += len;
    }
    if (scale <= 0) continue;
    // Bias toward the identity: fixes the twist about a limb's axis, which
    // collinear neighbours cannot determine, without moving what they do.
    H += kIdentityBias * scale * Mat3::Identity();
    Eigen::JacobiSVD<Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Mat3 U = svd.matrixU(), V = svd.matrixV();
    Mat3 D = Mat3::Identity();
    if ((V * U.transpose()).determinant() < 0) D(2, 2) = -1;
    T.rotation = V * D * U.transpose();
  }
  return transforms;
}

namespace {

// Nodes do not interact while they diffuse: each group of kDiffusionGroup
// nodes runs all its steps in its own compact W x kDiffusionGroup buffers
// (cache-sized where a W x M array is not), groups in parallel. Every value goes
// through exactly the operations, in the order, of a step over all nodes at
// once, so the binding is bit-identical to that (and for any thread count):
// the encoder and every decoder of every file derive the same one. This is
// most of a consistent segment's decode time. Full groups run as vectors
// across nodes (DiffuseStepFullGroup), which reorders nothing within a value.
constexpr size_t kDiffusionGroup = 8;  // a 64-byte cache line of doubles

// Vertex v's neighbours: index[offset[v] .. offset[v + 1]), in one array.
struct FlatNeighbours {
  std::vector<uint32_t> offset, index;
};

// One Jacobi step of a group, its kDiffusionGroup lanes in one vector (GCC
// and Clang vector extensions). Each lane gets ½ · its own value, then
// share · each neighbour's added in the stored order, every multiply and add
// rounded on its own (the library is built with -ffp-contract=off): the
// same bits at any vector width. GCC builds clones for wider vectors,
// picked at load time.
using Lanes = double __attribute__((vector_size(kDiffusionGroup * sizeof(double))));
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx512f", "avx2", "default")))
#endif
void DiffuseStepFullGroup(const uint32_t* offset, const uint32_t* index, size_t W, const double* cur, double* next) {
  constexpr size_t L = kDiffusionGroup;
  // kInterleave vertices at a time: each one's sum is a chain of dependent
  // adds (its own order, kept), so several chains in flight hide the add's
  // latency; the loop runs to the smallest degree, then each finishes alone.
  constexpr size_t kInterleave = 4;
  size_t v = 0;
  for (; v + kInterleave <= W; v += kInterleave) {
    Lanes sum[kInterleave];
    double share[kInterleave];
    const uint32_t* at[kInterleave];
    uint32_t degree[kInterleave], common = ~0u;
    for (size_t k = 0; k < kInterleave; ++k) {
      at[k] = index + offset[v + k];
      degree[k] = offset[v + k + 1] - offset[v + k];
      common = std::min(common, degree[k]);
      Lanes own;
      std::memcpy(&own, cur + (v + k) * L, sizeof own);
      share[k] = degree[k] ? 0.5 / static_cast<double>(degree[k]) : 0.0;
      sum[k] = degree[k] ? 0.5 * own : own;
    }
    Lanes in;
    for (uint32_t j = 0; j < common; ++j)
      for (size_t k = 0; k < kInterleave; ++k) {
        std::memcpy(&in, cur + size_t{at[k][j]} * L, sizeof in);
        sum[k] += share[k] * in;
      }
    for (size_t k = 0; k < kInterleave; ++k) {
      for (uint32_t j = common; j < degree[k]; ++j) {
        std::memcpy(&in, cur + size_t{at[k][j]} * L, sizeof in);
        sum[k] += share[k] * in;
      }
      std::memcpy(next + (v + k) * L, &sum[k], sizeof sum[k]);
    }
  }
  for (; v < W; ++v) {
    const uint32_t* begin = index + offset[v];
    const uint32_t* end = index + offset[v + 1];
    Lanes own, in;
    std::memcpy(&own, cur + v * L, sizeof own);
    Lanes sum = own;
    if (begin != end) {
      const double share = 0.5 / static_cast<double>(end - begin);
      sum = 0.5 * own;
      for (const uint32_t* u = begin; u != end; ++u) {
        std::memcpy(&in, cur + size_t{*u} * L, sizeof in);
        sum += share * in;
      }
    }
    std::memcpy(next + v * L, &sum, sizeof sum);
  }
}

// A node's weight at a vertex, in the order the binding keeps them: larger
// weight first, then the lower node.
struct NodeWeight {
  double weight = -1;  // below every real weight (≥ 0): an empty slot
  uint32_t node = kInvalidIndex;
};
bool Before(const NodeWeight& a, const NodeWeight& b) {
  return a.weight != b.weight ? a.weight > b.weight : a.node < b.node;
}
using Strongest = std::array<NodeWeight, SkinBinding::kMaxInfluences>;

// Nodes [first, first + n) diffused through `steps` steps from their start
// vertices (weight 1 where start_node names the node, 0 elsewhere), then
// each vertex's weights offered to its `strongest` under `merge`. A group of
// fewer than kDiffusionGroup nodes (the last) fills its other lanes with
// zeros, which stay zero and touch no real lane. The strongest few of a
// total order do not depend on the order they are offered in, so groups may
// merge in any order.
void DiffuseGroup(const FlatNeighbours& adj, int steps, uint32_t first, size_t n,
                  const std::vector<uint32_t>& start_node, size_t keep, std::mutex& merge,
                  std::vector<Strongest>& strongest) {
  constexpr size_t L = kDiffusionGroup;
  const size_t W = adj.offset.size() - 1;
  std::vector<double> cur(W * L, 0.0), next(W * L);
  for (size_t v = 0; v < W; ++v)
    if (start_node[v] - first < n) cur[v * L + (start_node[v] - first)] = 1.0;
  for (int s = 0; s < steps; ++s) {
    DiffuseStepFullGroup(adj.offset.data(), adj.index.data(), W, cur.data(), next.data());
    cur.swap(next);
  }
  std::lock_guard<std::mutex> lock(merge);
  for (size_t v = 0; v < W; ++v) {
    Strongest& best = strongest[v];
    for (size_t j = 0; j < n; ++j) {
      NodeWeight c{cur[v * L + j], first + static_cast<uint32_t>(j)};
      if (!Before(c, best[keep - 1])) continue;
      size_t at = keep - 1;
      for (; at > 0 && Before(c, best[at - 1]); --at) best[at] = best[at - 1];
      best[at] = c;
    }
  }
}

}  // namespace

StatusOr<SkinBinding> ComputeSkinBinding(const Frame& base, const std::vector<uint32_t>& vertex_node,
                                         uint32_t node_count, const SkinOptions& options) {
  if (vertex_node.size() != base.positions.size())
    return InvalidArgument("skin binding: vertex_node has " + std::to_string(vertex_node.size()) +
                           " entries for " + std::to_string(base.positions.size()) + " vertices");
  if (node_count == 0) return InvalidArgument("skin binding: no nodes");
  // Diffuse on the welded surface so seam duplicates share one weight vector.
  CleanOptions clean;
  clean.bridge_gap = options.bridge_gap;
  const size_t M = node_count;
  // One node (a still segment, every keyframe of a remeshed capture):
  // whatever the diffusion does, every welded vertex keeps a positive weight
  // on it alone, which quantises to weight_one. The same binding as the
  // steps below give, and the same failures, from the weld alone.
  AMRG_ASSIGN_OR_RETURN(CleanMesh mesh, M == 1 ? WeldFrame(base, clean) : CleanFrame(base, clean));
  const size_t W = mesh.positions.size();
  // Every welded vertex starts with weight 1 on one node: the node of its
  // first base vertex in the graph (a seed).
  std::vector<uint32_t> start_node(W, kInvalidIndex);
  std::vector<uint32_t> seeds;
  for (size_t v = 0; v < base.positions.size(); ++v) {
    const uint32_t w = mesh.frame_to_welded[v];
    if (w == kInvalidIndex || vertex_node[v] == kInvalidIndex || vertex_node[v] >= M || start_node[w] != kInvalidIndex)
      continue;
    start_node[w] = vertex_node[v];
    seeds.push_back(w);
  }
  if (seeds.empty()) return InvalidArgument("skin binding: no vertex belongs to a node");
  if (M == 1) {
    SkinBinding binding;
    binding.vertices.resize(base.positions.size());
    for (size_t v = 0; v < base.positions.size(); ++v)
      if (mesh.frame_to_welded[v] != kInvalidIndex) binding.vertices[v][0] = {0, binding.weight_one};
    return binding;
  }

  // Uniform-weight Jacobi diffusion; S steps reach σ = sqrt(S⟨ℓ²⟩/2).
  std::vector<std::vector<uint32_t>> adj(W);
  double sum_sq = 0;
  size_t edges = 0;
  for (const Triangle& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = t[c], b = t[(c + 1) % 3];
      adj[a].push_back(b);
      adj[b].push_back(a);
      sum_sq += (mesh.positions[a] - mesh.positions[b]).squaredNorm();
      ++edges;
    }

  // Welded vertices outside the graph start as the nearest seed does (the
  // lowest on ties), found in a grid of about an edge's cell.
  if (seeds.size() < W) {
    std::sort(seeds.begin(), seeds.end());
    const double cell = edges > 0 ? std::sqrt(sum_sq / static_cast<double>(edges)) : 0.0;
    const internal::PointGrid grid(mesh.positions, seeds, std::isfinite(cell) && cell > 0 ? cell : 1.0);
    for (uint32_t w = 0; w < W; ++w) {
      if (start_node[w] != kInvalidIndex) continue;  // a seed
      uint32_t best = grid.Nearest(mesh.positions[w]);
      // As a scan from 1e300 would: no seed strictly nearer, the first.
      if (best == kInvalidIndex || !((mesh.positions[best] - mesh.positions[w]).squaredNorm() < 1e300)) best = seeds[0];
      start_node[w] = start_node[best];
    }
  }

  // Bridges join the neighbourhoods but not the step count (a mesh of one
  // piece has none, so its binding is what it always was).
  for (const GapBridge& b : mesh.bridges) {
    adj[b.a].push_back(b.b);
    adj[b.b].push_back(b.a);
  }
  for (auto& list : adj) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  int steps = 0;
  if (edges > 0 && options.spread > 0) {
    const double sigma = options.spread * std::sqrt(mesh.total_area / static_cast<double>(M));
    steps = std::min(options.max_steps, static_cast<int>(std::lround(2.0 * sigma * sigma / (sum_sq / edges))));
  }
  // Diffusion by groups of nodes (DiffuseGroup), each vertex keeping its
  // strongest few.
  FlatNeighbours flat;
  flat.offset.assign(W + 1, 0);
  for (size_t v = 0; v < W; ++v) flat.offset[v + 1] = flat.offset[v] + static_cast<uint32_t>(adj[v].size());
  flat.index.reserve(flat.offset[W]);
  for (const auto& list : adj) flat.index.insert(flat.index.end(), list.begin(), list.end());
  adj = {};
  const size_t keep = std::min<size_t>(SkinBinding::kMaxInfluences, M);
  std::vector<Strongest> strongest(W);
  std::mutex merge;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, (M + kDiffusionGroup - 1) / kDiffusionGroup, 1),
                    [&](const tbb::blocked_range<size_t>& groups) {
    for (size_t g = groups.begin(); g < groups.end(); ++g) {
      const size_t first = g * kDiffusionGroup, n = std::min(kDiffusionGroup, M - first);
      DiffuseGroup(flat, steps, static_cast<uint32_t>(first), n, start_node, keep, merge, strongest);
    }
  });

  // The strongest weights of each welded vertex, quantised to sum to weight_one.
  SkinBinding binding;
  binding.vertices.resize(base.positions.size());
  std::vector<std::array<SkinInfluence, SkinBinding::kMaxInfluences>> welded(W);
  for (size_t v = 0; v < W; ++v) {
    const Strongest& best = strongest[v];
    double total = 0;
    for (size_t i = 0; i < keep; ++i) total += best[i].weight;
    auto& out = welded[v];
    int used = 0, sum = 0;
    for (size_t i = 0; i < keep && total > 0; ++i) {
      const int q = static_cast<int>(std::lround(binding.weight_one * best[i].weight / total));
      if (q <= 0) continue;
      out[used].node = best[i].node;
      out[used].weight = static_cast<uint16_t>(q);
      sum += q;
      ++used;
    }
    if (used > 0) out[0].weight = static_cast<uint16_t>(out[0].weight + (binding.weight_one - sum));
  }
  for (size_t v = 0; v < base.positions.size(); ++v) {
    const uint32_t w = mesh.frame_to_welded[v];
    if (w != kInvalidIndex) binding.vertices[v] = welded[w];
  }
  return binding;
}

StatusOr<bool> HasGapBridges(const Frame& base, double bridge_gap) {
  if (!(bridge_gap > 0)) return false;
  CleanOptions clean;
  clean.bridge_gap = bridge_gap;
  AMRG_ASSIGN_OR_RETURN(CleanMesh mesh, CleanFrame(base, clean));
  return !mesh.bridges.empty();
}

Status ReconstructSkin(const EncodedSegment& segment, uint32_t frame, std::vector<Vec3>& positions) {
  const Frame& base = segment.base_mesh.mesh;
  const SkinBinding& binding = segment.binding;
  if (binding.vertices.size() != base.positions.size())
    return InvalidData("segment has no skin binding for its " + std::to_string(base.positions.size()) +
                       " base vertices");
  SkinPositions(base.positions, binding, NodeTransforms(segment.tracks, segment.graph, frame), positions);
  return Status::Ok();
}

void SkinPositions(const std::vector<Vec3>& base, const SkinBinding& binding,
                   const std::vector<RigidTransform>& transforms, std::vector<Vec3>& positions) {
  const double one = binding.weight_one;
  positions.resize(base.size());
  for (size_t v = 0; v < base.size(); ++v) {
    const Vec3& x = base[v];
    Vec3 p = Vec3::Zero();
    double total = 0;
    if (v < binding.vertices.size())
      for (const SkinInfluence& in : binding.vertices[v]) {
        if (in.weight == 0 || in.node >= transforms.size()) continue;
        p += (in.weight / one) * transforms[in.node].Apply(x);
        total += in.weight / one;
      }
    positions[v] = total > 0 ? Vec3(p / total) : x;
  }
}

Status Reconstruct(const EncodedSegment& segment, uint32_t frame, ReconstructMethod method,
                   std::vector<Vec3>& positions) {
  if (frame >= segment.tracks.frame_count)
    return InvalidArgument("frame " + std::to_string(frame) + " is outside the segment's " +
                           std::to_string(segment.tracks.frame_count) + " frames");
  return method == ReconstructMethod::kPaper ? ReconstructPaper(segment, frame, positions)
                                             : ReconstructSkin(segment, frame, positions);
}

}  // namespace amrg

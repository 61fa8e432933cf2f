// Stage 6 (default): skin binding, node transforms, linear blend skinning.
// See include/amrg/reconstruct.h.
#include <Eigen/SVD>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <string>

#include "amrg/clean.h"
#include "amrg/reconstruct.h"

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
// nodes runs all its steps in its own compact W x n buffers (cache-sized
// where the whole W x M array is not), groups in parallel. Every value goes
// through exactly the operations, in the order, of a step over all nodes at
// once, so the binding is bit-identical to that (and for any thread count):
// the encoder and every decoder of every file derive the same one. This is
// most of a consistent segment's decode time. kWidth > 0 fixes the group's
// width at compile time (the full groups: unrolled, vectorised across nodes,
// which reorders nothing within a value); 0 takes n as it comes.
constexpr size_t kDiffusionGroup = 8;  // even: DiffuseGroup works in pairs

// Vertex v's neighbours: index[offset[v] .. offset[v + 1]), in one array.
struct FlatNeighbours {
  std::vector<uint32_t> offset, index;
};

using Pair = double __attribute__((vector_size(2 * sizeof(double))));
Pair LoadPair(const double* p) {
  Pair v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

template <size_t kWidth>
void DiffuseGroup(const FlatNeighbours& adj, int steps, size_t first, size_t M, size_t width,
                  std::vector<double>& weight) {
  const size_t n = kWidth > 0 ? kWidth : width;
  const size_t W = adj.offset.size() - 1;
  const uint32_t* offset = adj.offset.data();
  const uint32_t* index = adj.index.data();
  std::vector<double> cur(W * n), next(W * n);
  for (size_t v = 0; v < W; ++v) std::copy_n(&weight[v * M + first], n, &cur[v * n]);
  for (int s = 0; s < steps; ++s) {
    for (size_t v = 0; v < W; ++v) {
      double* out = &next[v * n];
      const double* own = &cur[v * n];
      const uint32_t* begin = index + offset[v];
      const uint32_t* end = index + offset[v + 1];
      if (begin == end) {
        std::copy(own, own + n, out);
        continue;
      }
      const double share = 0.5 / static_cast<double>(end - begin);
      if constexpr (kWidth > 0) {
        // Pairs of lanes (GCC/Clang vector extensions) held in registers:
        // each lane does what the loop below does to its value (a multiply,
        // then an add), so the bits are the same.
        static_assert(kWidth % 2 == 0, "a whole number of pairs");
        constexpr size_t kPairs = kWidth / 2;
        Pair sum[kPairs];
        for (size_t j = 0; j < kPairs; ++j) sum[j] = 0.5 * LoadPair(own + 2 * j);
        for (const uint32_t* u = begin; u != end; ++u) {
          const double* in = &cur[*u * kWidth];
          for (size_t j = 0; j < kPairs; ++j) sum[j] += share * LoadPair(in + 2 * j);
        }
        std::memcpy(out, sum, sizeof sum);
      } else {
        for (size_t j = 0; j < n; ++j) out[j] = 0.5 * own[j];
        for (const uint32_t* u = begin; u != end; ++u) {
          const double* in = &cur[*u * n];
          for (size_t j = 0; j < n; ++j) out[j] += share * in[j];
        }
      }
    }
    cur.swap(next);
  }
  for (size_t v = 0; v < W; ++v) std::copy_n(&cur[v * n], n, &weight[v * M + first]);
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
  AMRG_ASSIGN_OR_RETURN(CleanMesh mesh, CleanFrame(base, clean));
  const size_t W = mesh.positions.size();
  const size_t M = node_count;
  std::vector<double> weight(W * M, 0.0);
  std::vector<bool> seeded(W, false);
  for (size_t v = 0; v < base.positions.size(); ++v) {
    const uint32_t w = mesh.frame_to_welded[v];
    if (w == kInvalidIndex || vertex_node[v] == kInvalidIndex || vertex_node[v] >= M || seeded[w]) continue;
    weight[w * M + vertex_node[v]] = 1.0;
    seeded[w] = true;
  }
  // Welded vertices outside the graph copy the nearest seeded vertex.
  std::vector<uint32_t> seeds;
  for (uint32_t w = 0; w < W; ++w)
    if (seeded[w]) seeds.push_back(w);
  if (seeds.empty()) return InvalidArgument("skin binding: no vertex belongs to a node");
  if (M == 1) {
    // One node (a still segment): whatever the diffusion does, every welded
    // vertex keeps a positive weight on it alone, which quantises to
    // weight_one. The same binding as the steps below give, without them.
    SkinBinding binding;
    binding.vertices.resize(base.positions.size());
    for (size_t v = 0; v < base.positions.size(); ++v)
      if (mesh.frame_to_welded[v] != kInvalidIndex) binding.vertices[v][0] = {0, binding.weight_one};
    return binding;
  }
  for (uint32_t w = 0; w < W; ++w) {
    if (seeded[w]) continue;
    uint32_t best = seeds[0];
    double best_d = 1e300;
    for (uint32_t s : seeds) {
      const double d = (mesh.positions[s] - mesh.positions[w]).squaredNorm();
      if (d < best_d) best_d = d, best = s;
    }
    std::copy(weight.begin() + best * M, weight.begin() + (best + 1) * M, weight.begin() + w * M);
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
  // Diffusion by groups of nodes (DiffuseGroup).
  FlatNeighbours flat;
  flat.offset.assign(W + 1, 0);
  for (size_t v = 0; v < W; ++v) flat.offset[v + 1] = flat.offset[v] + static_cast<uint32_t>(adj[v].size());
  flat.index.reserve(flat.offset[W]);
  for (const auto& list : adj) flat.index.insert(flat.index.end(), list.begin(), list.end());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, (M + kDiffusionGroup - 1) / kDiffusionGroup, 1),
                    [&](const tbb::blocked_range<size_t>& groups) {
    for (size_t g = groups.begin(); g < groups.end(); ++g) {
      const size_t first = g * kDiffusionGroup, n = std::min(kDiffusionGroup, M - first);
      if (n == kDiffusionGroup)
        DiffuseGroup<kDiffusionGroup>(flat, steps, first, M, kDiffusionGroup, weight);
      else
        DiffuseGroup<0>(flat, steps, first, M, n, weight);
    }
  });

  // Four largest weights per welded vertex, quantised to sum to weight_one.
  SkinBinding binding;
  binding.vertices.resize(base.positions.size());
  std::vector<std::array<SkinInfluence, SkinBinding::kMaxInfluences>> welded(W);
  std::vector<uint32_t> order(M);
  for (size_t v = 0; v < W; ++v) {
    const double* w = &weight[v * M];
    std::iota(order.begin(), order.end(), 0u);
    const size_t keep = std::min<size_t>(SkinBinding::kMaxInfluences, M);
    std::partial_sort(order.begin(), order.begin() + keep, order.end(), [&](uint32_t a, uint32_t b) {
      return w[a] != w[b] ? w[a] > w[b] : a < b;
    });
    double total = 0;
    for (size_t i = 0; i < keep; ++i) total += w[order[i]];
    auto& out = welded[v];
    int used = 0, sum = 0;
    for (size_t i = 0; i < keep && total > 0; ++i) {
      const int q = static_cast<int>(std::lround(binding.weight_one * w[order[i]] / total));
      if (q <= 0) continue;
      out[used].node = order[i];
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

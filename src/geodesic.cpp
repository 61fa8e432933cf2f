// Stage 2: μ, the integral geodesic function. See include/amrg/geodesic.h.
#include "amrg/geodesic.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <queue>
#include <string>
#include <utility>

namespace amrg {

namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Farthest-point sampling in 3D over one component's vertices. Deterministic:
// ties go to the lowest vertex id. The start vertex is the one farthest from
// the component's area centroid, which moves rigidly with the mesh.
std::vector<uint32_t> FarthestPointSample(const CleanMesh& mesh, const std::vector<uint32_t>& vertices,
                                          const std::vector<double>& vertex_area, int count) {
  std::vector<uint32_t> picked;
  if (vertices.empty() || count <= 0) return picked;
  Vec3 centroid = Vec3::Zero();
  double area = 0;
  for (uint32_t v : vertices) {
    centroid += vertex_area[v] * mesh.positions[v];
    area += vertex_area[v];
  }
  if (area > 0) centroid /= area;

  std::vector<double> nearest(vertices.size(), kInfinity);
  size_t first = 0;
  double best = -1;
  for (size_t i = 0; i < vertices.size(); ++i) {
    double d = (mesh.positions[vertices[i]] - centroid).squaredNorm();
    if (d > best) best = d, first = i;
  }
  size_t next = first;
  for (int k = 0; k < count && k < static_cast<int>(vertices.size()); ++k) {
    picked.push_back(vertices[next]);
    const Vec3 p = mesh.positions[vertices[next]];
    best = -1;
    size_t arg = 0;
    for (size_t i = 0; i < vertices.size(); ++i) {
      nearest[i] = std::min(nearest[i], (mesh.positions[vertices[i]] - p).squaredNorm());
      if (nearest[i] > best) best = nearest[i], arg = i;
    }
    if (best <= 0) break;  // every vertex already picked (tiny component)
    next = arg;
  }
  return picked;
}

// Sorts items by (lo(x), then less) with a counting pass on lo ∈ [0, n) and
// tiny per-bucket sorts: linear in practice, where one std::sort over all
// edges was a fifth of μ's time.
template <typename T, typename Lo, typename Less>
void BucketSort(std::vector<T>& items, size_t n, Lo lo, Less less) {
  std::vector<uint32_t> start(n + 1, 0);
  for (const T& x : items) ++start[lo(x) + 1];
  for (size_t i = 0; i < n; ++i) start[i + 1] += start[i];
  std::vector<uint32_t> cursor(start.begin(), start.end() - 1);
  std::vector<T> out(items.size());
  for (const T& x : items) out[cursor[lo(x)]++] = x;
  for (size_t i = 0; i < n; ++i)
    if (start[i + 1] - start[i] > 1) std::sort(out.begin() + start[i], out.begin() + start[i + 1], less);
  items.swap(out);
}

}  // namespace

EdgeGraph BuildEdgeGraph(const CleanMesh& mesh) {
  const size_t n = mesh.positions.size();
  // Mesh edges plus, for each interior edge (a, b) with opposite corners c
  // and d, the straight line c-d of the two triangles unfolded into a plane,
  // when that line crosses the segment a-b (so it stays on the surface).
  // Those shortcuts cut Dijkstra's metrication error (paths bound to mesh
  // edges overestimate geodesics by up to ~15%) to a few percent, which is
  // what makes μ stable under remeshing.
  struct Edge { uint32_t a, b; double length; };
  std::vector<Edge> edges;
  edges.reserve(mesh.triangles.size() * 5);
  std::vector<std::pair<uint64_t, uint32_t>> edge_opposite;  // (edge key, opposite corner)
  edge_opposite.reserve(mesh.triangles.size() * 3);
  for (const Triangle& t : mesh.triangles) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = t[c], b = t[(c + 1) % 3], o = t[(c + 2) % 3];
      if (a == b) continue;
      const uint32_t lo = std::min(a, b), hi = std::max(a, b);
      edges.push_back({lo, hi, (mesh.positions[a] - mesh.positions[b]).norm()});
      edge_opposite.emplace_back((static_cast<uint64_t>(lo) << 32) | hi, o);
    }
  }
  BucketSort(edge_opposite, n, [](const std::pair<uint64_t, uint32_t>& e) { return static_cast<size_t>(e.first >> 32); },
             [](const std::pair<uint64_t, uint32_t>& l, const std::pair<uint64_t, uint32_t>& r) { return l < r; });
  for (size_t i = 0; i + 1 < edge_opposite.size(); ++i) {
    if (edge_opposite[i].first != edge_opposite[i + 1].first) continue;
    if (i + 2 < edge_opposite.size() && edge_opposite[i + 2].first == edge_opposite[i].first) continue;  // non-manifold
    if (i > 0 && edge_opposite[i - 1].first == edge_opposite[i].first) continue;
    const uint32_t a = static_cast<uint32_t>(edge_opposite[i].first >> 32);
    const uint32_t b = static_cast<uint32_t>(edge_opposite[i].first & 0xffffffffu);
    const uint32_t c = edge_opposite[i].second, d = edge_opposite[i + 1].second;
    if (c == d) continue;
    const Vec3 &pa = mesh.positions[a], &pb = mesh.positions[b];
    const Vec3 ab = pb - pa;
    const double len = ab.norm();
    if (len <= 0) continue;
    const Vec3 x = ab / len;
    // 2D coordinates of c (above the line) and d (below) after unfolding.
    const Vec3 ac = mesh.positions[c] - pa, ad = mesh.positions[d] - pa;
    const double cx = ac.dot(x), cy = (ac - cx * x).norm();
    const double dx = ad.dot(x), dy = -(ad - dx * x).norm();
    if (cy <= 0 || dy >= 0) continue;
    const double cross_x = cx + (dx - cx) * (cy / (cy - dy));  // where c-d meets the line ab
    if (cross_x <= 0 || cross_x >= len) continue;
    edges.push_back({std::min(c, d), std::max(c, d), std::hypot(cx - dx, cy - dy)});
  }
  // Gap bridges: the walk from one piece to the next across the gap.
  for (const GapBridge& b : mesh.bridges) edges.push_back({b.a, b.b, b.length});
  // Keep the shortest length per vertex pair, in a fixed order.
  BucketSort(edges, n, [](const Edge& e) { return static_cast<size_t>(e.a); }, [](const Edge& l, const Edge& r) {
    return l.b != r.b ? l.b < r.b : l.length < r.length;
  });
  edges.erase(std::unique(edges.begin(), edges.end(),
                          [](const Edge& l, const Edge& r) { return l.a == r.a && l.b == r.b; }),
              edges.end());

  EdgeGraph g;
  g.offsets.assign(n + 1, 0);
  for (const Edge& e : edges) ++g.offsets[e.a + 1], ++g.offsets[e.b + 1];
  for (size_t i = 0; i < n; ++i) g.offsets[i + 1] += g.offsets[i];
  g.targets.resize(g.offsets[n]);
  g.lengths.resize(g.offsets[n]);
  std::vector<uint32_t> cursor(g.offsets.begin(), g.offsets.end() - 1);
  for (const Edge& e : edges) {
    g.targets[cursor[e.a]] = e.b, g.lengths[cursor[e.a]++] = e.length;
    g.targets[cursor[e.b]] = e.a, g.lengths[cursor[e.b]++] = e.length;
  }
  return g;
}

namespace {

// Indexed binary min-heap of vertices keyed by distance, with decrease-key:
// every vertex is in the heap at most once, so no stale entries are popped
// (the lazy-deletion std::priority_queue spent most of μ's time there).
// Ties are broken by vertex id, so the visiting order is deterministic.
class VertexHeap {
 public:
  explicit VertexHeap(size_t n) : slot_(n, kAbsent) { heap_.reserve(n); }
  bool empty() const { return heap_.empty(); }
  // Inserts v or lowers its key; `key` is the distance array.
  void Push(uint32_t v, const std::vector<double>& key) {
    if (slot_[v] == kAbsent) {
      slot_[v] = static_cast<uint32_t>(heap_.size());
      heap_.push_back(v);
    }
    SiftUp(slot_[v], key);
  }
  uint32_t Pop(const std::vector<double>& key) {
    const uint32_t top = heap_[0];
    slot_[top] = kDone;
    const uint32_t last = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) {
      heap_[0] = last;
      slot_[last] = 0;
      SiftDown(0, key);
    }
    return top;
  }
  bool Done(uint32_t v) const { return slot_[v] == kDone; }

 private:
  static constexpr uint32_t kAbsent = 0xffffffffu, kDone = 0xfffffffeu;
  static bool Less(uint32_t a, uint32_t b, const std::vector<double>& key) {
    return key[a] < key[b] || (key[a] == key[b] && a < b);
  }
  void SiftUp(uint32_t i, const std::vector<double>& key) {
    const uint32_t v = heap_[i];
    while (i > 0) {
      const uint32_t parent = (i - 1) / 2;
      if (!Less(v, heap_[parent], key)) break;
      heap_[i] = heap_[parent];
      slot_[heap_[i]] = i;
      i = parent;
    }
    heap_[i] = v;
    slot_[v] = i;
  }
  void SiftDown(uint32_t i, const std::vector<double>& key) {
    const uint32_t v = heap_[i];
    const uint32_t n = static_cast<uint32_t>(heap_.size());
    while (true) {
      uint32_t child = 2 * i + 1;
      if (child >= n) break;
      if (child + 1 < n && Less(heap_[child + 1], heap_[child], key)) ++child;
      if (!Less(heap_[child], v, key)) break;
      heap_[i] = heap_[child];
      slot_[heap_[i]] = i;
      i = child;
    }
    heap_[i] = v;
    slot_[v] = i;
  }
  std::vector<uint32_t> heap_;
  std::vector<uint32_t> slot_;
};

}  // namespace

void DijkstraDistances(const EdgeGraph& graph, uint32_t source, std::vector<double>& distance) {
  const size_t n = graph.offsets.size() - 1;
  distance.assign(n, kInfinity);
  VertexHeap heap(n);
  distance[source] = 0;
  heap.Push(source, distance);
  while (!heap.empty()) {
    const uint32_t v = heap.Pop(distance);
    const double d = distance[v];
    for (uint32_t e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const uint32_t w = graph.targets[e];
      const double nd = d + graph.lengths[e];
      if (nd < distance[w]) {
        distance[w] = nd;
        heap.Push(w, distance);
      }
    }
  }
}

std::vector<double> VertexAreas(const CleanMesh& mesh) {
  std::vector<double> area(mesh.positions.size(), 0.0);
  for (const Triangle& t : mesh.triangles) {
    const Vec3& a = mesh.positions[t[0]];
    const double third = 0.5 * (mesh.positions[t[1]] - a).cross(mesh.positions[t[2]] - a).norm() / 3.0;
    for (int c = 0; c < 3; ++c) area[t[c]] += third;
  }
  return area;
}

StatusOr<MuField> ComputeMu(const CleanMesh& mesh, const MuOptions& options) {
  if (options.base_points < 1) return InvalidArgument("mu: base points must be >= 1");
  const size_t n = mesh.positions.size();
  if (n == 0 || mesh.triangles.empty()) return InvalidData("mu: mesh has no faces");
  if (mesh.component.size() != n) return Internal("mu: mesh has no component labels");

  const std::vector<double> vertex_area = VertexAreas(mesh);
  const size_t component_count = mesh.component_area.size();
  std::vector<std::vector<uint32_t>> members(component_count);
  for (uint32_t v = 0; v < n; ++v) members[mesh.component[v]].push_back(v);

  double graph_area = 0;
  for (size_t c = 0; c < component_count; ++c)
    if (mesh.component_in_graph[c]) graph_area += mesh.component_area[c];
  if (graph_area <= 0) return InvalidData("mu: no component large enough for a graph");

  // Base points per graph component, K times its share of the area, >= 4.
  MuField field;
  std::vector<uint32_t> base_component;
  for (size_t c = 0; c < component_count; ++c) {
    if (!mesh.component_in_graph[c]) continue;
    const int k = std::max(4, static_cast<int>(std::lround(options.base_points *
                                                           mesh.component_area[c] / graph_area)));
    for (uint32_t b : FarthestPointSample(mesh, members[c], vertex_area, k)) {
      field.base_points.push_back(b);
      base_component.push_back(static_cast<uint32_t>(c));
    }
  }

  // The hot loop: one Dijkstra per base point, each into its own slot.
  const EdgeGraph graph = BuildEdgeGraph(mesh);
  const size_t K = field.base_points.size();
  std::vector<std::vector<double>> distance(K);
  auto run = [&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, K, 1), [&](const tbb::blocked_range<size_t>& range) {
      for (size_t i = range.begin(); i < range.end(); ++i)
        DijkstraDistances(graph, field.base_points[i], distance[i]);
    });
  };
  if (options.threads > 0) {
    tbb::task_arena arena(options.threads);
    arena.execute(run);
  } else {
    run();
  }

  // area(b_i): the vertex areas of the geodesic Voronoi cell of b_i
  // (nearest base point, ties to the lowest i).
  field.base_point_area.assign(K, 0.0);
  for (uint32_t v = 0; v < n; ++v) {
    double best = kInfinity;
    size_t arg = K;
    for (size_t i = 0; i < K; ++i)
      if (distance[i][v] < best) best = distance[i][v], arg = i;
    if (arg < K) field.base_point_area[arg] += vertex_area[v];
  }

  // μ(v) = Σ_i ḡ(v, b_i) area(b_i), summed in base-point order (determinism).
  // b_i stands for its whole cell, so ḡ is the mean distance from v to a
  // disc of the cell's area, ≈ sqrt(g² + (2ρ/3)²) with ρ = sqrt(area/π):
  // g far away, 2ρ/3 at the centre. The bare g would put a cone tip at every
  // base point, i.e. a spurious local minimum wherever μ is flat (a cube's
  // faces, a sphere), and each such minimum becomes a terminal node.
  field.mu_raw.assign(n, 0.0);
  for (size_t i = 0; i < K; ++i) {
    const double a = field.base_point_area[i];
    const double h = (2.0 / 3.0) * std::sqrt(a / M_PI);
    const uint32_t c = base_component[i];
    const std::vector<double>& d = distance[i];
    for (uint32_t v : members[c])
      if (std::isfinite(d[v])) field.mu_raw[v] += a * std::sqrt(d[v] * d[v] + h * h);
  }

  // Low-pass: the sum over K point sources ripples at the base-point spacing
  // (≈ shallow extrema between sources wherever μ is flat). μ is an integral
  // and smooth by nature, so the ripple is removed by diffusion on the edge
  // graph: Jacobi steps μ ← (μ + mean of neighbours)/2, enough of them to
  // spread over about one base-point spacing.
  // One step spreads by variance ≈ ⟨ℓ²⟩/2 (ℓ: graph edge lengths), so S steps
  // reach σ = sqrt(S⟨ℓ²⟩/2); S is chosen for σ = smoothing x spacing, with
  // spacing = sqrt(graph area / K).
  int steps = 0;
  if (options.smoothing > 0 && !graph.lengths.empty()) {
    double sum_sq = 0;
    for (double l : graph.lengths) sum_sq += l * l;
    const double mean_sq = sum_sq / graph.lengths.size();
    const double sigma = options.smoothing * std::sqrt(graph_area / K);
    steps = std::min(options.max_smoothing_steps, static_cast<int>(std::lround(2.0 * sigma * sigma / mean_sq)));
  }
  if (steps > 0) {
    std::vector<double> next(n);
    for (int step = 0; step < steps; ++step) {
      for (uint32_t v = 0; v < n; ++v) {
        const uint32_t b = graph.offsets[v], e = graph.offsets[v + 1];
        if (b == e) { next[v] = field.mu_raw[v]; continue; }
        double sum = 0;
        for (uint32_t k = b; k < e; ++k) sum += field.mu_raw[graph.targets[k]];
        next[v] = 0.5 * field.mu_raw[v] + 0.5 * sum / (e - b);
      }
      field.mu_raw.swap(next);
    }
  }

  // Normalise per component: (μ − μ_min) / (μ_max − μ_min), the paper's
  // choice, with the denominator floored at min_relative_span x μ_max: a
  // compact component (a sphere, where μ is constant up to quadrature noise)
  // keeps a small μ_N span and so few nodes, as paper §3.2 describes, instead
  // of having its noise stretched over all 2^R intervals.
  field.mu.assign(n, 0.0);
  for (size_t c = 0; c < component_count; ++c) {
    if (!mesh.component_in_graph[c] || members[c].empty()) continue;
    double lo = kInfinity, hi = -kInfinity;
    for (uint32_t v : members[c]) lo = std::min(lo, field.mu_raw[v]), hi = std::max(hi, field.mu_raw[v]);
    const double span = std::max(hi - lo, options.min_relative_span * hi);
    for (uint32_t v : members[c]) field.mu[v] = span > 0 ? (field.mu_raw[v] - lo) / span : 0.0;
  }
  return field;
}

}  // namespace amrg

// Stage 2: μ, the integral geodesic function. See include/amrg/geodesic.h.
#include "amrg/geodesic.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <queue>
#include <string>
#include <utility>

#include "bucket_sort.h"

namespace amrg {

namespace {

using internal::BucketSort;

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

}  // namespace

namespace {

struct Edge { uint32_t a, b; double length; };

// Compressed rows from undirected edges, the shortest length kept per vertex
// pair, rows in a fixed order.
EdgeGraph EdgesToGraph(std::vector<Edge>& edges, size_t n) {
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

}  // namespace

EdgeGraph BuildEdgeGraph(const CleanMesh& mesh) {
  const size_t n = mesh.positions.size();
  // Mesh edges plus, for each interior edge (a, b) with opposite corners c
  // and d, the straight line c-d of the two triangles unfolded into a plane,
  // when that line crosses the segment a-b (so it stays on the surface).
  // Those shortcuts cut Dijkstra's metrication error (paths bound to mesh
  // edges overestimate geodesics by up to ~15%) to a few percent, which is
  // what makes μ stable under remeshing.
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
  return EdgesToGraph(edges, n);
}

EdgeGraph BuildMeshEdgeGraph(const CleanMesh& mesh, bool with_lengths) {
  // Each vertex's neighbours are the other corners of its triangles, each
  // once (a stamp per vertex), in triangle order.
  const size_t n = mesh.positions.size();
  std::vector<uint32_t> start(n + 1, 0);
  for (const Triangle& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) start[t[c] + 1] += 2;
  for (size_t v = 0; v < n; ++v) start[v + 1] += start[v];
  std::vector<uint32_t> candidates(start[n]);
  {
    std::vector<uint32_t> cursor(start.begin(), start.end() - 1);
    for (const Triangle& t : mesh.triangles)
      for (int c = 0; c < 3; ++c) {
        candidates[cursor[t[c]]++] = t[(c + 1) % 3];
        candidates[cursor[t[c]]++] = t[(c + 2) % 3];
      }
  }
  EdgeGraph g;
  g.offsets.assign(n + 1, 0);
  g.targets.reserve(start[n] / 2 + n);
  std::vector<uint32_t> stamp(n, kInvalidIndex);
  for (uint32_t v = 0; v < n; ++v) {
    for (uint32_t k = start[v]; k < start[v + 1]; ++k) {
      const uint32_t w = candidates[k];
      if (w == v || stamp[w] == v) continue;
      stamp[w] = v;
      g.targets.push_back(w);
    }
    g.offsets[v + 1] = static_cast<uint32_t>(g.targets.size());
  }
  if (!with_lengths) return g;
  g.lengths.resize(g.targets.size());
  for (uint32_t v = 0; v < n; ++v)
    for (uint32_t k = g.offsets[v]; k < g.offsets[v + 1]; ++k)
      g.lengths[k] = (mesh.positions[v] - mesh.positions[g.targets[k]]).norm();
  return g;
}

MuProxy BuildMuProxy(const CleanMesh& mesh, const EdgeGraph& mesh_edges, const std::vector<uint32_t>& base_points) {
  const size_t n = mesh.positions.size();
  MuProxy proxy;
  proxy.cluster.assign(n, kInvalidIndex);
  // A vertex not yet in a cluster seeds one and takes its free neighbours:
  // the base points first, each its own node even where two are neighbours
  // (a small component's), so that each Dijkstra starts exactly at its
  // point; then the rest in id order, which depends on the connectivity alone.
  auto take_free_neighbours = [&](uint32_t v) {
    for (uint32_t e = mesh_edges.offsets[v]; e < mesh_edges.offsets[v + 1]; ++e)
      if (proxy.cluster[mesh_edges.targets[e]] == kInvalidIndex) proxy.cluster[mesh_edges.targets[e]] = proxy.cluster[v];
  };
  auto seed = [&](uint32_t v) {
    if (proxy.cluster[v] != kInvalidIndex) return false;
    proxy.cluster[v] = static_cast<uint32_t>(proxy.seed.size());
    proxy.seed.push_back(v);
    return true;
  };
  for (uint32_t b : base_points) seed(b);
  for (uint32_t b : base_points) take_free_neighbours(b);
  for (uint32_t v = 0; v < n; ++v)
    if (seed(v)) take_free_neighbours(v);

  auto seed_position = [&](uint32_t node) -> const Vec3& { return mesh.positions[proxy.seed[node]]; };
  // What each vertex reaches in one step: the seeds of its own cluster and
  // of its neighbours' clusters, each once.
  proxy.reach_offsets.assign(n + 1, 0);
  proxy.reach_nodes.reserve(n * 4);
  proxy.reach_lengths.reserve(n * 4);
  for (uint32_t v = 0; v < n; ++v) {
    const size_t first = proxy.reach_nodes.size();
    auto add = [&](uint32_t node) {
      for (size_t k = first; k < proxy.reach_nodes.size(); ++k)
        if (proxy.reach_nodes[k] == node) return;
      proxy.reach_nodes.push_back(node);
      proxy.reach_lengths.push_back((mesh.positions[v] - seed_position(node)).norm());
    };
    add(proxy.cluster[v]);
    for (uint32_t e = mesh_edges.offsets[v]; e < mesh_edges.offsets[v + 1]; ++e) add(proxy.cluster[mesh_edges.targets[e]]);
    proxy.reach_offsets[v + 1] = static_cast<uint32_t>(proxy.reach_nodes.size());
  }

  // Nodes are joined where one vertex reaches both (their clusters touch,
  // or meet at the vertex), by the straight line between their seeds, a
  // chord of two to four mesh edges: the joins go in more directions than
  // the touching alone, which keeps the paths' zigzag (metrication) small.
  // Bridges join by their own length plus the way from each end to its seed
  // (the shorter where a chord joins the same two). Built node by node from
  // the vertices that reach it, without a list of every pair to sort.
  const size_t m = proxy.seed.size();
  std::vector<uint32_t> reached_offsets(m + 1, 0);
  for (uint32_t node : proxy.reach_nodes) ++reached_offsets[node + 1];
  for (size_t p = 0; p < m; ++p) reached_offsets[p + 1] += reached_offsets[p];
  std::vector<uint32_t> reached_by(proxy.reach_nodes.size());
  {
    std::vector<uint32_t> cursor(reached_offsets.begin(), reached_offsets.end() - 1);
    for (uint32_t v = 0; v < n; ++v)
      for (uint32_t k = proxy.reach_offsets[v]; k < proxy.reach_offsets[v + 1]; ++k)
        reached_by[cursor[proxy.reach_nodes[k]]++] = v;
  }
  std::vector<Edge> bridge_joins;  // both directions, by node
  for (const GapBridge& b : mesh.bridges) {
    const uint32_t ca = proxy.cluster[b.a], cb = proxy.cluster[b.b];
    if (ca == cb) continue;
    const double length = b.length + (mesh.positions[b.a] - seed_position(ca)).norm() +
                          (mesh.positions[b.b] - seed_position(cb)).norm();
    bridge_joins.push_back({ca, cb, length});
    bridge_joins.push_back({cb, ca, length});
  }
  std::sort(bridge_joins.begin(), bridge_joins.end(), [](const Edge& l, const Edge& r) {
    return l.a != r.a ? l.a < r.a : l.b != r.b ? l.b < r.b : l.length < r.length;
  });
  EdgeGraph& g = proxy.graph;
  g.offsets.assign(m + 1, 0);
  g.targets.reserve(m * 12);
  g.lengths.reserve(m * 12);
  std::vector<uint32_t> stamp(m, kInvalidIndex), where(m);
  size_t bridge = 0;
  for (uint32_t p = 0; p < m; ++p) {
    auto join = [&](uint32_t q, double length) {
      if (stamp[q] == p) {
        g.lengths[where[q]] = std::min(g.lengths[where[q]], length);
        return;
      }
      stamp[q] = p, where[q] = static_cast<uint32_t>(g.targets.size());
      g.targets.push_back(q);
      g.lengths.push_back(length);
    };
    stamp[p] = p;  // no join to itself
    for (uint32_t k = reached_offsets[p]; k < reached_offsets[p + 1]; ++k) {
      const uint32_t u = reached_by[k];
      for (uint32_t r = proxy.reach_offsets[u]; r < proxy.reach_offsets[u + 1]; ++r) {
        const uint32_t q = proxy.reach_nodes[r];
        if (stamp[q] != p) join(q, (seed_position(p) - seed_position(q)).norm());
      }
    }
    for (; bridge < bridge_joins.size() && bridge_joins[bridge].a == p; ++bridge) join(bridge_joins[bridge].b, bridge_joins[bridge].length);
    g.offsets[p + 1] = static_cast<uint32_t>(g.targets.size());
  }
  return proxy;
}

namespace {

// Indexed 4-ary min-heap of vertices keyed by distance, with decrease-key:
// every vertex is in the heap at most once, so no stale entries are popped
// (the lazy-deletion std::priority_queue spent most of μ's time there).
// Each entry holds its key, so a comparison reads the heap's own array, not
// the distance array at a vertex's index, and four children a level halve
// the levels: μ on samba frame 0 14.0 → 12.7 ms against the binary heap
// that looked keys up. Ties are broken by vertex id: the visiting order is
// deterministic (Dijkstra's distances do not depend on it: the same bits).
class VertexHeap {
 public:
  explicit VertexHeap(size_t n) : slot_(n, kAbsent) { heap_.reserve(n); }
  bool empty() const { return heap_.empty(); }
  // Inserts v with `key`, or lowers its key to `key`.
  void Push(uint32_t v, double key) {
    if (slot_[v] == kAbsent) {
      slot_[v] = static_cast<uint32_t>(heap_.size());
      heap_.push_back({key, v});
    } else {
      heap_[slot_[v]].key = key;
    }
    SiftUp(slot_[v]);
  }
  uint32_t Pop() {
    const uint32_t top = heap_[0].vertex;
    slot_[top] = kDone;
    const Entry last = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) {
      heap_[0] = last;
      SiftDown(0);
    }
    return top;
  }
  // Ready for another run over the same vertices, without reallocating.
  void Reset() { std::fill(slot_.begin(), slot_.end(), kAbsent); }

 private:
  static constexpr uint32_t kAbsent = 0xffffffffu, kDone = 0xfffffffeu;
  static constexpr uint32_t kArity = 4;
  struct Entry {
    double key;
    uint32_t vertex;
  };
  static bool Less(const Entry& a, const Entry& b) {
    return a.key < b.key || (a.key == b.key && a.vertex < b.vertex);
  }
  void SiftUp(uint32_t i) {
    const Entry e = heap_[i];
    while (i > 0) {
      const uint32_t parent = (i - 1) / kArity;
      if (!Less(e, heap_[parent])) break;
      heap_[i] = heap_[parent];
      slot_[heap_[i].vertex] = i;
      i = parent;
    }
    heap_[i] = e;
    slot_[e.vertex] = i;
  }
  void SiftDown(uint32_t i) {
    const Entry e = heap_[i];
    const uint32_t n = static_cast<uint32_t>(heap_.size());
    while (true) {
      const uint32_t first = kArity * i + 1;
      if (first >= n) break;
      uint32_t child = first;
      const uint32_t end = std::min(first + kArity, n);
      for (uint32_t c = first + 1; c < end; ++c)
        if (Less(heap_[c], heap_[child])) child = c;
      if (!Less(heap_[child], e)) break;
      heap_[i] = heap_[child];
      slot_[heap_[i].vertex] = i;
      i = child;
    }
    heap_[i] = e;
    slot_[e.vertex] = i;
  }
  std::vector<Entry> heap_;
  std::vector<uint32_t> slot_;
};

}  // namespace

namespace {

void RunDijkstra(const EdgeGraph& graph, uint32_t source, std::vector<double>& distance, VertexHeap& heap) {
  distance.assign(graph.offsets.size() - 1, kInfinity);
  distance[source] = 0;
  heap.Push(source, 0.0);
  while (!heap.empty()) {
    const uint32_t v = heap.Pop();
    const double d = distance[v];
    for (uint32_t e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const uint32_t w = graph.targets[e];
      const double nd = d + graph.lengths[e];
      if (nd < distance[w]) {
        distance[w] = nd;
        heap.Push(w, nd);
      }
    }
  }
}

}  // namespace

void DijkstraDistances(const EdgeGraph& graph, uint32_t source, std::vector<double>& distance) {
  VertexHeap heap(graph.offsets.size() - 1);
  RunDijkstra(graph, source, distance, heap);
}

namespace {

// The nodes along the mesh's longest box axis (ties by id): an order in
// which most shortest paths of a body run one way, so that the sweeps below
// settle in a few passes (samba frame 0: 11 against 12–22 in id order).
std::vector<uint32_t> SweepOrder(const CleanMesh& mesh, const std::vector<uint32_t>& seed) {
  std::vector<uint32_t> order(seed.size());
  for (uint32_t v = 0; v < order.size(); ++v) order[v] = v;
  if (seed.empty()) return order;
  Vec3 lo = mesh.positions[seed[0]], hi = lo;
  for (uint32_t s : seed) lo = lo.cwiseMin(mesh.positions[s]), hi = hi.cwiseMax(mesh.positions[s]);
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) {
    const double pa = mesh.positions[seed[a]][axis], pb = mesh.positions[seed[b]][axis];
    return pa != pb ? pa < pb : a < b;
  });
  return order;
}

// Sweeps before MultiSourceDistances gives up on a shape whose paths wind
// against every order (a coiled tube) and runs Dijkstra per source instead.
constexpr int kMaxSweeps = 48;

}  // namespace

// Gauss–Seidel sweeps over `order`, forwards and backwards in turn: each
// node takes the least over its edges of the neighbour's distance plus the
// edge, for all sources in one vectorised loop, and only where a neighbour
// changed since it was last visited; until nothing changes. That fixed point is Dijkstra's result to the bit:
// both are the least, over the paths, of the left-to-right floating-point
// sum of the path's edges (rounding is monotone, the lengths non-negative),
// which the test MuProxy.SweptDistancesAreDijkstras checks. μ on samba
// frame 0, one core (bench_graph Mu/samba/1): 12.9 ms with 32 Dijkstra
// runs, 6.2 ms so (11 sweeps, ~6 visits a node, all 32 points in each).
std::vector<double> MultiSourceDistances(const EdgeGraph& graph, const std::vector<uint32_t>& sources,
                                         const std::vector<uint32_t>& order) {
  const size_t m = graph.offsets.size() - 1, L = sources.size();
  std::vector<double> d(m * L, kInfinity), before(L);
  std::vector<uint8_t> pending(m, 0);
  auto mark_neighbours = [&](uint32_t v) {
    for (uint32_t e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) pending[graph.targets[e]] = 1;
  };
  for (size_t l = 0; l < L; ++l) {
    d[size_t{sources[l]} * L + l] = 0;
    mark_neighbours(sources[l]);
  }
  auto visit = [&](uint32_t v) -> bool {
    if (!pending[v]) return false;
    pending[v] = 0;
    double* dv = &d[size_t{v} * L];
    std::copy(dv, dv + L, before.begin());
    for (uint32_t e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const double* du = &d[size_t{graph.targets[e]} * L];
      const double w = graph.lengths[e];
      for (size_t l = 0; l < L; ++l) {
        const double via = du[l] + w;
        dv[l] = via < dv[l] ? via : dv[l];
      }
    }
    if (std::equal(dv, dv + L, before.begin())) return false;
    mark_neighbours(v);
    return true;
  };
  for (int sweep = 0;; ++sweep) {
    bool changed = false;
    if (sweep % 2 == 0) {
      for (uint32_t v : order) changed |= visit(v);
    } else {
      for (size_t k = order.size(); k-- > 0;) changed |= visit(order[k]);
    }
    if (!changed) return d;
    if (sweep + 1 == kMaxSweeps) break;
  }
  std::vector<double> one;
  VertexHeap heap(m);
  for (size_t l = 0; l < L; ++l) {
    heap.Reset();
    RunDijkstra(graph, sources[l], one, heap);
    for (size_t node = 0; node < m; ++node) d[node * L + l] = one[node];
  }
  return d;
}

namespace {

// The trivial proxy: every vertex its own node, on the full edge graph.
MuProxy IdentityProxy(EdgeGraph graph) {
  const size_t n = graph.offsets.size() - 1;
  MuProxy proxy;
  proxy.seed.resize(n);
  for (uint32_t v = 0; v < n; ++v) proxy.seed[v] = v;
  proxy.cluster = proxy.seed;
  proxy.graph = std::move(graph);
  proxy.reach_offsets.resize(n + 1);
  for (uint32_t v = 0; v <= n; ++v) proxy.reach_offsets[v] = v;
  proxy.reach_nodes = proxy.seed;
  proxy.reach_lengths.assign(n, 0.0);
  return proxy;
}

}  // namespace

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
  for (size_t c = 0; c < component_count; ++c) {
    if (!mesh.component_in_graph[c]) continue;
    const int k = std::max(4, static_cast<int>(std::lround(options.base_points *
                                                           mesh.component_area[c] / graph_area)));
    for (uint32_t b : FarthestPointSample(mesh, members[c], vertex_area, k)) field.base_points.push_back(b);
  }

  // The hot loop: the distances from every base point over the proxy's
  // nodes (or every vertex), node-major: node_distance[node * K + i].
  const size_t K = field.base_points.size();
  const bool use_proxy = n >= static_cast<size_t>(options.proxy_min_vertices_per_base_point) * K;
  EdgeGraph mesh_edges;
  MuProxy proxy;
  if (use_proxy) {
    mesh_edges = BuildMeshEdgeGraph(mesh, /*with_lengths=*/false);  // the proxy and the low-pass need neighbours
    proxy = BuildMuProxy(mesh, mesh_edges, field.base_points);
  } else {
    proxy = IdentityProxy(BuildEdgeGraph(mesh));
  }
  const EdgeGraph& smoothing_graph = use_proxy ? mesh_edges : proxy.graph;
  std::vector<uint32_t> sources(K);
  for (size_t i = 0; i < K; ++i) sources[i] = proxy.cluster[field.base_points[i]];
  const std::vector<uint32_t> order = SweepOrder(mesh, proxy.seed);
  // One thread: two halves of the base points on two (each half swept on
  // its own) took samba frame 0's μ from 6.2 to 5.9 ms warm and made a
  // one-frame process slower (24.7 → 26.2 ms: the thread, its heap arena).
  const std::vector<double> node_distance = MultiSourceDistances(proxy.graph, sources, order);

  // g(v, b_i), carried back: the least, over the nodes v reaches, of the
  // node's distance plus the way to its seed (on the identity proxy, the
  // vertex's own distance). Derived twice per vertex, for the cells and for
  // the sum, rather than held for all n × K (a few reach entries each).
  std::vector<double> g(K);
  auto carry_back = [&](uint32_t v) {
    std::fill(g.begin(), g.end(), kInfinity);
    for (uint32_t k = proxy.reach_offsets[v]; k < proxy.reach_offsets[v + 1]; ++k) {
      const double* d = &node_distance[static_cast<size_t>(proxy.reach_nodes[k]) * K];
      const double length = proxy.reach_lengths[k];
      for (size_t i = 0; i < K; ++i) g[i] = std::min(g[i], d[i] + length);
    }
  };

  // area(b_i): the vertex areas of the geodesic Voronoi cell of b_i
  // (nearest base point, ties to the lowest i).
  field.base_point_area.assign(K, 0.0);
  for (uint32_t v = 0; v < n; ++v) {
    carry_back(v);
    double best = kInfinity;
    size_t arg = K;
    for (size_t i = 0; i < K; ++i)
      if (g[i] < best) best = g[i], arg = i;
    if (arg < K) field.base_point_area[arg] += vertex_area[v];
  }

  // μ(v) = Σ_i ḡ(v, b_i) area(b_i), summed in base-point order (determinism).
  // b_i stands for its whole cell, so ḡ is the mean distance from v to a
  // disc of the cell's area, ≈ sqrt(g² + (2ρ/3)²) with ρ = sqrt(area/π):
  // g far away, 2ρ/3 at the centre. The bare g would put a cone tip at every
  // base point, i.e. a spurious local minimum wherever μ is flat (a cube's
  // faces, a sphere), and each such minimum becomes a terminal node. Only
  // b_i of v's own component reach it (g is infinite elsewhere).
  std::vector<double> h(K);
  for (size_t i = 0; i < K; ++i) h[i] = (2.0 / 3.0) * std::sqrt(field.base_point_area[i] / M_PI);
  field.mu_raw.assign(n, 0.0);
  for (uint32_t v = 0; v < n; ++v) {
    carry_back(v);
    double sum = 0;
    for (size_t i = 0; i < K; ++i)
      if (std::isfinite(g[i])) sum += field.base_point_area[i] * std::sqrt(g[i] * g[i] + h[i] * h[i]);
    field.mu_raw[v] = sum;
  }

  // Low-pass: the sum over K point sources ripples at the base-point spacing
  // (≈ shallow extrema between sources wherever μ is flat). μ is an integral
  // and smooth by nature, so the ripple is removed by diffusion on the edge
  // graph (the mesh's edges under the proxy): Jacobi steps μ ← (μ + mean of
  // neighbours)/2, enough of them to spread over about one base-point spacing.
  // One step spreads by variance ≈ ⟨ℓ²⟩/2 (ℓ: graph edge lengths), so S steps
  // reach σ = sqrt(S⟨ℓ²⟩/2); S is chosen for σ = smoothing x spacing, with
  // spacing = sqrt(graph area / K).
  int steps = 0;
  if (options.smoothing > 0 && !smoothing_graph.targets.empty()) {
    // The edges' lengths in graph order (the mesh's edges, measured here,
    // under the proxy).
    double sum_sq = 0;
    if (use_proxy) {
      for (uint32_t v = 0; v < n; ++v)
        for (uint32_t k = smoothing_graph.offsets[v]; k < smoothing_graph.offsets[v + 1]; ++k) {
          const double l = (mesh.positions[v] - mesh.positions[smoothing_graph.targets[k]]).norm();
          sum_sq += l * l;
        }
    } else {
      for (double l : smoothing_graph.lengths) sum_sq += l * l;
    }
    const double mean_sq = sum_sq / smoothing_graph.targets.size();
    const double sigma = options.smoothing * std::sqrt(graph_area / K);
    steps = std::min(options.max_smoothing_steps, static_cast<int>(std::lround(2.0 * sigma * sigma / mean_sq)));
  }
  if (steps > 0) {
    std::vector<double> next(n);
    for (int step = 0; step < steps; ++step) {
      for (uint32_t v = 0; v < n; ++v) {
        const uint32_t b = smoothing_graph.offsets[v], e = smoothing_graph.offsets[v + 1];
        if (b == e) { next[v] = field.mu_raw[v]; continue; }
        double sum = 0;
        for (uint32_t k = b; k < e; ++k) sum += field.mu_raw[smoothing_graph.targets[k]];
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

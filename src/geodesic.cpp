// Stage 2: μ, the integral geodesic function. See include/amrg/geodesic.h.
#include "amrg/geodesic.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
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

}  // namespace

EdgeGraph BuildEdgeGraph(const CleanMesh& mesh) {
  const size_t n = mesh.positions.size();
  // Undirected edges, each once as (low, high), sorted and deduplicated.
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  edges.reserve(mesh.triangles.size() * 3);
  for (const Triangle& t : mesh.triangles) {
    for (int c = 0; c < 3; ++c) {
      uint32_t a = t[c], b = t[(c + 1) % 3];
      if (a == b) continue;
      edges.emplace_back(std::min(a, b), std::max(a, b));
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

  EdgeGraph g;
  g.offsets.assign(n + 1, 0);
  for (const auto& [a, b] : edges) ++g.offsets[a + 1], ++g.offsets[b + 1];
  for (size_t i = 0; i < n; ++i) g.offsets[i + 1] += g.offsets[i];
  g.targets.resize(g.offsets[n]);
  g.lengths.resize(g.offsets[n]);
  std::vector<uint32_t> cursor(g.offsets.begin(), g.offsets.end() - 1);
  for (const auto& [a, b] : edges) {
    const double len = (mesh.positions[a] - mesh.positions[b]).norm();
    g.targets[cursor[a]] = b, g.lengths[cursor[a]++] = len;
    g.targets[cursor[b]] = a, g.lengths[cursor[b]++] = len;
  }
  return g;
}

void DijkstraDistances(const EdgeGraph& graph, uint32_t source, std::vector<double>& distance) {
  const size_t n = graph.offsets.size() - 1;
  distance.assign(n, kInfinity);
  using Item = std::pair<double, uint32_t>;
  std::vector<Item> storage;
  storage.reserve(n);
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap(std::greater<Item>(),
                                                                         std::move(storage));
  distance[source] = 0;
  heap.emplace(0.0, source);
  while (!heap.empty()) {
    const auto [d, v] = heap.top();
    heap.pop();
    if (d > distance[v]) continue;  // stale entry
    for (uint32_t e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const uint32_t w = graph.targets[e];
      const double nd = d + graph.lengths[e];
      if (nd < distance[w]) {
        distance[w] = nd;
        heap.emplace(nd, w);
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

  // μ(v) = Σ_i g(v, b_i) area(b_i), summed in base-point order (determinism).
  field.mu_raw.assign(n, 0.0);
  for (size_t i = 0; i < K; ++i) {
    const double a = field.base_point_area[i];
    const uint32_t c = base_component[i];
    const std::vector<double>& d = distance[i];
    for (uint32_t v : members[c])
      if (std::isfinite(d[v])) field.mu_raw[v] += a * d[v];
  }

  // Normalise per component: (μ − μ_min) / (μ_max − μ_min).
  field.mu.assign(n, 0.0);
  for (size_t c = 0; c < component_count; ++c) {
    if (!mesh.component_in_graph[c] || members[c].empty()) continue;
    double lo = kInfinity, hi = -kInfinity;
    for (uint32_t v : members[c]) lo = std::min(lo, field.mu_raw[v]), hi = std::max(hi, field.mu_raw[v]);
    const double span = hi - lo;
    for (uint32_t v : members[c]) field.mu[v] = span > 0 ? (field.mu_raw[v] - lo) / span : 0.0;
  }
  return field;
}

}  // namespace amrg

// Stages 3-4: the multiresolution Reeb graph and its attributes.
// See include/amrg/reeb_graph.h for the rules.
#include "amrg/reeb_graph.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <string>
#include <utility>

#include "bucket_sort.h"
#include "point_grid.h"

namespace amrg {

namespace {

// Integrals of a region needed by every attribute: area, first and second
// moments of position, μ range, colour. Additive, so a parent's are the sum
// of its children's.
struct Moments {
  double area = 0;
  Vec3 first = Vec3::Zero();
  Mat3 second = Mat3::Zero();
  Vec3 color = Vec3::Zero();  // ∫ colour dA
  double mu_min = std::numeric_limits<double>::infinity();
  double mu_max = -std::numeric_limits<double>::infinity();

  void Add(const Moments& o) {
    area += o.area;
    first += o.first;
    second += o.second;
    color += o.color;
    mu_min = std::min(mu_min, o.mu_min);
    mu_max = std::max(mu_max, o.mu_max);
  }
};

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0u); }
  uint32_t Find(uint32_t x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  // The smaller id becomes the root, so roots do not depend on union order.
  void Union(uint32_t a, uint32_t b) {
    a = Find(a), b = Find(b);
    if (a == b) return;
    if (a < b) parent_[b] = a; else parent_[a] = b;
  }

 private:
  std::vector<uint32_t> parent_;
};

// Polygon of at most 5 corners: a triangle clipped to a slab of μ.
struct Polygon {
  Polygon() { p.fill(Vec3::Zero()); m.fill(0.0); }
  int size = 0;
  std::array<Vec3, 6> p;
  std::array<double, 6> m;
};

// Keeps the part of `in` where sign * (μ - value) >= 0.
Polygon ClipHalf(const Polygon& in, double value, double sign) {
  Polygon out;
  for (int i = 0; i < in.size; ++i) {
    const int j = (i + 1) % in.size;
    const double di = sign * (in.m[i] - value), dj = sign * (in.m[j] - value);
    if (di >= 0) out.p[out.size] = in.p[i], out.m[out.size++] = in.m[i];
    if ((di >= 0) != (dj >= 0)) {
      const double s = di / (di - dj);
      out.p[out.size] = in.p[i] + s * (in.p[j] - in.p[i]);
      out.m[out.size++] = value;
    }
  }
  return out;
}

Moments PolygonMoments(const Polygon& poly, const Vec3& color) {
  Moments mo;
  for (int i = 0; i < poly.size; ++i) mo.mu_min = std::min(mo.mu_min, poly.m[i]), mo.mu_max = std::max(mo.mu_max, poly.m[i]);
  for (int i = 1; i + 1 < poly.size; ++i) {
    const Vec3 &a = poly.p[0], &b = poly.p[i], &c = poly.p[i + 1];
    const double A = 0.5 * (b - a).cross(c - a).norm();
    const Vec3 s = a + b + c;
    mo.area += A;
    mo.first += A * s / 3.0;
    // ∫_T x xᵀ dA = A/12 (a aᵀ + b bᵀ + c cᵀ + s sᵀ)
    mo.second += (A / 12.0) * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  mo.color = mo.area * color;
  return mo;
}

// Length of the iso-line μ = value inside a triangle.
double IsoSegmentLength(const std::array<Vec3, 3>& p, const std::array<double, 3>& m, double value) {
  std::array<Vec3, 2> hit;
  int hits = 0;
  for (int i = 0; i < 3 && hits < 2; ++i) {
    const int j = (i + 1) % 3;
    if ((m[i] < value) != (m[j] < value)) {
      const double s = (value - m[i]) / (m[j] - m[i]);
      hit[hits++] = p[i] + s * (p[j] - p[i]);
    }
  }
  return hits == 2 ? (hit[0] - hit[1]).norm() : 0.0;
}

// Sorted, deduplicated neighbour lists from an edge list.
std::vector<std::vector<int>> Adjacency(size_t nodes, std::vector<std::pair<uint32_t, uint32_t>> edges) {
  for (auto& e : edges)
    if (e.first > e.second) std::swap(e.first, e.second);
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<std::vector<int>> adj(nodes);
  for (const auto& [a, b] : edges) {
    if (a == b) continue;
    adj[a].push_back(static_cast<int>(b));
    adj[b].push_back(static_cast<int>(a));
  }
  for (auto& list : adj) std::sort(list.begin(), list.end());
  return adj;
}

// Area-derived attributes of a node from its moments.
void FillGeometry(const Moments& mo, double total_area, bool has_color, ReebNode& node) {
  node.area = total_area > 0 ? mo.area / total_area : 0.0;
  node.mu_min = mo.mu_min;
  node.mu_max = mo.mu_max;
  if (mo.area <= 0) return;
  node.position = mo.first / mo.area;
  const Mat3 cov = mo.second / mo.area - node.position * node.position.transpose();
  Eigen::SelfAdjointEigenSolver<Mat3> eig(cov);
  // Eigen sorts ascending: reverse so the largest variance comes first, and
  // fix each axis' sign (largest |component| positive) so axes are canonical.
  for (int i = 0; i < 3; ++i) {
    Vec3 axis = eig.eigenvectors().col(2 - i);
    int big = 0;
    for (int c = 1; c < 3; ++c)
      if (std::abs(axis[c]) > std::abs(axis[big])) big = c;
    if (axis[big] < 0) axis = -axis;
    node.axes.col(i) = axis;
    node.extent[i] = std::sqrt(std::max(0.0, eig.eigenvalues()[2 - i]));
  }
  if (has_color) node.color = mo.color / mo.area;
}

}  // namespace

size_t ReebGraph::edge_count(int r) const {
  size_t twice = 0;
  for (const ReebNode& n : level[r].nodes) twice += n.neighbors.size();
  return twice / 2;
}

StatusOr<ReebGraph> BuildReebGraph(const CleanMesh& mesh, const MuField& mu, const ReebOptions& options) {
  if (options.levels < 0 || options.levels > 10)
    return InvalidArgument("reeb graph: levels must be in 0..10, got " + std::to_string(options.levels));
  if (options.fragment_share < 0 || options.fragment_share >= 0.5)
    return InvalidArgument("reeb graph: fragment share must be in [0, 0.5)");
  if (mu.mu.size() != mesh.positions.size()) return InvalidArgument("reeb graph: μ does not match the mesh");

  const int R = options.levels;
  const int intervals = 1 << R;
  const double width = 1.0 / intervals;
  const size_t T = mesh.triangles.size();
  const bool has_color = !mesh.colors.empty();
  auto interval_of = [&](double x) { return std::clamp(static_cast<int>(std::floor(x * intervals)), 0, intervals - 1); };

  // --- Pieces: each graph triangle cut by the iso-lines into one piece per
  // interval its μ range crosses with positive area.
  std::vector<int> first_interval(T, 0), piece_count(T, 0);
  std::vector<uint32_t> piece_offset(T + 1, 0);
  for (size_t t = 0; t < T; ++t) {
    const Triangle& tri = mesh.triangles[t];
    if (!mesh.component_in_graph[mesh.component[tri[0]]]) continue;
    const double lo = std::min({mu.mu[tri[0]], mu.mu[tri[1]], mu.mu[tri[2]]});
    const double hi = std::max({mu.mu[tri[0]], mu.mu[tri[1]], mu.mu[tri[2]]});
    const int k0 = interval_of(lo);
    const int k1 = hi > lo ? std::clamp(static_cast<int>(std::ceil(hi * intervals)) - 1, k0, intervals - 1) : k0;
    first_interval[t] = k0;
    piece_count[t] = k1 - k0 + 1;
  }
  for (size_t t = 0; t < T; ++t) piece_offset[t + 1] = piece_offset[t] + piece_count[t];
  const uint32_t pieces = piece_offset[T];
  if (pieces == 0) return InvalidData("reeb graph: no triangle in a graph component");
  auto piece_of = [&](size_t t, int k) -> uint32_t {
    if (k < first_interval[t] || k >= first_interval[t] + piece_count[t]) return kInvalidIndex;
    return piece_offset[t] + static_cast<uint32_t>(k - first_interval[t]);
  };

  std::vector<int> piece_interval(pieces);
  for (size_t t = 0; t < T; ++t)
    for (int i = 0; i < piece_count[t]; ++i) piece_interval[piece_offset[t] + i] = first_interval[t] + i;

  // The piece each vertex belongs to: an incident piece in the vertex's own
  // interval (all such pieces are connected through the edges at the
  // vertex). A vertex exactly on an upper iso-line with nothing above falls
  // back to the interval below, then to any piece of the triangle.
  std::vector<uint32_t> vertex_piece(mesh.positions.size(), kInvalidIndex);
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t t = 0; t < T; ++t) {
      if (piece_count[t] == 0) continue;
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = mesh.triangles[t][c];
        if (vertex_piece[v] != kInvalidIndex) continue;
        uint32_t p = piece_of(t, interval_of(mu.mu[v]) - pass);
        if (pass == 1 && p == kInvalidIndex) p = piece_offset[t];
        vertex_piece[v] = p;
      }
    }
  }

  // --- Regions: pieces of one interval connect across a shared mesh edge
  // whose μ range overlaps the interval with positive length, and across a
  // gap bridge whose two ends lie in the same interval (a bridge between
  // intervals is an edge of the graph, below).
  UnionFind regions(pieces);
  std::vector<std::pair<uint32_t, uint32_t>> bridge_contacts;  // pieces
  for (const GapBridge& b : mesh.bridges) {
    const uint32_t pa = vertex_piece[b.a], pb = vertex_piece[b.b];
    if (pa == kInvalidIndex || pb == kInvalidIndex) continue;
    if (piece_interval[pa] == piece_interval[pb]) regions.Union(pa, pb);
    else bridge_contacts.emplace_back(pa, pb);
  }
  {
    std::vector<std::pair<uint64_t, uint32_t>> edge_faces;
    edge_faces.reserve(3 * T);
    for (size_t t = 0; t < T; ++t) {
      if (piece_count[t] == 0) continue;
      const Triangle& tri = mesh.triangles[t];
      for (int c = 0; c < 3; ++c) {
        const uint32_t a = std::min(tri[c], tri[(c + 1) % 3]), b = std::max(tri[c], tri[(c + 1) % 3]);
        edge_faces.emplace_back((static_cast<uint64_t>(a) << 32) | b, static_cast<uint32_t>(t));
      }
    }
    internal::BucketSort(edge_faces, mesh.positions.size(),
                         [](const std::pair<uint64_t, uint32_t>& e) { return static_cast<size_t>(e.first >> 32); },
                         [](const std::pair<uint64_t, uint32_t>& l, const std::pair<uint64_t, uint32_t>& r) { return l < r; });
    for (size_t i = 0; i < edge_faces.size();) {
      size_t j = i + 1;
      while (j < edge_faces.size() && edge_faces[j].first == edge_faces[i].first) ++j;
      if (j - i >= 2) {
        const uint32_t a = static_cast<uint32_t>(edge_faces[i].first >> 32);
        const uint32_t b = static_cast<uint32_t>(edge_faces[i].first & 0xffffffffu);
        const double lo = std::min(mu.mu[a], mu.mu[b]), hi = std::max(mu.mu[a], mu.mu[b]);
        const int k0 = interval_of(lo);
        const int k1 = hi > lo ? std::clamp(static_cast<int>(std::ceil(hi * intervals)) - 1, k0, intervals - 1) : k0;
        for (int k = k0; k <= k1; ++k) {
          const uint32_t p0 = piece_of(edge_faces[i].second, k);
          for (size_t f = i + 1; f < j; ++f) {
            const uint32_t pf = piece_of(edge_faces[f].second, k);
            if (p0 != kInvalidIndex && pf != kInvalidIndex) regions.Union(p0, pf);
          }
        }
      }
      i = j;
    }
  }

  // Level-R nodes, numbered by (interval, lowest piece) for a stable order.
  std::vector<uint32_t> roots;
  for (uint32_t p = 0; p < pieces; ++p)
    if (regions.Find(p) == p) roots.push_back(p);
  std::stable_sort(roots.begin(), roots.end(),
                   [&](uint32_t a, uint32_t b) { return piece_interval[a] < piece_interval[b]; });
  std::vector<uint32_t> root_node(pieces, kInvalidIndex);
  for (uint32_t i = 0; i < roots.size(); ++i) root_node[roots[i]] = i;
  std::vector<uint32_t> piece_node(pieces);
  for (uint32_t p = 0; p < pieces; ++p) piece_node[p] = root_node[regions.Find(p)];
  size_t node_count = roots.size();

  // Edges: the two sides of an iso-line inside one triangle; weighted by the
  // iso-line length (the boundary two regions share).
  struct Contact { uint32_t a, b; double length; };
  std::vector<Contact> contacts;
  for (size_t t = 0; t < T; ++t) {
    if (piece_count[t] < 2) continue;
    const Triangle& tri = mesh.triangles[t];
    const std::array<Vec3, 3> p{mesh.positions[tri[0]], mesh.positions[tri[1]], mesh.positions[tri[2]]};
    const std::array<double, 3> m{mu.mu[tri[0]], mu.mu[tri[1]], mu.mu[tri[2]]};
    for (int i = 0; i + 1 < piece_count[t]; ++i) {
      const uint32_t a = piece_node[piece_offset[t] + i], b = piece_node[piece_offset[t] + i + 1];
      contacts.push_back({std::min(a, b), std::max(a, b), IsoSegmentLength(p, m, (first_interval[t] + i + 1) * width)});
    }
  }

  for (const auto& [pa, pb] : bridge_contacts) {
    const uint32_t a = piece_node[pa], b = piece_node[pb];
    if (a != b) contacts.push_back({std::min(a, b), std::max(a, b), 0.0});
  }

  // Node moments: each piece's (the triangle clipped to its interval),
  // summed in piece order where they are computed, so that none is kept
  // (144 B a piece, most of the graph's memory). Each triangle goes to the
  // node of its largest piece (the first of equal ones; below).
  std::vector<Moments> node_moments(node_count);
  std::vector<int> node_interval(node_count);
  std::vector<uint32_t> node_component(node_count);
  std::vector<uint32_t> triangle_piece(T, kInvalidIndex);
  for (size_t t = 0; t < T; ++t) {
    if (piece_count[t] == 0) continue;
    const Triangle& tri = mesh.triangles[t];
    Polygon whole;
    whole.size = 3;
    Vec3 color = Vec3::Zero();
    for (int c = 0; c < 3; ++c) {
      whole.p[c] = mesh.positions[tri[c]];
      whole.m[c] = mu.mu[tri[c]];
      if (has_color) color += Vec3(mesh.colors[tri[c]].r, mesh.colors[tri[c]].g, mesh.colors[tri[c]].b) / (3 * 255.0);
    }
    double largest = -1;
    for (int i = 0; i < piece_count[t]; ++i) {
      const int k = first_interval[t] + i;
      Polygon poly = whole;
      if (piece_count[t] > 1) {
        poly = ClipHalf(poly, k * width, +1.0);
        poly = ClipHalf(poly, (k + 1) * width, -1.0);
      }
      const Moments moments = PolygonMoments(poly, color);
      const uint32_t p = piece_offset[t] + static_cast<uint32_t>(i);
      node_moments[piece_node[p]].Add(moments);
      node_interval[piece_node[p]] = k;
      node_component[piece_node[p]] = mesh.component[tri[0]];
      if (moments.area > largest) largest = moments.area, triangle_piece[t] = p;
    }
  }

  // --- Fragments: small leaves merged into their only neighbour (one pass).
  ReebGraph graph;
  graph.levels = R;
  graph.has_color = has_color;
  if (options.fragment_share > 0) {
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    for (const Contact& c : contacts) pairs.emplace_back(c.a, c.b);
    const auto adj = Adjacency(node_count, pairs);
    std::vector<uint32_t> order(node_count);
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(),
                     [&](uint32_t a, uint32_t b) { return node_moments[a].area < node_moments[b].area; });
    std::vector<uint32_t> target(node_count, kInvalidIndex);
    std::vector<bool> absorber(node_count, false);
    for (uint32_t n : order) {
      if (adj[n].size() != 1) continue;
      const double limit = options.fragment_share * mesh.component_area[node_component[n]];
      if (node_moments[n].area >= limit) break;  // sorted by area: no smaller ones left
      const uint32_t into = static_cast<uint32_t>(adj[n][0]);
      if (absorber[n] || target[into] != kInvalidIndex) continue;
      target[n] = into;
      absorber[into] = true;
    }
    std::vector<uint32_t> renumber(node_count, kInvalidIndex);
    uint32_t next = 0;
    for (uint32_t n = 0; n < node_count; ++n)
      if (target[n] == kInvalidIndex) renumber[n] = next++;
    for (uint32_t n = 0; n < node_count; ++n)
      if (target[n] != kInvalidIndex) renumber[n] = renumber[target[n]], ++graph.merged_fragments;
    std::vector<Moments> merged_moments(next);
    std::vector<int> merged_interval(next);
    std::vector<uint32_t> merged_component(next);
    for (uint32_t n = 0; n < node_count; ++n) {
      merged_moments[renumber[n]].Add(node_moments[n]);
      if (target[n] == kInvalidIndex) merged_interval[renumber[n]] = node_interval[n];
      merged_component[renumber[n]] = node_component[n];
    }
    for (uint32_t& pn : piece_node) pn = renumber[pn];
    for (Contact& c : contacts) c.a = renumber[c.a], c.b = renumber[c.b];
    node_moments.swap(merged_moments);
    node_interval.swap(merged_interval);
    node_component.swap(merged_component);
    node_count = next;
  }

  double total_area = 0;
  for (const Moments& mo : node_moments) total_area += mo.area;
  graph.total_area = total_area;

  // --- Level R nodes, edges and topological attributes (paper §3.2).
  graph.level.resize(R + 1);
  std::vector<std::vector<Moments>> level_moments(R + 1);
  {
    ReebLevel& fine = graph.level[R];
    fine.r = R;
    fine.nodes.resize(node_count);
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    for (const Contact& c : contacts) pairs.emplace_back(c.a, c.b);
    const auto adj = Adjacency(node_count, pairs);
    for (size_t n = 0; n < node_count; ++n) {
      ReebNode& node = fine.nodes[n];
      node.interval = node_interval[n];
      node.component = node_component[n];
      node.neighbors = adj[n];
      FillGeometry(node_moments[n], total_area, has_color, node);
      for (int m : node.neighbors) {
        if (node_interval[m] > node.interval) ++node.up_n;
        if (node_interval[m] < node.interval) ++node.down_n;
      }
      // Terminal rule: a node with no upper (lower) neighbour is a maximal
      // (minimal) terminal; an isolated node is both. Terminals then get
      // Up_N = Down_N = 0 so that the root sums stay informative.
      if (node.up_n == 0 && node.down_n == 0) {
        node.up_e = node.down_e = 1;
      } else if (node.up_n == 0) {
        node.up_e = 1;
      } else if (node.down_n == 0) {
        node.down_e = 1;
      }
      if (node.up_e || node.down_e) node.up_n = node.down_n = 0;
    }
    level_moments[R] = node_moments;
  }

  // --- Coarser levels: connected unions of nodes of intervals 2j, 2j+1.
  for (int r = R - 1; r >= 0; --r) {
    const ReebLevel& child = graph.level[r + 1];
    const size_t nc = child.nodes.size();
    UnionFind groups(nc);
    for (size_t a = 0; a < nc; ++a)
      for (int b : child.nodes[a].neighbors)
        if ((child.nodes[a].interval >> 1) == (child.nodes[b].interval >> 1))
          groups.Union(static_cast<uint32_t>(a), static_cast<uint32_t>(b));
    std::vector<uint32_t> group_roots;
    for (uint32_t a = 0; a < nc; ++a)
      if (groups.Find(a) == a) group_roots.push_back(a);
    std::stable_sort(group_roots.begin(), group_roots.end(), [&](uint32_t a, uint32_t b) {
      return (child.nodes[a].interval >> 1) < (child.nodes[b].interval >> 1);
    });
    std::vector<int> parent_of_root(nc, -1);
    for (size_t i = 0; i < group_roots.size(); ++i) parent_of_root[group_roots[i]] = static_cast<int>(i);

    ReebLevel& coarse = graph.level[r];
    coarse.r = r;
    coarse.nodes.resize(group_roots.size());
    level_moments[r].assign(group_roots.size(), Moments());
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    for (uint32_t a = 0; a < nc; ++a) {
      const int p = parent_of_root[groups.Find(a)];
      graph.level[r + 1].nodes[a].parent = p;
      ReebNode& parent = coarse.nodes[p];
      const ReebNode& c = child.nodes[a];
      parent.children.push_back(static_cast<int>(a));
      parent.interval = c.interval >> 1;
      parent.component = c.component;
      parent.up_n += c.up_n;
      parent.down_n += c.down_n;
      parent.up_e += c.up_e;
      parent.down_e += c.down_e;
      level_moments[r][p].Add(level_moments[r + 1][a]);
      for (int b : c.neighbors) {
        const int q = parent_of_root[groups.Find(static_cast<uint32_t>(b))];
        if (q != p) pairs.emplace_back(static_cast<uint32_t>(p), static_cast<uint32_t>(q));
      }
    }
    const auto adj = Adjacency(coarse.nodes.size(), pairs);
    for (size_t p = 0; p < coarse.nodes.size(); ++p) {
      coarse.nodes[p].neighbors = adj[p];
      FillGeometry(level_moments[r][p], total_area, has_color, coarse.nodes[p]);
    }
  }

  // --- Which finest node each vertex and triangle belongs to.
  graph.triangle_node.assign(T, kInvalidIndex);
  for (size_t t = 0; t < T; ++t)
    if (triangle_piece[t] != kInvalidIndex) graph.triangle_node[t] = piece_node[triangle_piece[t]];
  graph.vertex_node.assign(mesh.positions.size(), kInvalidIndex);
  for (size_t v = 0; v < mesh.positions.size(); ++v)
    if (vertex_piece[v] != kInvalidIndex) graph.vertex_node[v] = piece_node[vertex_piece[v]];
  return graph;
}

std::vector<uint32_t> VertexNodesWithHosts(const CleanMesh& mesh, const ReebGraph& graph) {
  std::vector<uint32_t> nodes = graph.vertex_node;
  std::vector<uint32_t> in_graph, outside;
  for (uint32_t v = 0; v < nodes.size(); ++v) (nodes[v] != kInvalidIndex ? in_graph : outside).push_back(v);
  if (outside.empty() || in_graph.empty()) return nodes;
  // Cells of about one vertex spacing of the graph's surface.
  const double spacing = std::sqrt(std::max(graph.total_area, 1e-30) / static_cast<double>(in_graph.size()));
  const internal::PointGrid grid(mesh.positions, in_graph, 2.0 * spacing);
  for (uint32_t v : outside) {
    const uint32_t host = grid.Nearest(mesh.positions[v]);
    if (host != kInvalidIndex) nodes[v] = graph.vertex_node[host];
  }
  return nodes;
}

}  // namespace amrg

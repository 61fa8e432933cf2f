// Stage 5b: node tracks from topology matching and rigid registration of the
// base regions. See include/amrg/tracking.h and docs/TRACKING.md.
#include "amrg/tracking.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>
#include <utility>

namespace amrg {

namespace {

using Clock = std::chrono::steady_clock;
double MillisSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// --- A static 4-d kd-tree (x, y, z, weighted μ) with a penalised
// nearest-neighbour query. Exact at any range: used for the ground-truth
// vertex mapping (the per-frame search uses the cheaper-to-build Grid4).
class KdTree4 {
 public:
  using Point = std::array<float, 4>;

  void Build(const std::vector<Point>& points, const std::vector<uint32_t>& tags) {
    entries_.resize(points.size());
    for (size_t i = 0; i < points.size(); ++i) entries_[i] = {points[i], tags[i], static_cast<uint32_t>(i)};
    split_.assign(entries_.size(), 0);
    BuildRange(0, entries_.size());
  }

  // Nearest point to q within sqrt(max_d2), where a point whose tag t has
  // stamp[t] != value counts `penalty2` farther (squared); returns the
  // point's index in Build's input (or kInvalidIndex) and its squared
  // (penalised) distance.
  uint32_t Nearest(const Point& q, const std::vector<uint32_t>& stamp, uint32_t value, float penalty2, float max_d2,
                   float* out_d2) const {
    Query query{q, stamp.data(), value, penalty2, max_d2, kInvalidIndex};
    if (!entries_.empty()) Search(query, 0, entries_.size());
    *out_d2 = query.best_d2;
    return query.best == kInvalidIndex ? kInvalidIndex : entries_[query.best].index;
  }

 private:
  static constexpr size_t kLeaf = 8;
  struct Entry {
    Point p;
    uint32_t tag;
    uint32_t index;
  };
  struct Query {
    Point q;
    const uint32_t* stamp;
    uint32_t value;
    float penalty2;
    float best_d2;
    uint32_t best;
  };

  void BuildRange(size_t lo, size_t hi) {
    if (hi - lo <= kLeaf) return;
    Point mn, mx;
    mn.fill(std::numeric_limits<float>::max());
    mx.fill(std::numeric_limits<float>::lowest());
    for (size_t i = lo; i < hi; ++i)
      for (int d = 0; d < 4; ++d) mn[d] = std::min(mn[d], entries_[i].p[d]), mx[d] = std::max(mx[d], entries_[i].p[d]);
    int dim = 0;
    for (int d = 1; d < 4; ++d)
      if (mx[d] - mn[d] > mx[dim] - mn[dim]) dim = d;
    const size_t mid = (lo + hi) / 2;
    std::nth_element(entries_.begin() + lo, entries_.begin() + mid, entries_.begin() + hi,
                     [dim](const Entry& a, const Entry& b) { return a.p[dim] < b.p[dim]; });
    split_[mid] = static_cast<uint8_t>(dim);
    BuildRange(lo, mid);
    BuildRange(mid + 1, hi);
  }

  static float Dist2(const Point& a, const Point& b) {
    float s = 0;
    for (int d = 0; d < 4; ++d) s += (a[d] - b[d]) * (a[d] - b[d]);
    return s;
  }

  void Visit(Query& query, size_t i) const {
    const Entry& e = entries_[i];
    const float d2 = Dist2(query.q, e.p) + (query.stamp[e.tag] != query.value ? query.penalty2 : 0.0f);
    if (d2 < query.best_d2) query.best_d2 = d2, query.best = static_cast<uint32_t>(i);
  }

  void Search(Query& query, size_t lo, size_t hi) const {
    if (hi - lo <= kLeaf) {
      for (size_t i = lo; i < hi; ++i) Visit(query, i);
      return;
    }
    const size_t mid = (lo + hi) / 2;
    const int dim = split_[mid];
    const float diff = query.q[dim] - entries_[mid].p[dim];
    Visit(query, mid);
    if (diff < 0) {
      Search(query, lo, mid);
      if (diff * diff < query.best_d2) Search(query, mid + 1, hi);
    } else {
      Search(query, mid + 1, hi);
      if (diff * diff < query.best_d2) Search(query, lo, mid);
    }
  }

  std::vector<Entry> entries_;
  std::vector<uint8_t> split_;
};

// --- A uniform grid over the points' (x, y, z), with the same filtered
// nearest-neighbour query as KdTree4 (4-d distance; the grid prunes on the
// 3-d part, which never exceeds it). O(n) to build: rebuilt every frame.
class Grid4 {
 public:
  using Point = KdTree4::Point;

  // `cell` is the cell size; it is enlarged when the box would need more
  // than 8 cells per point.
  void Build(const std::vector<Point>& points, const std::vector<uint32_t>& tags, double cell) {
    const size_t n = points.size();
    lo_.fill(std::numeric_limits<float>::max());
    std::array<float, 3> hi;
    hi.fill(std::numeric_limits<float>::lowest());
    for (const Point& p : points)
      for (int d = 0; d < 3; ++d) lo_[d] = std::min(lo_[d], p[d]), hi[d] = std::max(hi[d], p[d]);
    if (n == 0) lo_.fill(0), hi.fill(0);
    cell_ = static_cast<float>(cell > 0 ? cell : 1.0);
    for (;;) {
      size_t cells = 1;
      for (int d = 0; d < 3; ++d) {
        dims_[d] = std::max(1, static_cast<int>(std::floor((hi[d] - lo_[d]) / cell_)) + 1);
        cells *= static_cast<size_t>(dims_[d]);
      }
      if (cells <= 8 * n + 64) break;
      cell_ *= 1.5f;
    }
    const size_t cells = static_cast<size_t>(dims_[0]) * dims_[1] * dims_[2];
    offsets_.assign(cells + 1, 0);
    std::vector<uint32_t> cell_of(n);
    for (size_t i = 0; i < n; ++i) {
      cell_of[i] = CellIndex(Coord(points[i], 0), Coord(points[i], 1), Coord(points[i], 2));
      ++offsets_[cell_of[i] + 1];
    }
    for (size_t c = 0; c < cells; ++c) offsets_[c + 1] += offsets_[c];
    entries_.resize(n);
    std::vector<uint32_t> fill(offsets_.begin(), offsets_.end() - 1);
    for (size_t i = 0; i < n; ++i) entries_[fill[cell_of[i]]++] = {points[i], tags[i], static_cast<uint32_t>(i)};
  }

  uint32_t Nearest(const Point& q, const std::vector<uint32_t>& stamp, uint32_t value, float penalty2, float max_d2,
                   float* out_d2) const {
    float best_d2 = max_d2;
    uint32_t best = kInvalidIndex;
    if (entries_.empty()) {
      *out_d2 = best_d2;
      return best;
    }
    // The query's cell (may lie outside the grid), then rings of cells
    // around it until no unvisited cell can hold anything nearer.
    int c[3];
    for (int d = 0; d < 3; ++d) c[d] = static_cast<int>(std::floor((q[d] - lo_[d]) / cell_));
    float outside2 = 0;  // squared distance from q to the grid's box
    for (int d = 0; d < 3; ++d) {
      const float below = lo_[d] - q[d], above = q[d] - (lo_[d] + dims_[d] * cell_);
      const float gap = std::max({below, above, 0.0f});
      outside2 += gap * gap;
    }
    const int max_ring = std::max({dims_[0], dims_[1], dims_[2]}) + std::max({std::abs(c[0]), std::abs(c[1]), std::abs(c[2])});
    for (int r = 0; r <= max_ring; ++r) {
      const float reach = std::max(0.0f, (r - 1) * cell_);
      if (reach * reach >= best_d2 || (r > 0 && outside2 >= best_d2)) break;
      const int x0 = std::max(0, c[0] - r), x1 = std::min(dims_[0] - 1, c[0] + r);
      const int y0 = std::max(0, c[1] - r), y1 = std::min(dims_[1] - 1, c[1] + r);
      const int z0 = std::max(0, c[2] - r), z1 = std::min(dims_[2] - 1, c[2] + r);
      for (int x = x0; x <= x1; ++x) {
        const bool x_edge = x == c[0] - r || x == c[0] + r;
        for (int y = y0; y <= y1; ++y) {
          const bool xy_edge = x_edge || y == c[1] - r || y == c[1] + r;
          // Only the shell of the ring: inside it, just its two z faces.
          const int step = xy_edge ? 1 : std::max(1, 2 * r);
          for (int z = xy_edge ? z0 : c[2] - r; z <= z1; z += step) {
            if (z < z0) continue;
            const uint32_t cell = CellIndex(x, y, z);
            for (uint32_t i = offsets_[cell]; i < offsets_[cell + 1]; ++i) {
              const Entry& e = entries_[i];
              float d2 = stamp[e.tag] != value ? penalty2 : 0.0f;
              for (int d = 0; d < 4; ++d) d2 += (e.p[d] - q[d]) * (e.p[d] - q[d]);
              if (d2 < best_d2) best_d2 = d2, best = e.index;
            }
          }
        }
      }
    }
    *out_d2 = best_d2;
    return best;
  }

 private:
  struct Entry {
    Point p;
    uint32_t tag;
    uint32_t index;
  };
  int Coord(const Point& p, int d) const {
    return std::clamp(static_cast<int>((p[d] - lo_[d]) / cell_), 0, dims_[d] - 1);
  }
  uint32_t CellIndex(int x, int y, int z) const {
    return static_cast<uint32_t>((static_cast<size_t>(z) * dims_[1] + y) * dims_[0] + x);
  }

  std::array<float, 3> lo_{};
  float cell_ = 1;
  int dims_[3] = {1, 1, 1};
  std::vector<uint32_t> offsets_;
  std::vector<Entry> entries_;
};

// Area-weighted vertex normals of the welded mesh.
std::vector<Vec3> VertexNormals(const CleanMesh& mesh) {
  std::vector<Vec3> normals(mesh.positions.size(), Vec3::Zero());
  for (const Triangle& t : mesh.triangles) {
    const Vec3 n = (mesh.positions[t[1]] - mesh.positions[t[0]]).cross(mesh.positions[t[2]] - mesh.positions[t[0]]);
    for (int c = 0; c < 3; ++c) normals[t[c]] += n;
  }
  for (Vec3& n : normals) {
    const double len = n.norm();
    n = len > 0 ? Vec3(n / len) : Vec3::Zero();
  }
  return normals;
}

double Diagonal(const std::vector<Vec3>& positions) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Vec3& p : positions)
    if (p.allFinite()) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  return positions.empty() || !(hi.x() >= lo.x()) ? 1.0 : std::max((hi - lo).norm(), 1e-12);
}

// A rigid motion x -> R x + t.
struct Rigid {
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
  Vec3 Apply(const Vec3& x) const { return R * x + t; }
};

Mat3 Skew(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Adds weight·|r + [-[d]x, I] δ|² to the normal equations (H, g).
void AddPointTerm(const Vec3& d, const Vec3& r, double weight, Eigen::Matrix<double, 6, 6>& H,
                  Eigen::Matrix<double, 6, 1>& g) {
  Eigen::Matrix<double, 3, 6> J;
  J.leftCols<3>() = -Skew(d);
  J.rightCols<3>().setIdentity();
  H.noalias() += weight * J.transpose() * J;
  g.noalias() += weight * J.transpose() * r;
}

Mat3 ExpSo3(const Vec3& w) {
  const double angle = w.norm();
  if (angle < 1e-12) return Mat3::Identity();
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

// Constant-velocity prediction, damped: the motion from `before` to `last`,
// scaled by `damping` (on the rotation angle and translation), applied once more.
Rigid Extrapolate(const Rigid& before, const Rigid& last, const Vec3& centre, double damping) {
  const Mat3 dR = last.R * before.R.transpose();
  Eigen::AngleAxisd aa(dR);
  const Mat3 dRs = Eigen::AngleAxisd(aa.angle() * damping, aa.axis()).toRotationMatrix();
  const Vec3 c_last = last.Apply(centre), c_before = before.Apply(centre);
  Rigid out;
  out.R = dRs * last.R;
  // The centre moves on by the damped velocity; the rotation turns about it.
  const Vec3 c_next = c_last + damping * (c_last - c_before);
  out.t = c_next - out.R * centre;
  return out;
}

struct Sample {
  Vec3 position;  // base frame
  Vec3 normal;
  double mu = 0;
};

struct Joint {
  uint32_t other = 0;   // neighbouring node
  Vec3 point;           // on the border, base frame
};

struct BaseNode {
  std::vector<Sample> samples;
  std::vector<Joint> joints;
  Vec3 centre = Vec3::Zero();   // = track base_position
  double mu = 0;                // middle of the base node's μ range
  double extent = 0;            // largest standard deviation of the base region
  // Current state.
  Rigid pose, prev_pose;        // base -> frame t (after Push), and t-1
  std::vector<int> on_nodes;    // finest nodes of the last frame the region lies on
  bool matched = true;
};

struct Correspondence {
  Vec3 y;           // the sample under the current pose
  Vec3 r;           // y − target vertex
  uint32_t sample;
  uint32_t vertex;  // welded vertex of frame t
  double e;         // point-to-plane residual r · n_target
};

// One node's registration state in the current iteration.
struct Fit {
  std::vector<Correspondence> corr;
  std::vector<uint32_t> last_vertex;  // per sample: its match in the last iteration (start of the next walk)
  double mu_shift = 0;  // added to the samples' μ in the search (a topology change moved μ)
  Vec3 centre = Vec3::Zero();  // linearisation centre: the node's centre under the pose
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();  // data term, (rotation, translation)
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  double inlier_share = 0;
  double rms = 0;
};

// A copy of a graph's levels (the per-vertex maps are not needed later).
ReebGraph GraphSkeleton(const ReebGraph& g) {
  ReebGraph out;
  out.levels = g.levels;
  out.level = g.level;
  out.total_area = g.total_area;
  out.has_color = g.has_color;
  return out;
}

// Farthest-point sample of `count` of the given vertices (deterministic: the
// first pick is the vertex nearest the centroid).
std::vector<uint32_t> FarthestPoints(const std::vector<uint32_t>& vertices, const std::vector<Vec3>& positions,
                                     int count) {
  if (vertices.size() <= static_cast<size_t>(count)) return vertices;
  Vec3 centroid = Vec3::Zero();
  for (uint32_t v : vertices) centroid += positions[v];
  centroid /= static_cast<double>(vertices.size());
  std::vector<double> d(vertices.size());
  size_t first = 0;
  for (size_t i = 0; i < vertices.size(); ++i) {
    d[i] = (positions[vertices[i]] - centroid).squaredNorm();
    if (d[i] < d[first]) first = i;
  }
  std::vector<uint32_t> out;
  out.reserve(count);
  for (size_t i = 0; i < vertices.size(); ++i) d[i] = std::numeric_limits<double>::infinity();
  size_t pick = first;
  for (int s = 0; s < count; ++s) {
    out.push_back(vertices[pick]);
    const Vec3 p = positions[vertices[pick]];
    size_t next = 0;
    for (size_t i = 0; i < vertices.size(); ++i) {
      d[i] = std::min(d[i], (positions[vertices[i]] - p).squaredNorm());
      if (d[i] > d[next]) next = i;
    }
    pick = next;
  }
  return out;
}

}  // namespace

const char* TrackStatusName(TrackStatus status) {
  return status == TrackStatus::kMatched ? "matched" : "predicted";
}

size_t TrackSegment::predicted_node_frames() const {
  size_t n = 0;
  for (const NodeTrack& node : nodes)
    for (const NodePose& p : node.poses) n += p.status == TrackStatus::kPredicted;
  return n;
}

struct Tracker::Impl {
  TrackerOptions o;
  TrackerStats stats;
  std::vector<TrackSegment> done;
  TrackSegment segment;
  bool started = false;
  int last_frame = 0;
  int bad_frames = 0;
  double diagonal = 1.0;            // of the base frame
  std::vector<BaseNode> nodes;      // per tracked node
  ReebGraph prev;                   // frame t-1's graph (levels only)
  ReebGraph base;                   // the base frame's graph (levels only)
  std::vector<Vec3> prev_velocity;  // per finest node of prev

  // Frame t's search structures and scratch, reused across frames.
  Grid4 grid;
  std::vector<uint32_t> point_vertex;  // grid point -> welded vertex
  std::vector<Vec3> normals;           // per welded vertex of frame t
  std::vector<uint32_t> stamp;         // per node of frame t: == stamp_value when allowed
  uint32_t stamp_value = 0;
  std::vector<double> scratch;
  std::vector<KdTree4::Point> vertex_point;  // per welded vertex (x, y, z, weighted μ)
  std::vector<uint32_t> adjacency_offset, adjacency;

  void StartSegment(int frame, const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph);
  void Track(int frame, const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph);
  void BuildSearch(const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph);
  void StampAllowed(const std::vector<int>& candidates, const std::vector<ReebNode>& cur_nodes);
  double Score(size_t k, const Rigid& T) const;
  void Correspond(size_t k, const Rigid& T, const CleanMesh& mesh, const ReebGraph& graph, Fit& fit);
  uint32_t Walk(const KdTree4::Point& q, uint32_t v, const std::vector<uint32_t>& vertex_node, float penalty2,
                float* out_d2) const;
  void Register(const CleanMesh& mesh, const ReebGraph& graph, const std::vector<std::vector<int>>& candidates,
                std::vector<Rigid>& pose, std::vector<Fit>& fits, std::vector<bool>& active);
  void Record(const std::vector<float>& confidence);
};

void Tracker::Impl::StartSegment(int frame, const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph) {
  if (started) {
    done.push_back(std::move(segment));
    segment = TrackSegment();
  }
  started = true;
  bad_frames = 0;
  diagonal = Diagonal(mesh.positions);
  const auto& fine = graph.finest().nodes;
  const size_t n = fine.size();
  segment.first_frame = segment.base_frame = segment.last_frame = frame;
  segment.levels = graph.levels;
  segment.nodes.assign(n, NodeTrack());
  nodes.assign(n, BaseNode());
  ++stats.segments;

  // Region vertices: frame vertices whose welded vertex lies in the node.
  std::vector<std::vector<uint32_t>> welded(n);
  for (uint32_t w = 0; w < graph.vertex_node.size(); ++w)
    if (graph.vertex_node[w] != kInvalidIndex) welded[graph.vertex_node[w]].push_back(w);
  for (uint32_t f = 0; f < mesh.frame_to_welded.size(); ++f) {
    const uint32_t w = mesh.frame_to_welded[f];
    if (w == kInvalidIndex || w >= graph.vertex_node.size() || graph.vertex_node[w] == kInvalidIndex) continue;
    segment.nodes[graph.vertex_node[w]].region_vertices.push_back(f);
  }
  const std::vector<Vec3> base_normals = VertexNormals(mesh);
  for (size_t k = 0; k < n; ++k) {
    NodeTrack& track = segment.nodes[k];
    track.id = static_cast<uint32_t>(k);
    track.interval = fine[k].interval;
    for (int m : fine[k].neighbors) track.neighbors.push_back(static_cast<uint32_t>(m));
    Vec3 centre = fine[k].position;
    if (!track.region_vertices.empty()) {
      centre = Vec3::Zero();
      for (uint32_t f : track.region_vertices) centre += mesh.positions[mesh.frame_to_welded[f]];
      centre /= static_cast<double>(track.region_vertices.size());
    }
    track.base_position = centre;
    BaseNode& node = nodes[k];
    node.centre = centre;
    node.mu = 0.5 * (fine[k].mu_min + fine[k].mu_max);
    node.extent = fine[k].extent[0];
    node.on_nodes = {static_cast<int>(k)};
    for (uint32_t w : FarthestPoints(welded[k], mesh.positions, o.samples_per_node))
      node.samples.push_back({mesh.positions[w], base_normals[w], mu.mu[w]});
  }
  // Joints: the mean of the vertices of triangles spanning two nodes.
  {
    std::vector<std::pair<uint64_t, Vec3>> sums;
    std::vector<std::pair<uint64_t, int>> counts;
    std::vector<std::tuple<uint32_t, uint32_t, uint32_t>> spans;  // (min node, max node, triangle)
    for (uint32_t t = 0; t < mesh.triangles.size(); ++t) {
      const Triangle& tri = mesh.triangles[t];
      for (int c = 0; c < 3; ++c) {
        const uint32_t na = graph.vertex_node[tri[c]], nb = graph.vertex_node[tri[(c + 1) % 3]];
        if (na == kInvalidIndex || nb == kInvalidIndex || na == nb) continue;
        spans.emplace_back(std::min(na, nb), std::max(na, nb), t);
      }
    }
    std::sort(spans.begin(), spans.end());
    spans.erase(std::unique(spans.begin(), spans.end()), spans.end());
    for (size_t i = 0; i < spans.size();) {
      size_t j = i;
      Vec3 sum = Vec3::Zero();
      int count = 0;
      while (j < spans.size() && std::get<0>(spans[j]) == std::get<0>(spans[i]) &&
             std::get<1>(spans[j]) == std::get<1>(spans[i])) {
        const Triangle& tri = mesh.triangles[std::get<2>(spans[j])];
        for (int c = 0; c < 3; ++c) sum += mesh.positions[tri[c]];
        count += 3;
        ++j;
      }
      const uint32_t a = std::get<0>(spans[i]), b = std::get<1>(spans[i]);
      const Vec3 point = sum / count;
      nodes[a].joints.push_back({b, point});
      nodes[b].joints.push_back({a, point});
      i = j;
    }
    // Graph edges with no spanning triangle (regions touching only inside a
    // triangle): tie at the midpoint of the two centres.
    for (size_t k = 0; k < n; ++k)
      for (uint32_t m : segment.nodes[k].neighbors) {
        auto& js = nodes[k].joints;
        if (std::none_of(js.begin(), js.end(), [&](const Joint& j) { return j.other == m; }))
          js.push_back({m, 0.5 * (nodes[k].centre + nodes[m].centre)});
      }
  }
  prev = GraphSkeleton(graph);
  base = prev;
  prev_velocity.assign(n, Vec3::Zero());
  Record(std::vector<float>(n, 1.0f));
}

void Tracker::Impl::Record(const std::vector<float>& confidence) {
  for (size_t k = 0; k < nodes.size(); ++k) {
    NodePose pose;
    const BaseNode& node = nodes[k];
    pose.position = node.pose.Apply(node.centre);
    pose.rotation = Eigen::Quaterniond(node.pose.R).normalized();
    pose.rotation_confidence = confidence[k];
    pose.status = node.matched ? TrackStatus::kMatched : TrackStatus::kPredicted;
    segment.nodes[k].poses.push_back(pose);
    ++stats.node_frames;
    stats.predicted_node_frames += !node.matched;
  }
  ++stats.frames;
}

void Tracker::Impl::BuildSearch(const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph) {
  normals = VertexNormals(mesh);
  const double mu_scale = o.mu_weight * diagonal;
  std::vector<KdTree4::Point> pts;
  std::vector<uint32_t> tags;  // the vertex's finest node: the search filters by node
  pts.reserve(mesh.positions.size());
  tags.reserve(mesh.positions.size());
  point_vertex.clear();
  point_vertex.reserve(mesh.positions.size());
  for (uint32_t v = 0; v < mesh.positions.size(); ++v) {
    if (graph.vertex_node[v] == kInvalidIndex) continue;
    const Vec3& p = mesh.positions[v];
    pts.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()),
                   static_cast<float>(mu_scale * mu.mu[v])});
    tags.push_back(graph.vertex_node[v]);
    point_vertex.push_back(v);
  }
  // Cells of about twice the mean vertex spacing: a few points each.
  const double spacing = pts.empty() ? 1.0 : std::sqrt(std::max(mesh.total_area, 1e-30) / pts.size());
  grid.Build(pts, tags, 2.0 * spacing);
  // Per-vertex points and the vertex adjacency, for the walks of later iterations.
  vertex_point.assign(mesh.positions.size(), KdTree4::Point{0, 0, 0, 0});
  for (size_t i = 0; i < point_vertex.size(); ++i) vertex_point[point_vertex[i]] = pts[i];
  adjacency_offset.assign(mesh.positions.size() + 1, 0);
  for (const Triangle& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) adjacency_offset[t[c] + 1] += 2;
  for (size_t v = 0; v < mesh.positions.size(); ++v) adjacency_offset[v + 1] += adjacency_offset[v];
  adjacency.resize(adjacency_offset.back());
  std::vector<uint32_t> fill(adjacency_offset.begin(), adjacency_offset.end() - 1);
  for (const Triangle& t : mesh.triangles)
    for (int c = 0; c < 3; ++c) {
      adjacency[fill[t[c]]++] = t[(c + 1) % 3];
      adjacency[fill[t[c]]++] = t[(c + 2) % 3];
    }
}

// From vertex `v`, steps to the allowed neighbour nearest to q while that
// gets nearer (a local search: after a small pose update the nearest vertex
// is close to the last one).
uint32_t Tracker::Impl::Walk(const KdTree4::Point& q, uint32_t v, const std::vector<uint32_t>& vertex_node,
                             float penalty2, float* out_d2) const {
  auto dist2 = [&](uint32_t u) {
    const KdTree4::Point& p = vertex_point[u];
    float s2 = 0;
    for (int d = 0; d < 4; ++d) s2 += (p[d] - q[d]) * (p[d] - q[d]);
    return s2;
  };
  float best = dist2(v) + (stamp[vertex_node[v]] != stamp_value ? penalty2 : 0.0f);
  for (int step = 0; step < 64; ++step) {
    uint32_t next = v;
    for (uint32_t i = adjacency_offset[v]; i < adjacency_offset[v + 1]; ++i) {
      const uint32_t u = adjacency[i];
      const uint32_t node = vertex_node[u];
      if (node == kInvalidIndex) continue;
      const float d2 = dist2(u) + (stamp[node] != stamp_value ? penalty2 : 0.0f);
      if (d2 < best) best = d2, next = u;
    }
    if (next == v) break;
    v = next;
  }
  *out_d2 = best;
  return v;
}

// Correspondences of node k's samples under pose T, restricted to the
// vertices of the nodes stamped with stamp_value; fills the node's data term.
void Tracker::Impl::Correspond(size_t k, const Rigid& T, const CleanMesh& mesh, const ReebGraph& graph,
                               Fit& fit) {
  const BaseNode& node = nodes[k];
  const double mu_scale = o.mu_weight * diagonal;
  const double gate = o.max_distance * diagonal;
  const float gate2 = static_cast<float>(gate * gate);
  // Topology steers the search only where it is consistent: not across a
  // topology change (μ shifted), where the candidates are merged regions.
  const float penalty2 =
      fit.mu_shift != 0 ? 0.0f : static_cast<float>(o.outside_penalty * o.outside_penalty * diagonal * diagonal);
  fit.centre = T.Apply(node.centre);
  fit.corr.clear();
  fit.last_vertex.resize(node.samples.size(), kInvalidIndex);
  for (size_t s = 0; s < node.samples.size(); ++s) {
    const Sample& smp = node.samples[s];
    const Vec3 y = T.Apply(smp.position);
    const KdTree4::Point q{static_cast<float>(y.x()), static_cast<float>(y.y()), static_cast<float>(y.z()),
                           static_cast<float>(mu_scale * (smp.mu + fit.mu_shift))};
    float d2 = 0;
    uint32_t v = fit.last_vertex[s];
    if (v != kInvalidIndex) {
      v = Walk(q, v, graph.vertex_node, penalty2, &d2);
    } else {
      const uint32_t hit = grid.Nearest(q, stamp, stamp_value, penalty2, gate2, &d2);
      if (hit == kInvalidIndex) continue;
      v = point_vertex[hit];
    }
    fit.last_vertex[s] = v;
    const Vec3& nt = normals[v];
    if ((T.R * smp.normal).dot(nt) < o.min_normal_dot) continue;
    const Vec3 r = y - mesh.positions[v];
    if (r.squaredNorm() > gate * gate) continue;
    fit.corr.push_back({y, r, static_cast<uint32_t>(s), v, r.dot(nt)});
  }
  const size_t m = fit.corr.size();
  fit.inlier_share = node.samples.empty() ? 0.0 : static_cast<double>(m) / node.samples.size();
  fit.H.setZero();
  fit.g.setZero();
  if (m < 3) {
    fit.rms = std::numeric_limits<double>::infinity();
    return;
  }
  // Robust scale: 1.5 x the median |point-to-plane residual| (floored), Cauchy weights.
  scratch.resize(m);
  for (size_t i = 0; i < m; ++i) scratch[i] = std::abs(fit.corr[i].e);
  std::nth_element(scratch.begin(), scratch.begin() + m / 2, scratch.end());
  const double sigma = std::max(1.5 * scratch[m / 2], 0.002 * diagonal);
  double sum_sq = 0;
  for (const Correspondence& c : fit.corr) {
    const Vec3& nt = normals[c.vertex];
    const Vec3 d = c.y - fit.centre;
    const double w = 1.0 / (1.0 + (c.e / sigma) * (c.e / sigma));
    sum_sq += c.e * c.e;
    Eigen::Matrix<double, 6, 1> J;
    J.head<3>() = d.cross(nt);
    J.tail<3>() = nt;
    fit.H.selfadjointView<Eigen::Upper>().rankUpdate(J, w);
    fit.g += (w * c.e) * J;
    if (o.point_weight > 0) AddPointTerm(d, c.r, o.point_weight * w, fit.H, fit.g);
  }
  fit.H = fit.H.selfadjointView<Eigen::Upper>();
  fit.rms = std::sqrt(sum_sq / static_cast<double>(m));
}

// Marks the candidates and their neighbours as allowed for the next searches.
void Tracker::Impl::StampAllowed(const std::vector<int>& candidates, const std::vector<ReebNode>& cur_nodes) {
  ++stamp_value;
  for (int b : candidates) {
    stamp[b] = stamp_value;
    for (int m : cur_nodes[b].neighbors) stamp[m] = stamp_value;
  }
}

// How well node k's samples under pose T lie on frame t's surface: the mean
// over (the first 12) samples of min(d² / (1% of the diagonal)², 1), d the
// (penalised) search distance; a sample with no match or a flipped normal
// counts 1.
double Tracker::Impl::Score(size_t k, const Rigid& T) const {
  const BaseNode& node = nodes[k];
  if (node.samples.empty()) return 1.0;
  const double mu_scale = o.mu_weight * diagonal;
  const float penalty2 = static_cast<float>(o.outside_penalty * o.outside_penalty * diagonal * diagonal);
  const double sigma2 = 1e-4 * diagonal * diagonal;
  // The first samples (farthest-point order: spread over the region) suffice.
  const size_t count = std::min<size_t>(node.samples.size(), 12);
  double cost = 0;
  for (size_t s = 0; s < count; ++s) {
    const Sample& smp = node.samples[s];
    const Vec3 y = T.Apply(smp.position);
    const KdTree4::Point q{static_cast<float>(y.x()), static_cast<float>(y.y()), static_cast<float>(y.z()),
                           static_cast<float>(mu_scale * smp.mu)};
    float d2 = 0;
    const uint32_t hit = grid.Nearest(q, stamp, stamp_value, penalty2, static_cast<float>(sigma2), &d2);
    if (hit == kInvalidIndex || (T.R * smp.normal).dot(normals[point_vertex[hit]]) < o.min_normal_dot) {
      cost += 1;
      continue;
    }
    cost += std::min(1.0, d2 / sigma2);
  }
  return cost / static_cast<double>(count);
}

// Step 3: all nodes with candidates registered together (Gauss-Newton; one
// sparse solve per iteration ties neighbours at their joints).
void Tracker::Impl::Register(const CleanMesh& mesh, const ReebGraph& graph,
                             const std::vector<std::vector<int>>& candidates, std::vector<Rigid>& pose,
                             std::vector<Fit>& fits, std::vector<bool>& active) {
  const size_t n = nodes.size();
  const auto& cur_nodes = graph.finest().nodes;
  std::vector<int> block(n, -1);
  int na = 0;
  for (size_t k = 0; k < n; ++k) {
    active[k] = !candidates[k].empty() && nodes[k].samples.size() >= 3;
    if (active[k]) block[k] = na++;
    // μ is nearly pose invariant, but not across a topology change (a hand
    // touching the hip takes the hip's μ): when the candidates' μ is more than
    // 1.5 intervals from the node's own, the search follows them.
    fits[k].mu_shift = 0;
    if (!active[k]) continue;
    double shift = std::numeric_limits<double>::infinity();
    for (int b : candidates[k]) {
      const double d = 0.5 * (cur_nodes[b].mu_min + cur_nodes[b].mu_max) - nodes[k].mu;
      if (std::abs(d) < std::abs(shift)) shift = d;
    }
    const double width = 1.0 / static_cast<double>(1 << graph.levels);
    if (std::abs(shift) > 1.5 * width) fits[k].mu_shift = shift;
  }
  if (na == 0) return;
  // Joint pairs among the active nodes (each once).
  struct Tie {
    uint32_t a, b;
    Vec3 point;
  };
  std::vector<Tie> ties;
  if (o.joint_weight > 0)
    for (size_t k = 0; k < n; ++k)
      if (active[k])
        for (const Joint& j : nodes[k].joints)
          if (j.other > k && active[j.other]) ties.push_back({static_cast<uint32_t>(k), j.other, j.point});

  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::SparseMatrix<double> A(6 * na, 6 * na);
  Eigen::VectorXd rhs(6 * na);
  const double scale2 = diagonal * diagonal * 1e-4;
  const double tolerance = o.settle_tolerance * diagonal;
  // A node whose last step was below the tolerance is settled: its
  // correspondences are kept and its data term moved along to first order.
  std::vector<bool> settled(n, false);
  for (int it = 0; it < o.icp_iterations; ++it) {
    for (size_t k = 0; k < n; ++k) {
      if (!active[k] || settled[k]) continue;
      // Allowed vertices: those of the candidates and of their neighbours.
      StampAllowed(candidates[k], cur_nodes);
      Correspond(k, pose[k], mesh, graph, fits[k]);
    }
    if (it + 1 == o.icp_iterations) break;
    triplets.clear();
    rhs.setZero();
    auto add_block = [&](int bi, int bj, const Eigen::Matrix<double, 6, 6>& m) {
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) triplets.emplace_back(6 * bi + i, 6 * bj + j, m(i, j));
    };
    for (size_t k = 0; k < n; ++k) {
      if (!active[k]) continue;
      Eigen::Matrix<double, 6, 6> H = fits[k].H;
      // Prior: stay at the current pose where the data say nothing.
      const double prior = o.prior_weight * static_cast<double>(std::max<size_t>(fits[k].corr.size(), 3));
      for (int i = 0; i < 3; ++i) H(i, i) += prior * scale2;
      for (int i = 3; i < 6; ++i) H(i, i) += prior;
      add_block(block[k], block[k], H);
      rhs.segment<6>(6 * block[k]) -= fits[k].g;
    }
    for (const Tie& tie : ties) {
      const double jw = o.joint_weight *
                        static_cast<double>(std::max<size_t>(std::min(fits[tie.a].corr.size(), fits[tie.b].corr.size()), 1)) /
                        4.0;
      const Vec3 pa = pose[tie.a].Apply(tie.point), pb = pose[tie.b].Apply(tie.point);
      Eigen::Matrix<double, 3, 6> Ja, Jb;
      Ja.leftCols<3>() = -Skew(pa - fits[tie.a].centre);
      Ja.rightCols<3>().setIdentity();
      Jb.leftCols<3>() = -Skew(pb - fits[tie.b].centre);
      Jb.rightCols<3>().setIdentity();
      const Vec3 r = pa - pb;  // linearised: r + Ja δa − Jb δb
      add_block(block[tie.a], block[tie.a], jw * Ja.transpose() * Ja);
      add_block(block[tie.b], block[tie.b], jw * Jb.transpose() * Jb);
      const Eigen::Matrix<double, 6, 6> cross = -jw * Ja.transpose() * Jb;
      add_block(block[tie.a], block[tie.b], cross);
      add_block(block[tie.b], block[tie.a], cross.transpose());
      rhs.segment<6>(6 * block[tie.a]) -= jw * Ja.transpose() * r;
      rhs.segment<6>(6 * block[tie.b]) += jw * Jb.transpose() * r;
    }
    A.setFromTriplets(triplets.begin(), triplets.end());
    if (it == 0) solver.analyzePattern(A);  // same pattern in every iteration
    solver.factorize(A);
    if (solver.info() != Eigen::Success) break;
    const Eigen::VectorXd delta = solver.solve(rhs);
    if (!delta.allFinite()) break;
    bool all_settled = true;
    for (size_t k = 0; k < n; ++k) {
      if (!active[k]) continue;
      const Eigen::Matrix<double, 6, 1> dk = delta.segment<6>(6 * block[k]);
      const Mat3 dR = ExpSo3(dk.head<3>());
      Rigid& T = pose[k];
      const Vec3& c = fits[k].centre;
      T.R = dR * T.R;
      T.t = dR * (T.t - c) + c + dk.tail<3>();
      const double step = dk.tail<3>().norm() + 0.05 * diagonal * dk.head<3>().norm();
      if (settled[k] || step < tolerance) {
        settled[k] = true;
        fits[k].g += fits[k].H * dk;
      }
      all_settled = all_settled && settled[k];
    }
    if (all_settled) break;  // the last correspondences stand
  }
}

void Tracker::Impl::Track(int frame, const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph) {
  const auto t0 = Clock::now();
  const size_t n = nodes.size();
  const auto& cur_nodes = graph.finest().nodes;
  const auto& prev_nodes = prev.finest().nodes;
  const size_t nc = cur_nodes.size();

  // 1. Topology matching, frame t-1 predicted by its velocity.
  std::vector<Vec3> predicted(prev_nodes.size());
  for (size_t j = 0; j < predicted.size(); ++j)
    predicted[j] = prev_nodes[j].position + o.velocity_damping * prev_velocity[j];
  const GraphMatch match = MatchGraphs(prev, graph, o.match, predicted);
  const LevelMatch& fm = match.finest();
  stats.match_ms += MillisSince(t0);
  const auto t1 = Clock::now();

  // 2. Candidates of every base node: the matches of the nodes it lay on.
  std::vector<std::vector<int>> candidates(n);
  for (size_t k = 0; k < n; ++k) {
    for (int j : nodes[k].on_nodes)
      for (int b : fm.a_to_b[j]) candidates[k].push_back(b);
    std::sort(candidates[k].begin(), candidates[k].end());
    candidates[k].erase(std::unique(candidates[k].begin(), candidates[k].end()), candidates[k].end());
  }

  // Poses predicted by constant (damped) velocity.
  std::vector<Rigid> pose(n);
  for (size_t k = 0; k < n; ++k) {
    pose[k] = Extrapolate(nodes[k].prev_pose, nodes[k].pose, nodes[k].centre, o.velocity_damping);
    nodes[k].prev_pose = nodes[k].pose;
  }
  const std::vector<Rigid> predicted_pose = pose;

  const std::vector<std::vector<int>> chained = candidates;  // frame-to-frame matches only

  // Base-anchored matching: the base graph, its nodes where the tracks
  // predict them, matched to frame t as well. It cannot drift: a node whose
  // chain of frame-to-frame matches went astray (or was broken by a topology
  // change) finds its own node again here once the topology is back.
  std::vector<Rigid> base_pose(n);
  std::vector<bool> has_base_pose(n, false);
  if (o.base_matching && o.refine) {
    const auto t2 = Clock::now();
    const auto& base_nodes = base.finest().nodes;
    std::vector<Vec3> predicted_base(n);
    for (size_t k = 0; k < n; ++k)
      predicted_base[k] = base_nodes[k].position + (pose[k].Apply(nodes[k].centre) - nodes[k].centre);
    const GraphMatch anchored = MatchGraphs(base, graph, o.match, predicted_base);
    stats.match_ms += MillisSince(t2);
    const LevelMatch& am = anchored.finest();
    for (size_t k = 0; k < n; ++k) {
      for (int b : am.a_to_b[k]) candidates[k].push_back(b);
      std::sort(candidates[k].begin(), candidates[k].end());
      candidates[k].erase(std::unique(candidates[k].begin(), candidates[k].end()), candidates[k].end());
      // A clean one-to-one partner in the node's own interval: a start that
      // puts the region where that node is (offset as in the base frame).
      const int b = am.a_partner[k];
      if (b < 0 || cur_nodes[b].interval != segment.nodes[k].interval) continue;
      const double ratio = cur_nodes[b].area / std::max(base_nodes[k].area, 1e-12);
      if (ratio > 1.5 || ratio < 1 / 1.5) continue;
      base_pose[k] = pose[k];
      base_pose[k].t += cur_nodes[b].position + pose[k].R * (nodes[k].centre - base_nodes[k].position) -
                        pose[k].Apply(nodes[k].centre);
      has_base_pose[k] = true;
    }
  }
  std::vector<Rigid> graph_pose(n);
  std::vector<bool> has_graph_pose(n, false);
  // Poses predicted by the topology match: the rigid motion (Kabsch) of the
  // barycentres of the matched nodes of k's graph neighbourhood, t-1 -> t.
  {
    std::vector<Vec3> from_b(n), to_b(n);
    std::vector<double> weight(n, 0.0);
    for (size_t k = 0; k < n; ++k) {
      if (candidates[k].empty() || nodes[k].on_nodes.empty()) continue;
      Vec3 a = Vec3::Zero(), b = Vec3::Zero();
      double wa = 0, wb = 0;
      for (int j : nodes[k].on_nodes) a += prev_nodes[j].area * prev_nodes[j].position, wa += prev_nodes[j].area;
      for (int j : candidates[k]) b += cur_nodes[j].area * cur_nodes[j].position, wb += cur_nodes[j].area;
      if (wa <= 0 || wb <= 0) continue;
      // Only a clean match: one-to-one pairs, similar area (a topology
      // change merges regions, and their barycentre says nothing).
      bool clean = wb < 1.5 * wa && wa < 1.5 * wb;
      for (int j : nodes[k].on_nodes)
        clean = clean && fm.a_partner[j] >= 0 &&
                std::find(candidates[k].begin(), candidates[k].end(), fm.a_partner[j]) != candidates[k].end();
      if (!clean) continue;
      from_b[k] = a / wa;
      to_b[k] = b / wb;
      weight[k] = 1.0;
    }
    for (size_t k = 0; k < n; ++k) {
      std::vector<uint32_t> hood{static_cast<uint32_t>(k)};
      for (uint32_t m : segment.nodes[k].neighbors) hood.push_back(m);
      Vec3 ca = Vec3::Zero(), cb = Vec3::Zero();
      double w = 0;
      for (uint32_t j : hood)
        if (weight[j] > 0) ca += from_b[j], cb += to_b[j], w += 1;
      if (weight[k] <= 0 || w < 1) continue;
      ca /= w, cb /= w;
      Mat3 dR = Mat3::Identity();
      if (w >= 3) {
        Mat3 cov = Mat3::Zero();
        for (uint32_t j : hood)
          if (weight[j] > 0) cov += (to_b[j] - cb) * (from_b[j] - ca).transpose();
        Eigen::JacobiSVD<Mat3> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
        Mat3 D = Mat3::Identity();
        if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
        dR = svd.matrixU() * D * svd.matrixV().transpose();
      }
      // x -> dR (x - ca) + cb applied after the last pose.
      Rigid g;
      g.R = dR * nodes[k].pose.R;
      g.t = dR * (nodes[k].pose.t - ca) + cb;
      graph_pose[k] = pose[k];
      graph_pose[k].t += g.Apply(nodes[k].centre) - pose[k].Apply(nodes[k].centre);
      has_graph_pose[k] = true;
    }
  }

  // Re-acquisition: a node of frame t in the base node's own interval (±1),
  // near where the node is predicted, is a candidate too (a region whose μ a
  // topology change had moved comes back to it).
  {
    const int shift = o.match.max_interval_shift;
    for (size_t k = 0; k < n; ++k) {
      const Vec3 p = pose[k].Apply(nodes[k].centre);
      const double radius = std::max(o.reacquire_radius * diagonal, 2.0 * nodes[k].extent);
      for (size_t b = 0; b < nc; ++b)
        if (std::abs(cur_nodes[b].interval - segment.nodes[k].interval) <= shift &&
            (cur_nodes[b].position - p).norm() <= radius)
          candidates[k].push_back(static_cast<int>(b));
      std::sort(candidates[k].begin(), candidates[k].end());
      candidates[k].erase(std::unique(candidates[k].begin(), candidates[k].end()), candidates[k].end());
    }
  }

  std::vector<bool> fitted(n, false), follower(n, false);
  std::vector<float> confidence(n, 0.0f);
  std::vector<std::vector<int>> hit_nodes(n);

  if (o.refine) {
    // 3. Registration onto frame t's surface.
    BuildSearch(mesh, mu, graph);
    // Where the two predictions disagree, start from the one the surface
    // supports better (fast motion defeats the velocity; a topology change
    // defeats the graph's barycentres).
    stamp.assign(nc, 0);
    stamp_value = 0;
    for (size_t k = 0; k < n; ++k) {
      if (!o.graph_start || candidates[k].empty()) continue;
      const Vec3 a = pose[k].Apply(nodes[k].centre);
      const bool try_graph = has_graph_pose[k] && (graph_pose[k].Apply(nodes[k].centre) - a).norm() > 0.005 * diagonal;
      const bool try_base = has_base_pose[k] && (base_pose[k].Apply(nodes[k].centre) - a).norm() > 0.005 * diagonal;
      if (!try_graph && !try_base) continue;
      StampAllowed(candidates[k], cur_nodes);
      double best = Score(k, pose[k]);
      if (try_graph) {
        const double score = Score(k, graph_pose[k]);
        if (score < best) best = score, pose[k] = graph_pose[k], ++stats.graph_starts;
      }
      if (try_base) {
        const double score = Score(k, base_pose[k]);
        if (score < best) best = score, pose[k] = base_pose[k], ++stats.graph_starts;
      }
    }
    std::vector<Fit> fits(n);
    std::vector<bool> active(n, false);
    Register(mesh, graph, candidates, pose, fits, active);
    for (size_t k = 0; k < n; ++k) {
      if (!active[k]) {
        // Matched by topology but too thin to register (fewer than 3
        // vertices): it follows its neighbours and keeps its match.
        if (!candidates[k].empty()) follower[k] = true;
        else ++stats.lost_matches;
        continue;
      }
      const Fit& fit = fits[k];
      if (fit.inlier_share < o.min_inlier_share || fit.rms > o.max_rms * diagonal) {
        ++stats.rejected_fits;
        continue;
      }
      fitted[k] = true;
      nodes[k].pose = pose[k];
      // Rotation confidence: conditioning of the rotational data block.
      Eigen::SelfAdjointEigenSolver<Mat3> eig(fit.H.topLeftCorner<3, 3>());
      const double ratio = eig.eigenvalues()[2] > 0 ? eig.eigenvalues()[0] / eig.eigenvalues()[2] : 0.0;
      confidence[k] = static_cast<float>(std::clamp(ratio / 0.05, 0.0, 1.0) * fit.inlier_share);
      // The nodes of frame t the region now lies on: those holding at least
      // a fifth of its correspondences (and the most voted one).
      std::vector<std::pair<int, int>> tally;  // (node, votes)
      for (const Correspondence& c : fit.corr) {
        const int node = static_cast<int>(graph.vertex_node[c.vertex]);
        auto it = std::find_if(tally.begin(), tally.end(), [&](const auto& t) { return t.first == node; });
        if (it == tally.end()) tally.emplace_back(node, 1);
        else ++it->second;
      }
      int top = 0;
      for (const auto& t : tally) top = std::max(top, t.second);
      for (const auto& t : tally)
        if (t.second == top || 5 * t.second >= static_cast<int>(fit.corr.size())) hit_nodes[k].push_back(t.first);
      std::sort(hit_nodes[k].begin(), hit_nodes[k].end());
    }
  } else {
    // Plain node-to-node copy (the baseline): the region moves with the
    // area barycentre of the nodes its frame-to-frame matches gave.
    candidates = chained;
    for (size_t k = 0; k < n; ++k) {
      if (candidates[k].empty()) {
        ++stats.lost_matches;
        continue;
      }
      Vec3 before = Vec3::Zero(), after = Vec3::Zero();
      double wa = 0, wb = 0;
      for (int j : nodes[k].on_nodes) before += prev_nodes[j].area * prev_nodes[j].position, wb += prev_nodes[j].area;
      for (int b : candidates[k]) after += cur_nodes[b].area * cur_nodes[b].position, wa += cur_nodes[b].area;
      if (wa <= 0 || wb <= 0) continue;
      nodes[k].pose.t += after / wa - before / wb;
      fitted[k] = true;
      hit_nodes[k] = candidates[k];
    }
  }

  // 4. Lost nodes (and followers): the rigid motions of the nearest fitted
  // graph neighbours (fewest edges away; all of them at that distance,
  // averaged) applied to the node; none at all: the velocity prediction.
  std::vector<int> dist(n, -1);
  std::vector<uint32_t> queue;
  for (size_t k = 0; k < n; ++k) {
    nodes[k].matched = fitted[k] || follower[k];
    if (fitted[k]) continue;
    std::fill(dist.begin(), dist.end(), -1);
    queue.assign(1, static_cast<uint32_t>(k));
    dist[k] = 0;
    std::vector<uint32_t> found;
    for (size_t qi = 0; qi < queue.size(); ++qi) {
      const uint32_t u = queue[qi];
      if (!found.empty() && dist[u] > dist[found[0]]) break;
      if (fitted[u]) {
        found.push_back(u);
        continue;
      }
      for (uint32_t m : segment.nodes[u].neighbors)
        if (dist[m] < 0) dist[m] = dist[u] + 1, queue.push_back(m);
    }
    if (found.empty()) {
      nodes[k].pose = predicted_pose[k];
    } else {
      Vec3 pos = Vec3::Zero();
      Eigen::Vector4d q = Eigen::Vector4d::Zero();
      const Eigen::Quaterniond q0(nodes[found[0]].pose.R);
      for (uint32_t m : found) {
        pos += nodes[m].pose.Apply(nodes[k].centre);
        Eigen::Quaterniond qm(nodes[m].pose.R);
        if (qm.dot(q0) < 0) qm.coeffs() = -qm.coeffs();
        q += qm.coeffs();
      }
      pos /= static_cast<double>(found.size());
      Eigen::Quaterniond qa;
      qa.coeffs() = q.normalized();
      nodes[k].pose.R = qa.toRotationMatrix();
      nodes[k].pose.t = pos - nodes[k].pose.R * nodes[k].centre;
    }
    if (follower[k]) {
      hit_nodes[k] = candidates[k];
      continue;
    }
    // Its stand-in in frame t: the node nearest to where it is predicted.
    const Vec3 p = nodes[k].pose.Apply(nodes[k].centre);
    int best = -1;
    double best_d = std::numeric_limits<double>::infinity();
    for (size_t j = 0; j < nc; ++j) {
      const double d = (cur_nodes[j].position - p).squaredNorm();
      if (d < best_d) best_d = d, best = static_cast<int>(j);
    }
    if (best >= 0) hit_nodes[k] = {best};
  }

  // Velocities of frame t's nodes: the mean motion of the base nodes on them.
  std::vector<Vec3> velocity(nc, Vec3::Zero());
  std::vector<int> count(nc, 0);
  for (size_t k = 0; k < n; ++k) {
    nodes[k].on_nodes = std::move(hit_nodes[k]);
    const Vec3 v = nodes[k].pose.Apply(nodes[k].centre) - nodes[k].prev_pose.Apply(nodes[k].centre);
    for (int j : nodes[k].on_nodes) velocity[j] += v, ++count[j];
  }
  for (size_t j = 0; j < nc; ++j)
    if (count[j]) velocity[j] /= count[j];
  prev = GraphSkeleton(graph);
  prev_velocity = std::move(velocity);
  segment.last_frame = frame;
  Record(confidence);
  stats.refine_ms += MillisSince(t1);
}

Tracker::Tracker(const TrackerOptions& options) : impl_(std::make_unique<Impl>()) { impl_->o = options; }
Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

const TrackSegment& Tracker::current() const { return impl_->segment; }
const TrackerStats& Tracker::stats() const { return impl_->stats; }

Status Tracker::Push(int frame_index, const CleanMesh& mesh, const MuField& mu, const ReebGraph& graph) {
  Impl& s = *impl_;
  if (graph.level.empty() || graph.finest().nodes.empty()) return InvalidArgument("tracker: empty graph");
  if (mu.mu.size() != mesh.positions.size() || graph.vertex_node.size() != mesh.positions.size())
    return InvalidArgument("tracker: frame " + std::to_string(frame_index) + ": graph and μ do not match the mesh");
  if (!s.started) {
    s.StartSegment(frame_index, mesh, mu, graph);
    s.last_frame = frame_index;
    return Status::Ok();
  }
  if (frame_index != s.last_frame + 1)
    return InvalidArgument("tracker: frame " + std::to_string(frame_index) + " pushed after frame " +
                           std::to_string(s.last_frame) + " (frames must come in order)");
  if (graph.levels != s.prev.levels)
    return InvalidArgument("tracker: frame " + std::to_string(frame_index) + " has " + std::to_string(graph.levels) +
                           " levels, the segment " + std::to_string(s.prev.levels));
  s.last_frame = frame_index;
  s.Track(frame_index, mesh, mu, graph);
  // 5. Segment rule.
  size_t predicted = 0;
  for (const BaseNode& node : s.nodes) predicted += !node.matched;
  if (static_cast<double>(predicted) > s.o.segment_predicted_share * static_cast<double>(s.nodes.size())) {
    if (++s.bad_frames > s.o.segment_bad_frames) {
      // The frame just tracked becomes the base of a new segment.
      for (NodeTrack& node : s.segment.nodes) node.poses.pop_back();
      s.stats.node_frames -= s.nodes.size();
      s.stats.predicted_node_frames -= predicted;
      --s.stats.frames;
      s.segment.last_frame = frame_index - 1;
      s.StartSegment(frame_index, mesh, mu, graph);
    }
  } else {
    s.bad_frames = 0;
  }
  return Status::Ok();
}

std::vector<TrackSegment> Tracker::TakeClosedSegments() {
  std::vector<TrackSegment> out = std::move(impl_->done);
  impl_->done.clear();
  return out;
}

std::vector<TrackSegment> Tracker::Finish() {
  Impl& s = *impl_;
  std::vector<TrackSegment> out = std::move(s.done);
  if (s.started) out.push_back(std::move(s.segment));
  s.done.clear();
  s.segment = TrackSegment();
  s.started = false;
  return out;
}

TrackingError MeasureTrackingError(const TrackSegment& segment, const std::vector<Vec3>& tracked_base,
                                   const std::vector<std::vector<Vec3>>& truth) {
  TrackingError out;
  if (truth.empty()) return out;
  const std::vector<Vec3>& truth_base = truth[0];
  // Region vertex -> truth vertex (identity, or nearest of the truth's base).
  std::vector<uint32_t> map;
  if (!tracked_base.empty()) {
    std::vector<KdTree4::Point> pts;
    std::vector<uint32_t> tags;
    for (uint32_t i = 0; i < truth_base.size(); ++i) {
      pts.push_back({static_cast<float>(truth_base[i].x()), static_cast<float>(truth_base[i].y()),
                     static_cast<float>(truth_base[i].z()), 0.0f});
      tags.push_back(0);
    }
    KdTree4 tree;
    tree.Build(pts, tags);
    const std::vector<uint32_t> stamp{0};
    map.resize(tracked_base.size());
    for (uint32_t i = 0; i < tracked_base.size(); ++i) {
      float d2 = 0;
      map[i] = tree.Nearest({static_cast<float>(tracked_base[i].x()), static_cast<float>(tracked_base[i].y()),
                             static_cast<float>(tracked_base[i].z()), 0.0f},
                            stamp, 0, 0.0f, std::numeric_limits<float>::max(), &d2);
    }
  }
  const int frames = std::min<int>(segment.frame_count(), static_cast<int>(truth.size()));
  std::vector<double> diag(frames);
  for (int t = 0; t < frames; ++t) diag[t] = Diagonal(truth[t]);
  for (const NodeTrack& node : segment.nodes) {
    std::vector<uint32_t> verts;
    for (uint32_t f : node.region_vertices) {
      const uint32_t v = map.empty() ? f : (f < map.size() ? map[f] : kInvalidIndex);
      if (v < truth_base.size()) verts.push_back(v);
    }
    for (int t = 1; t < frames && t < static_cast<int>(node.poses.size()); ++t) {
      ++out.total;
      out.predicted += node.poses[t].status == TrackStatus::kPredicted;
      if (verts.empty()) continue;
      Vec3 c0 = Vec3::Zero(), ct = Vec3::Zero();
      for (uint32_t v : verts) c0 += truth_base[v], ct += truth[t][v];
      c0 /= static_cast<double>(verts.size());
      ct /= static_cast<double>(verts.size());
      const Vec3 err = (node.poses[t].position - node.poses[0].position) - (ct - c0);
      out.errors.push_back(100.0 * err.norm() / diag[t]);
    }
  }
  out.node_frames = out.errors.size();
  if (!out.errors.empty()) {
    std::vector<double> sorted = out.errors;
    std::sort(sorted.begin(), sorted.end());
    out.mean = std::accumulate(sorted.begin(), sorted.end(), 0.0) / sorted.size();
    out.p95 = sorted[std::min(sorted.size() - 1, static_cast<size_t>(std::ceil(0.95 * sorted.size())) - 1)];
    out.max = sorted.back();
  }
  return out;
}

}  // namespace amrg

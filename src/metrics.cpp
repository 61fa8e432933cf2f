// Stage 8: metrics. See include/amrg/metrics.h and docs/METRICS.md.
#include "amrg/metrics.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <numeric>
#include <set>
#include <unordered_map>
#include <utility>

#include "amrg/io.h"
#include "amrg/point_grid.h"

namespace amrg {
namespace {

namespace fs = std::filesystem;

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
double ToUnit(uint64_t h) { return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0); }

double TriangleArea(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

// Static kd-tree over points for nearest-neighbour queries (median split on
// the widest axis; implicit: node = the median of its index range).
class KdTree {
 public:
  explicit KdTree(const std::vector<SurfaceSample>& samples) : samples_(samples) {
    order_.resize(samples.size());
    std::iota(order_.begin(), order_.end(), 0u);
    axis_.assign(samples.size(), 0);
    Build(0, order_.size());
  }

  // Index (into the samples) of the nearest point; ties go to the first found,
  // which depends only on the data.
  uint32_t Nearest(const Vec3& q) const {
    double best = std::numeric_limits<double>::infinity();
    uint32_t best_i = 0;
    Search(0, order_.size(), q, &best, &best_i);
    return best_i;
  }

 private:
  static constexpr size_t kLeaf = 8;
  const Vec3& P(uint32_t i) const { return samples_[i].position; }

  void Build(size_t lo, size_t hi) {
    if (hi - lo <= kLeaf) return;
    Vec3 mn = P(order_[lo]), mx = mn;
    for (size_t k = lo + 1; k < hi; ++k) {
      mn = mn.cwiseMin(P(order_[k]));
      mx = mx.cwiseMax(P(order_[k]));
    }
    int axis = 0;
    const Vec3 ext = mx - mn;
    if (ext.y() > ext[axis]) axis = 1;
    if (ext.z() > ext[axis]) axis = 2;
    const size_t mid = lo + (hi - lo) / 2;
    std::nth_element(order_.begin() + lo, order_.begin() + mid, order_.begin() + hi,
                     [&](uint32_t a, uint32_t b) {
                       const double pa = P(a)[axis], pb = P(b)[axis];
                       return pa < pb || (pa == pb && a < b);
                     });
    axis_[mid] = static_cast<uint8_t>(axis);
    Build(lo, mid);
    Build(mid + 1, hi);
  }

  void Consider(uint32_t i, const Vec3& q, double* best, uint32_t* best_i) const {
    const double d = (P(i) - q).squaredNorm();
    if (d < *best || (d == *best && i < *best_i)) {
      *best = d;
      *best_i = i;
    }
  }

  void Search(size_t lo, size_t hi, const Vec3& q, double* best, uint32_t* best_i) const {
    if (hi - lo <= kLeaf) {
      for (size_t k = lo; k < hi; ++k) Consider(order_[k], q, best, best_i);
      return;
    }
    const size_t mid = lo + (hi - lo) / 2;
    const uint32_t m = order_[mid];
    Consider(m, q, best, best_i);
    const int axis = axis_[mid];
    const double diff = q[axis] - P(m)[axis];
    if (diff < 0) {
      Search(lo, mid, q, best, best_i);
      if (diff * diff <= *best) Search(mid + 1, hi, q, best, best_i);
    } else {
      Search(mid + 1, hi, q, best, best_i);
      if (diff * diff <= *best) Search(lo, mid, q, best, best_i);
    }
  }

  const std::vector<SurfaceSample>& samples_;
  std::vector<uint32_t> order_;
  std::vector<uint8_t> axis_;
};

template <typename F>
void ParallelIndices(size_t n, F&& f) {
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1024), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) f(i);
  });
}

}  // namespace

// ------------------------------------------------------------------ sampling

double SurfaceArea(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles) {
  double area = 0;
  for (const Triangle& t : triangles)
    area += TriangleArea(positions[t[0]], positions[t[1]], positions[t[2]]);
  return area;
}

std::vector<SurfaceSample> SampleSurface(const std::vector<Vec3>& positions,
                                         const std::vector<Triangle>& triangles, size_t count,
                                         uint64_t seed) {
  std::vector<double> cumulative(triangles.size());
  double total = 0;
  for (size_t f = 0; f < triangles.size(); ++f) {
    const Triangle& t = triangles[f];
    total += TriangleArea(positions[t[0]], positions[t[1]], positions[t[2]]);
    cumulative[f] = total;
  }
  std::vector<SurfaceSample> out;
  if (!(total > 0) || !std::isfinite(total) || count == 0) return out;
  out.resize(count);
  const uint64_t key = SplitMix64(seed);
  ParallelIndices(count, [&](size_t k) {
    const uint64_t h0 = SplitMix64(key ^ (3 * static_cast<uint64_t>(k)));
    const uint64_t h1 = SplitMix64(h0 + 1);
    const uint64_t h2 = SplitMix64(h0 + 2);
    const double target = (static_cast<double>(k) + ToUnit(h0)) / static_cast<double>(count) * total;
    size_t f = static_cast<size_t>(std::upper_bound(cumulative.begin(), cumulative.end(), target) -
                                   cumulative.begin());
    if (f >= triangles.size()) {  // target rounded up to the total
      f = triangles.size() - 1;
      while (f > 0 && cumulative[f] == cumulative[f - 1]) --f;  // last with area
    }
    const Triangle& t = triangles[f];
    const Vec3& a = positions[t[0]];
    const Vec3& b = positions[t[1]];
    const Vec3& c = positions[t[2]];
    const double s = std::sqrt(ToUnit(h1)), r = ToUnit(h2);
    SurfaceSample& smp = out[k];
    smp.position = (1.0 - s) * a + s * (1.0 - r) * b + s * r * c;
    const Vec3 n = (b - a).cross(c - a);
    const double len = n.norm();
    smp.normal = len > 0 ? Vec3(n / len) : Vec3::Zero();
    smp.triangle = static_cast<uint32_t>(f);
  });
  return out;
}

// ------------------------------------------------------------------ one frame

double Psnr(double mse, double peak) {
  if (!(mse > 0)) return kPsnrCapDb;
  const double v = 10.0 * std::log10(peak * peak / mse);
  return std::isnan(v) ? 0.0 : std::min(v, kPsnrCapDb);
}

namespace {

// One direction: samples of `from` against the surface and samples of `to`.
// Distances below this fraction of the diagonal are rounding noise of the
// closest-point computation (a point on a shared triangle comes back ~1e-17
// away): they are reported as 0.
constexpr double kRoundingFloor = 1e-12;

OneSidedError OneSided(const std::vector<SurfaceSample>& from, const SurfaceDistance& to_surface,
                       const std::vector<SurfaceSample>& to_samples, const KdTree& to_tree,
                       double tau_abs, double diagonal) {
  const size_t n = from.size();
  const double floor = kRoundingFloor * diagonal;
  std::vector<double> dist(n), d1(n), d2(n);
  ParallelIndices(n, [&](size_t k) {
    const Vec3& p = from[k].position;
    const double d = to_surface.Distance(p);
    dist[k] = d <= floor ? 0.0 : d;
    const SurfaceSample& q = to_samples[to_tree.Nearest(p)];
    const Vec3 e = p - q.position;
    d1[k] = e.squaredNorm();
    const double proj = e.dot(q.normal);
    d2[k] = proj * proj;
  });
  OneSidedError r;
  r.samples = n;
  double s1 = 0, s2 = 0, sd1 = 0, sd2 = 0;
  for (size_t k = 0; k < n; ++k) {  // fixed order: deterministic sums
    r.hausdorff = std::max(r.hausdorff, dist[k]);
    s1 += dist[k];
    s2 += dist[k] * dist[k];
    sd1 += d1[k];
    sd2 += d2[k];
    if (dist[k] > tau_abs) ++r.beyond_tau;
  }
  if (n > 0) {
    r.mean = s1 / n;
    r.rms = std::sqrt(s2 / n);
    r.d1_mse = sd1 / n;
    r.d2_mse = sd2 / n;
  }
  return r;
}

// Vertex v of `decoded` is taken to be vertex v of `original`; same sizes.
VertexError VertexToVertex(const std::vector<Vec3>& original, const std::vector<Vec3>& decoded,
                           double diagonal) {
  VertexError e;
  if (original.empty()) return e;
  Vec3 mean = Vec3::Zero();
  for (const Vec3& p : original) mean += p;
  mean /= static_cast<double>(original.size());
  double max2 = 0;
  for (size_t v = 0; v < original.size(); ++v) {
    const double d2 = (decoded[v] - original[v]).squaredNorm();
    e.squared_error_sum += d2;
    max2 = std::max(max2, d2);
    e.squared_deviation_sum += (original[v] - mean).squaredNorm();
  }
  const double pct = 100.0 / diagonal;
  e.rms_pct = std::sqrt(e.squared_error_sum / static_cast<double>(original.size())) * pct;
  e.max_pct = std::sqrt(max2) * pct;
  return e;
}

}  // namespace

namespace {
// Per triangle its centroid and its three edge midpoints (a shared edge's
// twice: cheaper than finding which are shared).
std::vector<Vec3> TriangleInteriorPoints(const Frame& f) {
  std::vector<Vec3> c;
  c.reserve(4 * f.triangles.size());
  for (const Triangle& t : f.triangles) {
    const Vec3 &a = f.positions[t[0]], &b = f.positions[t[1]], &d = f.positions[t[2]];
    c.push_back((a + b + d) / 3.0);
    c.push_back(0.5 * (a + b));
    c.push_back(0.5 * (b + d));
    c.push_back(0.5 * (d + a));
  }
  return c;
}

// The largest distance of `points` to `surface` (parallel).
double LargestDistance(const std::vector<Vec3>& points, const SurfaceDistance& surface) {
  // The largest squared distance any block has found: every block's floor.
  std::atomic<double> found{0.0};
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, points.size(), 512), 0.0,
      [&](const tbb::blocked_range<size_t>& r, double worst) {
        // Consecutive vertices (and centroids) are close: each answer bounds
        // the next search, and a point within the largest distance so far of
        // the last answer's triangle cannot raise it (no search).
        SurfaceDistance::Closest c = surface.Query(points[r.begin()]);
        double worst2 = std::max(c.squared_distance, found.load(std::memory_order_relaxed));
        for (size_t i = r.begin() + 1; i < r.end(); ++i) {
          c = surface.QueryBeyond(points[i], c, worst2);
          worst2 = std::max(worst2, c.squared_distance);
        }
        for (double seen = found.load(std::memory_order_relaxed);
             worst2 > seen && !found.compare_exchange_weak(seen, worst2, std::memory_order_relaxed);) {
        }
        return std::max(worst, std::sqrt(worst2));
      },
      [](double a, double b) { return std::max(a, b); });
}
}  // namespace

StatusOr<FrameError> CompareFrames(const Frame& original, const Frame& decoded,
                                   const EvalOptions& options, const SurfaceDistance* original_surface) {
  if (!(options.tau >= 0) || !std::isfinite(options.tau))
    return InvalidArgument("tau must be a finite non-negative number");
  if (options.samples == 0) return InvalidArgument("samples must be positive");
  AMRG_RETURN_IF_ERROR(CheckTriangleMesh(original.positions, original.triangles, "original"));
  AMRG_RETURN_IF_ERROR(CheckTriangleMesh(decoded.positions, decoded.triangles, "decoded"));
  FrameError fe;
  fe.vertices = original.vertex_count();
  fe.triangles = original.triangle_count();
  fe.decoded_vertices = decoded.vertex_count();
  fe.decoded_triangles = decoded.triangle_count();
  fe.diagonal = BoundingBoxDiagonal(original.positions);
  if (!(fe.diagonal > 0)) return InvalidData("original frame has an empty bounding box");

  std::optional<SurfaceDistance> built;  // when the caller has none
  if (original_surface == nullptr) {
    StatusOr<SurfaceDistance> surface = SurfaceDistance::Build(original.positions, original.triangles);
    if (!surface.ok()) return InvalidData("original: " + surface.status().message());
    built.emplace(std::move(surface).value());
  }
  const SurfaceDistance* sa = original_surface != nullptr ? original_surface : &*built;
  StatusOr<SurfaceDistance> sb = SurfaceDistance::Build(decoded.positions, decoded.triangles);
  if (!sb.ok()) return InvalidData("decoded: " + sb.status().message());
  const std::vector<SurfaceSample> pa =
      SampleSurface(original.positions, original.triangles, options.samples, options.seed);
  const std::vector<SurfaceSample> pb =
      SampleSurface(decoded.positions, decoded.triangles, options.samples, options.seed);
  if (pa.empty() || pb.empty()) return InvalidData("a surface has no area to sample");
  const KdTree ta(pa), tb(pb);
  const double tau_abs = options.tau * fe.diagonal;
  fe.original_to_decoded = OneSided(pa, *sb, pb, tb, tau_abs, fe.diagonal);
  fe.decoded_to_original = OneSided(pb, *sa, pa, ta, tau_abs, fe.diagonal);

  const OneSidedError& ab = fe.original_to_decoded;
  const OneSidedError& ba = fe.decoded_to_original;
  const double pct = 100.0 / fe.diagonal;
  fe.hausdorff_pct = std::max(ab.hausdorff, ba.hausdorff) * pct;
  if (options.vertices_in_hausdorff) {
    const double worst = std::max({LargestDistance(original.positions, *sb), LargestDistance(decoded.positions, *sa),
                                   LargestDistance(TriangleInteriorPoints(decoded), *sa),
                                   LargestDistance(TriangleInteriorPoints(original), *sb)});
    fe.hausdorff_pct = std::max(fe.hausdorff_pct, worst * pct);
  }
  fe.rms_pct = std::max(ab.rms, ba.rms) * pct;
  fe.mean_pct = std::max(ab.mean, ba.mean) * pct;
  fe.overlap = static_cast<double>(ab.beyond_tau + ba.beyond_tau) /
               static_cast<double>(ab.samples + ba.samples);
  fe.d1_psnr_db = std::min(Psnr(ab.d1_mse, fe.diagonal), Psnr(ba.d1_mse, fe.diagonal));
  fe.d2_psnr_db = std::min(Psnr(ab.d2_mse, fe.diagonal), Psnr(ba.d2_mse, fe.diagonal));
  if (original.vertex_count() == decoded.vertex_count())
    fe.vertex = VertexToVertex(original.positions, decoded.positions, fe.diagonal);
  return fe;
}

// ------------------------------------------------------------------ matched vertices

std::optional<double> MatchedVertexBound(const Frame& input, const Frame& decoded, double radius) {
  if (!(radius > 0) || decoded.positions.empty() || input.triangles.size() != decoded.triangles.size())
    return std::nullopt;
  // A grid of cells of side 2·radius: the cube of half-side `radius`
  // around a point meets two cells per axis, its own and the one on the
  // side of the cell it is nearer.
  PointGrid grid(2 * radius);
  for (uint32_t c = 0; c < decoded.positions.size(); ++c) {
    if (!decoded.positions[c].allFinite()) return std::nullopt;
    grid.Insert(c, decoded.positions[c]);
  }
  std::vector<uint32_t> match(input.positions.size(), kInvalidIndex);
  double worst2 = 0;
  for (const Triangle& t : input.triangles)
    for (uint32_t v : t) {
      if (v >= input.positions.size()) return std::nullopt;
      if (match[v] != kInvalidIndex) continue;
      const Vec3& p = input.positions[v];
      if (!p.allFinite()) return std::nullopt;
      const PointGrid::Cell k = grid.CellOf(p);
      std::array<int64_t, 3> side;
      for (int a = 0; a < 3; ++a) side[a] = p[a] / grid.side() - static_cast<double>(k[a]) < 0.5 ? -1 : 1;
      double nearest = radius;
      for (int64_t dx = 0; dx <= 1; ++dx)
        for (int64_t dy = 0; dy <= 1; ++dy)
          for (int64_t dz = 0; dz <= 1; ++dz)
            for (uint32_t c : grid.Points({k[0] + dx * side[0], k[1] + dy * side[1], k[2] + dz * side[2]})) {
              const double d = (decoded.positions[c] - p).cwiseAbs().maxCoeff();
              if (d < nearest || (d == nearest && c < match[v])) nearest = d, match[v] = c;
            }
      if (match[v] == kInvalidIndex) return std::nullopt;
      worst2 = std::max(worst2, (decoded.positions[match[v]] - p).squaredNorm());
    }
  // Each vertex stands for its position: the first vertex there.
  auto position_ids = [](const std::vector<Vec3>& positions) {
    std::vector<uint32_t> id(positions.size());
    for (uint32_t v = 0; v < id.size(); ++v) id[v] = v;
    for (const std::vector<uint32_t>& group : CoincidentVertexGroups(positions))
      for (uint32_t v : group) id[v] = group[0];
    return id;
  };
  const std::vector<uint32_t> decoded_id = position_ids(decoded.positions);
  const std::vector<uint32_t> input_id = position_ids(input.positions);
  auto zero_area = [](const Frame& mesh, const Triangle& t) {
    return HasZeroArea(mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]]);
  };
  // The faces as sorted triples of decoded positions, the same multiset.
  auto sorted_faces = [&](const std::vector<Triangle>& faces, const std::vector<uint32_t>* map) {
    std::vector<Triangle> out(faces.size());
    for (size_t f = 0; f < faces.size(); ++f) {
      Triangle t = faces[f];
      for (uint32_t& v : t) v = decoded_id[map != nullptr ? (*map)[v] : v];
      std::sort(t.begin(), t.end());
      out[f] = t;
    }
    std::sort(out.begin(), out.end());
    return out;
  };
  if (sorted_faces(input.triangles, &match) != sorted_faces(decoded.triangles, nullptr)) return std::nullopt;
  // The metrics leave faces of zero area out (HasZeroArea). A face that
  // has zero area on one side and not on the other is a segment there, and
  // what maps onto it is on that side's surface where each of its edges is
  // an edge of a face with area (so it is on that face).
  auto segments_covered = [&](const Frame& mesh, const std::vector<uint32_t>& id) {
    auto edge = [&](uint32_t a, uint32_t b) {
      const uint64_t x = id[a], y = id[b];
      return std::min(x, y) << 32 | std::max(x, y);
    };
    // The edges of the zero-area faces (few), each to be found among the
    // edges of the faces with area, or their corners (an edge of a face of
    // zero area may be a point).
    std::vector<uint64_t> needed;
    std::vector<uint8_t> zero(mesh.triangles.size());
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      const Triangle& t = mesh.triangles[f];
      zero[f] = zero_area(mesh, t);
      if (zero[f])
        for (int k = 0; k < 3; ++k) needed.push_back(edge(t[k], t[(k + 1) % 3]));
    }
    if (needed.empty()) return true;
    std::sort(needed.begin(), needed.end());
    needed.erase(std::unique(needed.begin(), needed.end()), needed.end());
    std::vector<uint8_t> found(needed.size(), 0);
    auto mark = [&](uint64_t e) {
      const auto it = std::lower_bound(needed.begin(), needed.end(), e);
      if (it != needed.end() && *it == e) found[static_cast<size_t>(it - needed.begin())] = 1;
    };
    for (size_t f = 0; f < mesh.triangles.size(); ++f) {
      if (zero[f]) continue;
      const Triangle& t = mesh.triangles[f];
      for (int k = 0; k < 3; ++k) mark(edge(t[k], t[(k + 1) % 3])), mark(edge(t[k], t[k]));
    }
    return std::all_of(found.begin(), found.end(), [](uint8_t x) { return x != 0; });
  };
  if (!segments_covered(decoded, decoded_id) || !segments_covered(input, input_id)) return std::nullopt;
  return std::sqrt(worst2);
}

// ------------------------------------------------------------------ seams, jitter

double SeamGap(const std::vector<std::vector<uint32_t>>& groups, const std::vector<Vec3>& positions) {
  double gap2 = 0;
  for (const auto& g : groups)
    for (size_t i = 0; i < g.size(); ++i)
      for (size_t j = i + 1; j < g.size(); ++j)
        gap2 = std::max(gap2, (positions[g[i]] - positions[g[j]]).squaredNorm());
  return std::sqrt(gap2);
}

double AccelerationErrorSquaredSum(const std::vector<Vec3>& orig_prev,
                                   const std::vector<Vec3>& orig_cur,
                                   const std::vector<Vec3>& orig_next,
                                   const std::vector<Vec3>& dec_prev,
                                   const std::vector<Vec3>& dec_cur,
                                   const std::vector<Vec3>& dec_next) {
  double sum = 0;
  for (size_t i = 0; i < orig_cur.size(); ++i) {
    const Vec3 ao = orig_next[i] - 2.0 * orig_cur[i] + orig_prev[i];
    const Vec3 ad = dec_next[i] - 2.0 * dec_cur[i] + dec_prev[i];
    sum += (ad - ao).squaredNorm();
  }
  return sum;
}

// ------------------------------------------------------------------ sources

namespace {

class DirectorySource : public FrameSource {
 public:
  DirectorySource(std::vector<std::string> paths, std::vector<uint64_t> sizes, uint64_t all_bytes)
      : paths_(std::move(paths)), sizes_(std::move(sizes)), all_bytes_(all_bytes) {}
  size_t frame_count() const override { return paths_.size(); }
  StatusOr<Frame> Load(size_t index) override { return ReadFrame(paths_[index]); }
  std::string frame_name(size_t index) const override { return paths_[index]; }
  uint64_t frame_file_bytes(size_t index) const override { return sizes_[index]; }
  std::optional<uint64_t> total_bytes() const override { return all_bytes_; }
  std::optional<uint64_t> geometry_bytes() const override {
    return std::accumulate(sizes_.begin(), sizes_.end(), uint64_t{0});
  }

 private:
  std::vector<std::string> paths_;
  std::vector<uint64_t> sizes_;
  uint64_t all_bytes_;
};

class VectorSource : public FrameSource {
 public:
  VectorSource(std::vector<Frame> frames, std::optional<uint64_t> total,
               std::optional<uint64_t> geometry)
      : frames_(std::move(frames)), total_(total), geometry_(geometry) {}
  size_t frame_count() const override { return frames_.size(); }
  StatusOr<Frame> Load(size_t index) override { return frames_[index]; }
  std::optional<uint64_t> total_bytes() const override { return total_; }
  std::optional<uint64_t> geometry_bytes() const override { return geometry_; }

 private:
  std::vector<Frame> frames_;
  std::optional<uint64_t> total_, geometry_;
};

}  // namespace

StatusOr<std::unique_ptr<FrameSource>> OpenFrameDirectory(const std::string& directory) {
  AMRG_ASSIGN_OR_RETURN(std::vector<std::string> paths, ListFrames(directory));
  std::vector<uint64_t> sizes;
  for (const std::string& p : paths) {
    std::error_code ec;
    const auto s = fs::file_size(p, ec);
    if (ec) return IoError(p + ": cannot stat (" + ec.message() + ")");
    sizes.push_back(static_cast<uint64_t>(s));
  }
  uint64_t all = 0;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(directory, ec)) {
    std::error_code fec;
    if (e.is_regular_file(fec)) all += static_cast<uint64_t>(e.file_size(fec));
  }
  if (ec) return IoError(directory + ": cannot list (" + ec.message() + ")");
  return std::unique_ptr<FrameSource>(
      std::make_unique<DirectorySource>(std::move(paths), std::move(sizes), all));
}

std::unique_ptr<FrameSource> MakeVectorFrameSource(std::vector<Frame> frames,
                                                   std::optional<uint64_t> total_bytes,
                                                   std::optional<uint64_t> geometry_bytes) {
  return std::make_unique<VectorSource>(std::move(frames), total_bytes, geometry_bytes);
}

// OpenAmrgFrameSource is defined with the decoder (src/decoder.cpp).

// ------------------------------------------------------------------ sequences

SequenceError SummarizeFrames(const std::vector<FrameError>& frames) {
  SequenceError s;
  s.frames = frames.size();
  if (frames.empty()) return s;
  double rms2 = 0, mean = 0, overlap = 0, d1 = 0, d2 = 0;
  double seam_max = -1, jit2 = 0;
  size_t jit_n = 0;
  double jit_max = -1;
  for (size_t i = 0; i < frames.size(); ++i) {
    const FrameError& f = frames[i];
    if (f.hausdorff_pct > frames[s.hausdorff_worst_frame].hausdorff_pct) s.hausdorff_worst_frame = i;
    if (f.rms_pct > frames[s.rms_worst_frame].rms_pct) s.rms_worst_frame = i;
    if (f.mean_pct > frames[s.mean_worst_frame].mean_pct) s.mean_worst_frame = i;
    if (f.overlap > frames[s.overlap_worst_frame].overlap) s.overlap_worst_frame = i;
    if (f.d1_psnr_db < frames[s.d1_worst_frame].d1_psnr_db) s.d1_worst_frame = i;
    if (f.d2_psnr_db < frames[s.d2_worst_frame].d2_psnr_db) s.d2_worst_frame = i;
    rms2 += f.rms_pct * f.rms_pct;
    mean += f.mean_pct;
    overlap += f.overlap;
    d1 += f.d1_psnr_db;
    d2 += f.d2_psnr_db;
    if (f.seam_gap_pct && *f.seam_gap_pct > seam_max) {
      seam_max = *f.seam_gap_pct;
      s.seam_gap_worst_frame = i;
    }
    if (f.jitter_pct) {
      jit2 += *f.jitter_pct * *f.jitter_pct;
      ++jit_n;
      if (*f.jitter_pct > jit_max) {
        jit_max = *f.jitter_pct;
        s.jitter_worst_frame = i;
      }
    }
  }
  const double n = static_cast<double>(frames.size());
  s.hausdorff_pct = frames[s.hausdorff_worst_frame].hausdorff_pct;
  s.rms_pct = std::sqrt(rms2 / n);
  s.mean_pct = mean / n;
  s.overlap = overlap / n;
  s.d1_psnr_db = d1 / n;
  s.d2_psnr_db = d2 / n;
  if (s.seam_gap_worst_frame) s.seam_gap_pct = seam_max;
  if (jit_n > 0) s.jitter_pct = std::sqrt(jit2 / static_cast<double>(jit_n));

  // Vertex error: all frames or none (a partial sequence value would hide
  // the frames whose vertices do not correspond).
  if (std::all_of(frames.begin(), frames.end(),
                  [](const FrameError& f) { return f.vertex.has_value(); })) {
    SequenceVertexError v;
    double vrms2 = 0, error2 = 0, deviation2 = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      const VertexError& e = *frames[i].vertex;
      if (e.rms_pct > frames[v.rms_worst_frame].vertex->rms_pct) v.rms_worst_frame = i;
      if (e.max_pct > frames[v.max_worst_frame].vertex->max_pct) v.max_worst_frame = i;
      vrms2 += e.rms_pct * e.rms_pct;
      error2 += e.squared_error_sum;
      deviation2 += e.squared_deviation_sum;
    }
    v.rms_pct = std::sqrt(vrms2 / n);
    v.max_pct = frames[v.max_worst_frame].vertex->max_pct;
    // The deviation is > 0 for frames from CompareFrames (non-empty bounding
    // box); only hand-made FrameErrors reach the other two cases.
    if (deviation2 > 0)
      v.kg_error = 100.0 * std::sqrt(error2 / deviation2);
    else if (error2 > 0)
      v.kg_error = std::numeric_limits<double>::infinity();
    s.vertex = v;
  }
  return s;
}

void ComputeRatios(SizeReport* s) {
  auto ratio = [](uint64_t num, std::optional<uint64_t> den) -> std::optional<double> {
    if (!den || *den == 0) return std::nullopt;
    return static_cast<double>(num) / static_cast<double>(*den);
  };
  auto bpvf = [&](std::optional<uint64_t> bytes) -> std::optional<double> {
    if (!bytes || s->vertex_frames == 0) return std::nullopt;
    return 8.0 * static_cast<double>(*bytes) / static_cast<double>(s->vertex_frames);
  };
  s->ratio_input = ratio(s->input_bytes, s->bytes);
  s->ratio_canonical = ratio(s->canonical_bytes, s->bytes);
  s->bpvf = bpvf(s->bytes);
  s->ratio_input_geometry = ratio(s->input_bytes, s->bytes_geometry);
  s->ratio_canonical_geometry = ratio(s->canonical_bytes, s->bytes_geometry);
  s->bpvf_geometry = bpvf(s->bytes_geometry);
}

StatusOr<SequenceReport> EvaluateSequence(FrameSource& original, FrameSource& decoded,
                                          const EvalOptions& options,
                                          const EvalProgress& progress) {
  const size_t T = original.frame_count();
  if (T == 0) return InvalidData("original sequence has no frames");
  if (decoded.frame_count() != T)
    return InvalidData("frame counts differ: original " + std::to_string(T) + ", decoded " +
                       std::to_string(decoded.frame_count()));
  SequenceReport report;
  report.options = options;
  report.frames.resize(T);
  SizeReport& sizes = report.sizes;
  std::set<std::string> textures;

  tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
  const size_t block = std::max<size_t>(4, 2 * static_cast<size_t>(arena.max_concurrency()));

  // Sliding state for seams and jitter.
  std::vector<Triangle> run_triangles;
  size_t run_vertices = 0;
  bool have_run = false;
  std::vector<std::vector<uint32_t>> groups;
  std::vector<Vec3> orig_win[3], dec_win[3];  // t-2, t-1, t (positions)
  bool consistent = true;
  size_t consistent_vertices = 0;

  for (size_t begin = 0; begin < T; begin += block) {
    const size_t end = std::min(T, begin + block);
    std::vector<Frame> orig(end - begin), dec(end - begin);
    for (size_t t = begin; t < end; ++t) {
      StatusOr<Frame> a = original.Load(t);
      if (!a.ok()) return Status(a.status().code(), "original " + original.frame_name(t) + ": " + a.status().message());
      StatusOr<Frame> b = decoded.Load(t);
      if (!b.ok()) return Status(b.status().code(), "decoded " + decoded.frame_name(t) + ": " + b.status().message());
      orig[t - begin] = std::move(a).value();
      dec[t - begin] = std::move(b).value();
    }
    std::vector<Status> status(end - begin);
    arena.execute([&] {
      tbb::parallel_for(size_t{0}, end - begin, [&](size_t i) {
        StatusOr<FrameError> fe = CompareFrames(orig[i], dec[i], options);
        if (!fe.ok()) {
          status[i] = fe.status();
          return;
        }
        report.frames[begin + i] = std::move(fe).value();
      });
    });
    for (size_t i = 0; i < end - begin; ++i)
      if (!status[i].ok())
        return Status(status[i].code(),
                      "frame " + std::to_string(begin + i) + " (" + decoded.frame_name(begin + i) +
                          "): " + status[i].message());

    for (size_t t = begin; t < end; ++t) {
      const Frame& o = orig[t - begin];
      const Frame& d = dec[t - begin];
      FrameError& fe = report.frames[t];
      fe.frame = t;
      // Sizes.
      sizes.input_bytes += original.frame_file_bytes(t);
      sizes.vertex_frames += o.vertex_count();
      sizes.canonical_bytes += 12 * o.vertex_count() + 12 * o.triangle_count() +
                               (o.has_uvs() ? 8 * o.uvs.size() : 0);
      if (!o.texture_path.empty()) textures.insert(o.texture_path);
      for (const Material& m : o.materials)
        if (!m.texture_path.empty()) textures.insert(m.texture_path);  // several materials: every texture
      // Seams.
      if (!have_run || d.vertex_count() != run_vertices || d.triangles != run_triangles) {
        run_triangles = d.triangles;
        run_vertices = d.vertex_count();
        groups = CoincidentVertexGroups(d.positions);
        have_run = true;
      }
      fe.seam_gap_pct = SeamGap(groups, d.positions) * 100.0 / fe.diagonal;
      // Jitter (needs frames t-2, t-1, t: evaluated for t-1).
      if (t == 0) consistent_vertices = o.vertex_count();
      if (o.vertex_count() != consistent_vertices || d.vertex_count() != consistent_vertices)
        consistent = false;
      for (int k = 0; k < 2; ++k) {
        orig_win[k].swap(orig_win[k + 1]);
        dec_win[k].swap(dec_win[k + 1]);
      }
      orig_win[2] = o.positions;
      dec_win[2] = d.positions;
      if (consistent && t >= 2) {
        const double sum = AccelerationErrorSquaredSum(orig_win[0], orig_win[1], orig_win[2],
                                                       dec_win[0], dec_win[1], dec_win[2]);
        FrameError& mid = report.frames[t - 1];
        mid.jitter_pct = std::sqrt(sum / static_cast<double>(consistent_vertices)) * 100.0 /
                         mid.diagonal;
      }
    }
    if (progress) progress(end, T);
  }
  if (!consistent)
    for (FrameError& fe : report.frames) fe.jitter_pct.reset();
  // One frame without vertex correspondence makes the others' suspect too
  // (a remeshing decoder can match a count by chance).
  if (!std::all_of(report.frames.begin(), report.frames.end(),
                   [](const FrameError& fe) { return fe.vertex.has_value(); }))
    for (FrameError& fe : report.frames) fe.vertex.reset();

  for (const std::string& tex : textures) {
    std::error_code ec;
    const auto s = fs::file_size(tex, ec);
    if (!ec) sizes.input_texture_bytes += static_cast<uint64_t>(s);
  }
  sizes.bytes = decoded.total_bytes();
  sizes.bytes_geometry = decoded.geometry_bytes();
  ComputeRatios(&sizes);
  report.sequence = SummarizeFrames(report.frames);
  return report;
}

}  // namespace amrg

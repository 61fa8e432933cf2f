// Stage 1b: the welded, cleaned surface the geodesic graph is built on.
// The rules are listed in include/amrg/clean.h; each is counted.
#include "amrg/clean.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <unordered_map>

namespace amrg {

namespace {

struct CellKey {
  int64_t x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};

struct CellKeyHash {
  size_t operator()(const CellKey& k) const {
    uint64_t h = uint64_t(k.x) * 0x9E3779B97F4A7C15ull;
    h ^= uint64_t(k.y) * 0xC2B2AE3D27D4EB4Full + (h << 6) + (h >> 2);
    h ^= uint64_t(k.z) * 0x165667B19E3779F9ull + (h << 6) + (h >> 2);
    return size_t(h ^ (h >> 29));
  }
};

// Open-addressing hash table cell -> most recently inserted welded id.
class CellTable {
 public:
  explicit CellTable(size_t n) {
    size_t cap = 16;
    while (cap < 2 * n) cap *= 2;
    keys_.resize(cap);
    values_.assign(cap, kInvalidIndex);
    mask_ = cap - 1;
  }
  uint32_t Find(const CellKey& k) const {
    for (size_t s = CellKeyHash()(k) & mask_;; s = (s + 1) & mask_) {
      if (values_[s] == kInvalidIndex) return kInvalidIndex;
      if (keys_[s] == k) return values_[s];
    }
  }
  // Makes `w` the cell's head; returns the previous head (kInvalidIndex if none).
  uint32_t Insert(const CellKey& k, uint32_t w) {
    for (size_t s = CellKeyHash()(k) & mask_;; s = (s + 1) & mask_) {
      if (values_[s] == kInvalidIndex) {
        keys_[s] = k;
        values_[s] = w;
        return kInvalidIndex;
      }
      if (keys_[s] == k) {
        const uint32_t prev = values_[s];
        values_[s] = w;
        return prev;
      }
    }
  }

 private:
  std::vector<CellKey> keys_;
  std::vector<uint32_t> values_;
  size_t mask_ = 0;
};

// Bit pattern of a coordinate with -0 folded onto +0, for exact welding.
uint64_t CoordBits(double v) {
  if (v == 0) v = 0;
  uint64_t b;
  std::memcpy(&b, &v, sizeof(b));
  return b;
}

// Welds finite vertices (rule 2). Fills frame_to_welded / welded_to_frame / positions.
void Weld(const std::vector<Vec3>& pos, double tol, CleanMesh* out) {
  const size_t n = pos.size();
  out->frame_to_welded.assign(n, kInvalidIndex);
  out->positions.reserve(n);
  out->welded_to_frame.reserve(n);
  auto add = [&](uint32_t i) {
    const uint32_t w = static_cast<uint32_t>(out->positions.size());
    out->positions.push_back(pos[i]);
    out->welded_to_frame.push_back(i);
    out->frame_to_welded[i] = w;
    return w;
  };

  // Cell coordinates must fit comfortably in int64; otherwise (tolerance far
  // below the coordinates' magnitude, or zero) weld exactly equal positions.
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  for (const Vec3& p : pos) {
    if (p.allFinite()) lo = lo.cwiseMin(p);
  }
  double max_cells = 0;
  for (const Vec3& p : pos) {
    if (p.allFinite()) max_cells = std::max(max_cells, (p - lo).maxCoeff());
  }
  const bool use_cells = tol > 0 && std::isfinite(tol) && max_cells / tol < 1e15 && n < (size_t(1) << 31);

  if (!use_cells) {
    struct BitsKey {
      uint64_t x, y, z;
      bool operator==(const BitsKey& o) const { return x == o.x && y == o.y && z == o.z; }
    };
    struct BitsHash {
      size_t operator()(const BitsKey& k) const {
        return CellKeyHash()(CellKey{int64_t(k.x), int64_t(k.y), int64_t(k.z)});
      }
    };
    std::unordered_map<BitsKey, uint32_t, BitsHash> exact;
    exact.reserve(n);
    for (uint32_t i = 0; i < n; ++i) {
      if (!pos[i].allFinite()) continue;
      const BitsKey k{CoordBits(pos[i].x()), CoordBits(pos[i].y()), CoordBits(pos[i].z())};
      auto it = exact.find(k);
      if (it != exact.end()) {
        out->frame_to_welded[i] = it->second;
      } else {
        exact.emplace(k, add(i));
      }
    }
    return;
  }

  // Spatial hash with cells of 2 x tol: every vertex within tol of p lies in
  // p's cell or, per axis, in the neighbour on the side p is nearer to, so 8
  // cells are searched. Each welded vertex sits in the cell of its position;
  // p joins the lowest welded id within tol, which makes the result
  // independent of the hash layout.
  const double cell = 2.0 * tol;
  const double inv = 1.0 / cell;
  const double tol2 = tol * tol;
  CellTable table(n);
  std::vector<uint32_t> next;  // welded id -> next welded id in the same cell
  next.reserve(n);
  for (uint32_t i = 0; i < n; ++i) {
    const Vec3& p = pos[i];
    if (!p.allFinite()) continue;
    const Vec3 c = (p - lo) * inv;
    const CellKey k{int64_t(std::floor(c.x())), int64_t(std::floor(c.y())), int64_t(std::floor(c.z()))};
    const int sx = c.x() - double(k.x) < 0.5 ? -1 : 1;
    const int sy = c.y() - double(k.y) < 0.5 ? -1 : 1;
    const int sz = c.z() - double(k.z) < 0.5 ? -1 : 1;
    uint32_t best = kInvalidIndex;
    for (int m = 0; m < 8; ++m) {
      const CellKey q{k.x + ((m & 1) ? sx : 0), k.y + ((m & 2) ? sy : 0), k.z + ((m & 4) ? sz : 0)};
      for (uint32_t w = table.Find(q); w != kInvalidIndex; w = next[w]) {
        if (w < best && (out->positions[w] - p).squaredNorm() <= tol2) best = w;
      }
    }
    if (best != kInvalidIndex) {
      out->frame_to_welded[i] = best;
      continue;
    }
    const uint32_t w = add(i);
    next.push_back(table.Insert(k, w));
  }
}

uint32_t Find(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

// Rules 1-3: the weld and the faces that survive it (out.triangles,
// out.triangle_to_frame, their areas in `area`; the frame's diagonal in
// `diagonal`). Every way CleanFrame can fail is here: rule 4 keeps the
// first of each set of duplicates.
Status WeldAndKeepFaces(const Frame& frame, const CleanOptions& options, CleanMesh& out, std::vector<double>& area,
                        double& diagonal) {
  if (!(options.weld_tolerance >= 0) || !(options.tiny_component_share >= 0) || !(options.bridge_gap >= 0)) {
    return InvalidArgument("CleanFrame: tolerance, tiny_component_share and bridge_gap must be >= 0");
  }
  const size_t n = frame.positions.size();
  if (n >= kInvalidIndex) return InvalidArgument("CleanFrame: too many vertices");
  for (const Triangle& t : frame.triangles) {
    if (t[0] >= n || t[1] >= n || t[2] >= n) return InvalidArgument("CleanFrame: triangle index out of range");
  }
  if (frame.has_colors() && frame.colors.size() != n) {
    return InvalidArgument("CleanFrame: colour count differs from vertex count");
  }

  CleanReport& rep = out.report;
  for (const Vec3& p : frame.positions) {
    if (!p.allFinite()) ++rep.nonfinite_vertices;
  }
  if (rep.nonfinite_vertices == n) return InvalidData("CleanFrame: no finite vertex");
  const double diag = diagonal = BoundingBoxDiagonal(frame.positions);

  // 1-2. Weld.
  Weld(frame.positions, options.weld_tolerance * diag, &out);
  const size_t nw = out.positions.size();
  rep.welded_vertices = n - rep.nonfinite_vertices - nw;

  // 3. Non-finite and degenerate faces.
  const double min_area = 1e-14 * diag * diag;
  std::vector<Triangle>& tris = out.triangles;
  std::vector<uint32_t>& tri_frame = out.triangle_to_frame;
  tris.reserve(frame.triangles.size());
  tri_frame.reserve(frame.triangles.size());
  area.reserve(frame.triangles.size());
  for (size_t f = 0; f < frame.triangles.size(); ++f) {
    const Triangle& t = frame.triangles[f];
    const Triangle w{out.frame_to_welded[t[0]], out.frame_to_welded[t[1]], out.frame_to_welded[t[2]]};
    if (w[0] == kInvalidIndex || w[1] == kInvalidIndex || w[2] == kInvalidIndex) {
      ++rep.nonfinite_faces;
      continue;
    }
    if (w[0] == w[1] || w[1] == w[2] || w[0] == w[2]) {
      ++rep.degenerate_faces;
      continue;
    }
    const Vec3& a = out.positions[w[0]];
    const double face_area = 0.5 * (out.positions[w[1]] - a).cross(out.positions[w[2]] - a).norm();
    if (!(face_area > min_area)) {
      ++rep.degenerate_faces;
      continue;
    }
    tris.push_back(w);
    tri_frame.push_back(static_cast<uint32_t>(f));
    area.push_back(face_area);
  }
  if (tris.empty()) return InvalidData("CleanFrame: no face left after dropping degenerate/non-finite faces");
  return Status::Ok();
}

}  // namespace

StatusOr<CleanMesh> WeldFrame(const Frame& frame, const CleanOptions& options) {
  CleanMesh out;
  std::vector<double> area;
  double diagonal = 0;
  AMRG_RETURN_IF_ERROR(WeldAndKeepFaces(frame, options, out, area, diagonal));
  return out;
}

StatusOr<CleanMesh> CleanFrame(const Frame& frame, const CleanOptions& options) {
  CleanMesh out;
  std::vector<double> tri_area;
  double diag = 0;
  AMRG_RETURN_IF_ERROR(WeldAndKeepFaces(frame, options, out, tri_area, diag));
  CleanReport& rep = out.report;
  const size_t nw = out.positions.size();
  std::vector<Triangle> tris = std::move(out.triangles);
  std::vector<uint32_t> tri_frame = std::move(out.triangle_to_frame);

  // 4. Duplicate faces: faces bucketed by their lowest vertex (counting sort,
  // stable, so each bucket lists faces in order); equal sorted triples within
  // a bucket are duplicates of the first one.
  std::vector<uint32_t> start(nw + 1, 0);
  std::vector<uint32_t> bucket;
  auto fill_buckets = [&](size_t count, auto&& key_of) {
    std::fill(start.begin(), start.end(), 0u);
    for (size_t i = 0; i < count; ++i) ++start[key_of(i) + 1];
    for (size_t v = 0; v < nw; ++v) start[v + 1] += start[v];
    bucket.resize(count);
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t i = 0; i < count; ++i) bucket[fill[key_of(i)]++] = static_cast<uint32_t>(i);
  };
  {
    std::vector<Triangle> sorted(tris.size());
    for (size_t i = 0; i < tris.size(); ++i) {
      sorted[i] = tris[i];
      std::sort(sorted[i].begin(), sorted[i].end());
    }
    fill_buckets(tris.size(), [&](size_t i) { return sorted[i][0]; });
    std::vector<char> drop(tris.size(), 0);
    for (size_t v = 0; v < nw; ++v) {
      for (uint32_t a = start[v]; a < start[v + 1]; ++a) {
        if (drop[bucket[a]]) continue;
        for (uint32_t b = a + 1; b < start[v + 1]; ++b) {
          if (!drop[bucket[b]] && sorted[bucket[a]] == sorted[bucket[b]]) {
            drop[bucket[b]] = 1;
            ++rep.duplicate_faces;
          }
        }
      }
    }
    size_t k = 0;
    for (size_t i = 0; i < tris.size(); ++i) {
      if (drop[i]) continue;
      tris[k] = tris[i];
      tri_frame[k] = tri_frame[i];
      tri_area[k] = tri_area[i];
      ++k;
    }
    tris.resize(k);
    tri_frame.resize(k);
    tri_area.resize(k);
  }
  if (tris.empty()) return InvalidData("CleanFrame: no face left after dropping degenerate/non-finite faces");
  rep.kept_faces = tris.size();

  // 5. Edge counts: edges bucketed by their lower vertex, runs of the higher one.
  {
    const size_t ne = tris.size() * 3;
    auto lo_of = [&](size_t e) {
      const Triangle& t = tris[e / 3];
      return std::min(t[e % 3], t[(e % 3 + 1) % 3]);
    };
    auto hi_of = [&](size_t e) {
      const Triangle& t = tris[e / 3];
      return std::max(t[e % 3], t[(e % 3 + 1) % 3]);
    };
    fill_buckets(ne, lo_of);
    std::vector<uint32_t> his;
    for (size_t v = 0; v < nw; ++v) {
      his.clear();
      for (uint32_t a = start[v]; a < start[v + 1]; ++a) his.push_back(hi_of(bucket[a]));
      std::sort(his.begin(), his.end());
      for (size_t i = 0; i < his.size();) {
        size_t j = i;
        while (j < his.size() && his[j] == his[i]) ++j;
        if (j - i == 1) ++rep.boundary_edges;
        else if (j - i > 2) ++rep.nonmanifold_edges;
        i = j;
      }
    }
  }

  // 6. Components.
  std::vector<uint32_t> parent(nw);
  std::iota(parent.begin(), parent.end(), 0u);
  std::vector<char> used(nw, 0);
  for (const Triangle& t : tris) {
    used[t[0]] = used[t[1]] = used[t[2]] = 1;
    for (int c = 1; c < 3; ++c) {
      uint32_t a = Find(parent, t[0]), b = Find(parent, t[c]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  out.piece.assign(nw, kInvalidIndex);
  std::vector<uint32_t> root_id(nw, kInvalidIndex);
  uint32_t pieces = 0;
  for (uint32_t v = 0; v < nw; ++v) {
    const uint32_t r = Find(parent, v);
    if (root_id[r] == kInvalidIndex) root_id[r] = pieces++;
    out.piece[v] = root_id[r];
    if (!used[v]) ++rep.isolated_vertices;
  }
  rep.pieces = pieces;

  // 7. Gap bridges join pieces into components (gap_bridges.h).
  if (pieces > 1) out.bridges = FindGapBridges(out.positions, tris, out.piece, options.bridge_gap * diag);
  rep.bridges = out.bridges.size();
  for (const GapBridge& b : out.bridges) {
    uint32_t x = Find(parent, b.a), y = Find(parent, b.b);
    if (x != y) parent[std::max(x, y)] = std::min(x, y);
  }
  out.component.assign(nw, kInvalidIndex);
  std::fill(root_id.begin(), root_id.end(), kInvalidIndex);
  uint32_t nc = 0;
  for (uint32_t v = 0; v < nw; ++v) {
    const uint32_t r = Find(parent, v);
    if (root_id[r] == kInvalidIndex) root_id[r] = nc++;
    out.component[v] = root_id[r];
  }
  rep.bridged_pieces = pieces - nc;
  out.component_area.assign(nc, 0.0);
  std::vector<size_t> comp_faces(nc, 0);
  for (size_t i = 0; i < tris.size(); ++i) {
    const uint32_t c = out.component[tris[i][0]];
    out.component_area[c] += tri_area[i];
    ++comp_faces[c];
  }
  // Summed in face order: deterministic.
  out.total_area = 0;
  for (double a : tri_area) out.total_area += a;
  out.component_in_graph.assign(nc, true);
  const double tiny = options.tiny_component_share * out.total_area;
  for (uint32_t c = 0; c < nc; ++c) {
    if (comp_faces[c] == 0 || out.component_area[c] < tiny) {
      out.component_in_graph[c] = false;
      ++rep.tiny_components;
      rep.tiny_component_faces += comp_faces[c];
    }
  }
  rep.components = nc;

  if (frame.has_colors()) {
    out.colors.resize(nw);
    for (uint32_t w = 0; w < nw; ++w) out.colors[w] = frame.colors[out.welded_to_frame[w]];
  }
  out.triangles = std::move(tris);
  out.triangle_to_frame = std::move(tri_frame);
  return out;
}

}  // namespace amrg

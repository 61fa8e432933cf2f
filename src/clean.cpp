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
  const bool use_cells = tol > 0 && std::isfinite(tol) && max_cells / tol < 1e15;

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

  // Spatial hash: each welded vertex sits in the cell of its position; a new
  // vertex looks in the 27 cells around it (cell size = tol, so every vertex
  // within tol is found) and joins the lowest welded id within tol.
  std::unordered_map<CellKey, uint32_t, CellKeyHash> head;  // cell -> first welded id
  head.reserve(n);
  std::vector<uint32_t> next;  // welded id -> next welded id in the same cell
  next.reserve(n);
  const double inv = 1.0 / tol;
  const double tol2 = tol * tol;
  auto cell_of = [&](const Vec3& p) {
    const Vec3 c = (p - lo) * inv;
    return CellKey{int64_t(std::floor(c.x())), int64_t(std::floor(c.y())), int64_t(std::floor(c.z()))};
  };
  for (uint32_t i = 0; i < n; ++i) {
    const Vec3& p = pos[i];
    if (!p.allFinite()) continue;
    const CellKey k = cell_of(p);
    uint32_t best = kInvalidIndex;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dz = -1; dz <= 1; ++dz) {
          auto it = head.find(CellKey{k.x + dx, k.y + dy, k.z + dz});
          if (it == head.end()) continue;
          for (uint32_t w = it->second; w != kInvalidIndex; w = next[w]) {
            if (w < best && (out->positions[w] - p).squaredNorm() <= tol2) best = w;
          }
        }
      }
    }
    if (best != kInvalidIndex) {
      out->frame_to_welded[i] = best;
      continue;
    }
    const uint32_t w = add(i);
    auto [it, inserted] = head.emplace(k, w);
    next.push_back(inserted ? kInvalidIndex : it->second);
    it->second = w;
  }
}

uint32_t Find(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

}  // namespace

StatusOr<CleanMesh> CleanFrame(const Frame& frame, const CleanOptions& options) {
  if (!(options.weld_tolerance >= 0) || !(options.tiny_component_share >= 0)) {
    return InvalidArgument("CleanFrame: tolerance and tiny_component_share must be >= 0");
  }
  const size_t n = frame.positions.size();
  if (n >= kInvalidIndex) return InvalidArgument("CleanFrame: too many vertices");
  for (const Triangle& t : frame.triangles) {
    if (t[0] >= n || t[1] >= n || t[2] >= n) return InvalidArgument("CleanFrame: triangle index out of range");
  }
  if (frame.has_colors() && frame.colors.size() != n) {
    return InvalidArgument("CleanFrame: colour count differs from vertex count");
  }

  CleanMesh out;
  CleanReport& rep = out.report;
  for (const Vec3& p : frame.positions) {
    if (!p.allFinite()) ++rep.nonfinite_vertices;
  }
  if (rep.nonfinite_vertices == n) return InvalidData("CleanFrame: no finite vertex");
  const double diag = BoundingBoxDiagonal(frame.positions);

  // 1-2. Weld.
  Weld(frame.positions, options.weld_tolerance * diag, &out);
  const size_t nw = out.positions.size();
  rep.welded_vertices = n - rep.nonfinite_vertices - nw;

  // 3. Non-finite and degenerate faces.
  const double min_area = 1e-14 * diag * diag;
  std::vector<Triangle> tris;
  std::vector<uint32_t> tri_frame;
  std::vector<double> tri_area;
  tris.reserve(frame.triangles.size());
  tri_frame.reserve(frame.triangles.size());
  tri_area.reserve(frame.triangles.size());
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
    const double area = 0.5 * (out.positions[w[1]] - a).cross(out.positions[w[2]] - a).norm();
    if (!(area > min_area)) {
      ++rep.degenerate_faces;
      continue;
    }
    tris.push_back(w);
    tri_frame.push_back(static_cast<uint32_t>(f));
    tri_area.push_back(area);
  }

  // 4. Duplicate faces: sort by the sorted triple, keep the earliest of each run.
  {
    std::vector<std::array<uint32_t, 4>> keys(tris.size());
    for (uint32_t i = 0; i < tris.size(); ++i) {
      Triangle s = tris[i];
      std::sort(s.begin(), s.end());
      keys[i] = {s[0], s[1], s[2], i};
    }
    std::sort(keys.begin(), keys.end());
    std::vector<char> drop(tris.size(), 0);
    for (size_t i = 1; i < keys.size(); ++i) {
      if (keys[i][0] == keys[i - 1][0] && keys[i][1] == keys[i - 1][1] && keys[i][2] == keys[i - 1][2]) {
        drop[keys[i][3]] = 1;  // keys within a run are in face order: the first one stays
        ++rep.duplicate_faces;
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

  // 5. Edge counts.
  {
    std::vector<uint64_t> edges;
    edges.reserve(tris.size() * 3);
    for (const Triangle& t : tris) {
      for (int c = 0; c < 3; ++c) {
        const uint32_t a = t[c], b = t[(c + 1) % 3];
        edges.push_back((uint64_t(std::min(a, b)) << 32) | std::max(a, b));
      }
    }
    std::sort(edges.begin(), edges.end());
    for (size_t i = 0; i < edges.size();) {
      size_t j = i;
      while (j < edges.size() && edges[j] == edges[i]) ++j;
      if (j - i == 1) ++rep.boundary_edges;
      else if (j - i > 2) ++rep.nonmanifold_edges;
      i = j;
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
  out.component.assign(nw, kInvalidIndex);
  std::vector<uint32_t> root_id(nw, kInvalidIndex);
  uint32_t nc = 0;
  for (uint32_t v = 0; v < nw; ++v) {
    const uint32_t r = Find(parent, v);
    if (root_id[r] == kInvalidIndex) root_id[r] = nc++;
    out.component[v] = root_id[r];
    if (!used[v]) ++rep.isolated_vertices;
  }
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

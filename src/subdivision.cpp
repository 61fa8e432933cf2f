// Stage 6c's finer mesh. See include/amrg/subdivision.h.
#include "amrg/subdivision.h"

#include <algorithm>
#include <string>
#include <unordered_map>

namespace amrg {

namespace {

// Midpoint ids of every triangle's three edges (ab, bc, ca), numbered from
// `first_id` in order of first appearance; `parents` gets each new id's
// endpoints. kInvalidData for an index >= vertex_count.
Status NumberEdges(const std::vector<Triangle>& triangles, size_t vertex_count, uint32_t first_id,
                   std::vector<std::array<uint32_t, 3>>* midpoints, std::vector<std::array<uint32_t, 2>>* parents) {
  std::unordered_map<uint64_t, uint32_t> ids;
  ids.reserve(triangles.size() * 2);
  midpoints->resize(triangles.size());
  for (size_t f = 0; f < triangles.size(); ++f) {
    const Triangle& t = triangles[f];
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = t[c], b = t[(c + 1) % 3];
      if (a >= vertex_count || b >= vertex_count)
        return InvalidData("subdivision: triangle " + std::to_string(f) + " names vertex " +
                           std::to_string(std::max(a, b)) + " of " + std::to_string(vertex_count));
      const uint64_t key = (uint64_t{std::min(a, b)} << 32) | std::max(a, b);
      auto [it, inserted] = ids.emplace(key, first_id + static_cast<uint32_t>(parents->size()));
      if (inserted) parents->push_back({std::min(a, b), std::max(a, b)});
      (*midpoints)[f][c] = it->second;
    }
  }
  return Status::Ok();
}

// The four children of a triangle (a, b, c) with midpoints m = (ab, bc, ca).
void AppendChildren(const Triangle& t, const std::array<uint32_t, 3>& m, std::vector<Triangle>* out) {
  out->push_back({t[0], m[0], m[2]});
  out->push_back({m[0], t[1], m[1]});
  out->push_back({m[2], m[1], t[2]});
  out->push_back({m[0], m[1], m[2]});
}

Status CheckCounts(size_t vertices, size_t triangles) {
  if (vertices > ContainerLimits::kMaxVertices || triangles > ContainerLimits::kMaxTriangles)
    return InvalidData("subdivision: " + std::to_string(vertices) + " vertices and " + std::to_string(triangles) +
                       " triangles exceed the base mesh limits (2^24, 2^25)");
  return Status::Ok();
}

}  // namespace

StatusOr<MidpointSubdivision> SubdivideMidpoint(const Frame& base) {
  const size_t V = base.positions.size();
  MidpointSubdivision out;
  std::vector<std::array<uint32_t, 3>> mid;
  AMRG_RETURN_IF_ERROR(NumberEdges(base.triangles, V, static_cast<uint32_t>(V), &mid, &out.parents));
  AMRG_RETURN_IF_ERROR(CheckCounts(V + out.parents.size(), 4 * base.triangles.size()));
  Frame& m = out.mesh;
  m.texture_path = base.texture_path;
  m.material_name = base.material_name;
  m.materials = base.materials;
  m.positions = base.positions;
  m.positions.reserve(V + out.parents.size());
  for (const auto& [a, b] : out.parents) m.positions.push_back(0.5 * (base.positions[a] + base.positions[b]));
  m.triangles.reserve(4 * base.triangles.size());
  for (size_t f = 0; f < base.triangles.size(); ++f) AppendChildren(base.triangles[f], mid[f], &m.triangles);
  if (base.has_colors()) {
    m.colors = base.colors;
    for (const auto& [a, b] : out.parents) {
      const Rgb8& x = base.colors[a];
      const Rgb8& y = base.colors[b];
      m.colors.push_back({static_cast<uint8_t>((x.r + y.r + 1) / 2), static_cast<uint8_t>((x.g + y.g + 1) / 2),
                          static_cast<uint8_t>((x.b + y.b + 1) / 2)});
    }
  }
  if (base.has_uvs()) {
    std::vector<std::array<uint32_t, 3>> uv_mid;
    std::vector<std::array<uint32_t, 2>> uv_parents;
    const uint32_t U = static_cast<uint32_t>(base.uvs.size());
    AMRG_RETURN_IF_ERROR(NumberEdges(base.uv_triangles, U, U, &uv_mid, &uv_parents));
    m.uvs = base.uvs;
    for (const auto& [a, b] : uv_parents) m.uvs.push_back(0.5 * (base.uvs[a] + base.uvs[b]));
    m.uv_triangles.reserve(4 * base.uv_triangles.size());
    for (size_t f = 0; f < base.uv_triangles.size(); ++f) AppendChildren(base.uv_triangles[f], uv_mid[f], &m.uv_triangles);
  }
  if (!base.triangle_materials.empty()) {
    m.triangle_materials.reserve(4 * base.triangle_materials.size());
    for (uint32_t material : base.triangle_materials) m.triangle_materials.insert(m.triangle_materials.end(), 4, material);
  }
  return out;
}

StatusOr<std::vector<Triangle>> SubdivideTriangles(const std::vector<Triangle>& triangles, size_t vertex_count,
                                                   uint32_t levels, size_t* subdivided_vertex_count) {
  std::vector<Triangle> current = triangles;
  size_t V = vertex_count;
  for (uint32_t level = 0; level < levels; ++level) {
    std::vector<std::array<uint32_t, 3>> mid;
    std::vector<std::array<uint32_t, 2>> parents;
    AMRG_RETURN_IF_ERROR(NumberEdges(current, V, static_cast<uint32_t>(V), &mid, &parents));
    AMRG_RETURN_IF_ERROR(CheckCounts(V + parents.size(), 4 * current.size()));
    std::vector<Triangle> finer;
    finer.reserve(4 * current.size());
    for (size_t f = 0; f < current.size(); ++f) AppendChildren(current[f], mid[f], &finer);
    current = std::move(finer);
    V += parents.size();
  }
  *subdivided_vertex_count = V;
  return current;
}

SkinBinding SubdivideBinding(const SkinBinding& binding, const std::vector<std::array<uint32_t, 2>>& parents) {
  constexpr int K = SkinBinding::kMaxInfluences;
  SkinBinding out;
  out.weight_one = binding.weight_one;
  out.vertices = binding.vertices;
  out.vertices.reserve(binding.vertices.size() + parents.size());
  std::vector<std::pair<uint32_t, uint32_t>> summed;  // (node, weight in units of weight_one)
  for (const auto& [a, b] : parents) {
    summed.clear();
    for (uint32_t parent : {a, b})
      for (const SkinInfluence& s : binding.vertices[parent]) {
        if (s.weight == 0) continue;
        auto it = std::find_if(summed.begin(), summed.end(), [&](const auto& e) { return e.first == s.node; });
        if (it == summed.end()) summed.push_back({s.node, s.weight});
        else it->second += s.weight;
      }
    std::sort(summed.begin(), summed.end(),
              [](const auto& x, const auto& y) { return x.second != y.second ? x.second > y.second : x.first < y.first; });
    if (summed.size() > K) summed.resize(K);
    std::array<SkinInfluence, K> entry{};
    uint64_t total = 0;
    for (const auto& e : summed) total += e.second;
    if (total > 0) {
      // Floors of the rescaled weights; what rounding leaves goes to the
      // largest. A weight after the first that floors to 0 is dropped
      // (entries stay > 0; the first gets at least what the floors leave).
      uint32_t sum = 0;
      int used = 0;
      for (const auto& e : summed) {
        const uint32_t w = static_cast<uint32_t>(uint64_t{e.second} * binding.weight_one / total);
        if (w == 0 && used > 0) continue;
        entry[used++] = {e.first, static_cast<uint16_t>(w)};
        sum += w;
      }
      entry[0].weight = static_cast<uint16_t>(entry[0].weight + (binding.weight_one - sum));
    }
    out.vertices.push_back(entry);
  }
  return out;
}

StatusOr<SubdividedBase> SubdivideBase(const Frame& base, const SkinBinding& binding, uint32_t levels) {
  if (levels > kMaxSubdivisionLevels)
    return InvalidData("subdivision: " + std::to_string(levels) + " levels (at most " +
                       std::to_string(kMaxSubdivisionLevels) + ")");
  if (binding.vertices.size() != base.positions.size())
    return InvalidData("subdivision: a binding of " + std::to_string(binding.vertices.size()) + " vertices for " +
                       std::to_string(base.positions.size()) + " base vertices");
  SubdividedBase out{base, binding};
  for (uint32_t level = 0; level < levels; ++level) {
    AMRG_ASSIGN_OR_RETURN(MidpointSubdivision s, SubdivideMidpoint(out.mesh));
    out.binding = SubdivideBinding(out.binding, s.parents);
    out.mesh = std::move(s.mesh);
  }
  return out;
}

}  // namespace amrg

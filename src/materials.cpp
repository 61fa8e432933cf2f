// Several materials through the encoder (include/amrg/materials.h): frame
// materials onto the sequence's list, source triangles onto canonical ones.
#include "amrg/materials.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "amrg/container.h"

namespace amrg {

void MapFrameMaterials(const std::vector<Material>& sequence_materials, Frame* frame,
                       std::vector<std::string>* warnings) {
  if (sequence_materials.empty()) {
    if (frame->materials.size() > 1) {
      const std::string warning = "a frame has " + std::to_string(frame->materials.size()) +
                                  " materials but the first frame one: its faces get '" + frame->materials[0].name + "'";
      if (std::find(warnings->begin(), warnings->end(), warning) == warnings->end()) warnings->push_back(warning);
      frame->materials.resize(1);
      frame->triangle_materials.clear();
    }
    return;
  }
  std::vector<uint32_t> to_sequence(frame->materials.size(), 0);
  for (size_t i = 0; i < frame->materials.size(); ++i) {
    const std::string& name = frame->materials[i].name;
    auto it = std::find_if(sequence_materials.begin(), sequence_materials.end(),
                           [&](const Material& m) { return m.name == name; });
    if (it != sequence_materials.end()) {
      to_sequence[i] = static_cast<uint32_t>(it - sequence_materials.begin());
      continue;
    }
    const std::string warning = "material '" + name + "' is not one of the first frame's: its faces get '" +
                                sequence_materials.front().name + "'";
    if (std::find(warnings->begin(), warnings->end(), warning) == warnings->end()) warnings->push_back(warning);
  }
  std::vector<uint32_t> ids(frame->triangles.size());
  for (size_t f = 0; f < ids.size(); ++f) {
    const uint32_t own = frame->triangle_material(f);
    ids[f] = own < to_sequence.size() ? to_sequence[own] : 0;
  }
  frame->materials = sequence_materials;
  frame->triangle_materials = std::move(ids);
}

namespace {

Vec3 Centroid(const Frame& frame, const Triangle& t) {
  return (frame.positions[t[0]] + frame.positions[t[1]] + frame.positions[t[2]]) / 3.0;
}

// Nearest-point queries over the source triangles' centroids: a uniform
// grid searched in growing cubes of cells until the nearest point found is
// closer than any cell outside the cube can be.
class CentroidIndex {
 public:
  explicit CentroidIndex(std::vector<Vec3> points) : points_(std::move(points)) {
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    for (const Vec3& p : points_)
      if (p.allFinite()) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const double extent = points_.empty() || !(hi.x() >= lo.x()) ? 1.0 : (hi - lo).maxCoeff();
    // About 2 points per cell along each axis for a surface of n triangles.
    cell_ = std::max(extent / std::max(1.0, std::sqrt(static_cast<double>(points_.size()))), 1e-12);
    for (uint32_t i = 0; i < points_.size(); ++i)
      if (points_[i].allFinite()) cells_[Key(points_[i])].push_back(i);
    max_ring_ = static_cast<int64_t>(std::ceil(extent / cell_)) + 2;
  }

  // Index of the nearest point (lowest index on ties); kInvalidIndex if none.
  uint32_t Nearest(const Vec3& q) const {
    if (!q.allFinite()) return kInvalidIndex;
    const std::array<int64_t, 3> k = Key(q);
    uint32_t best = kInvalidIndex;
    double best_d = 1e300;
    for (int64_t r = 0; r <= max_ring_; ++r) {
      for (int64_t dx = -r; dx <= r; ++dx)
        for (int64_t dy = -r; dy <= r; ++dy)
          for (int64_t dz = -r; dz <= r; ++dz) {
            if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != r) continue;  // this ring's shell only
            auto it = cells_.find({k[0] + dx, k[1] + dy, k[2] + dz});
            if (it == cells_.end()) continue;
            for (uint32_t i : it->second) {
              const double d = (points_[i] - q).squaredNorm();
              if (d < best_d || (d == best_d && i < best)) best_d = d, best = i;
            }
          }
      if (best != kInvalidIndex && std::sqrt(best_d) <= static_cast<double>(r) * cell_) break;
    }
    return best;
  }

 private:
  std::array<int64_t, 3> Key(const Vec3& p) const {
    return {static_cast<int64_t>(std::floor(p.x() / cell_)), static_cast<int64_t>(std::floor(p.y() / cell_)),
            static_cast<int64_t>(std::floor(p.z() / cell_))};
  }
  std::vector<Vec3> points_;
  double cell_ = 1;
  int64_t max_ring_ = 0;
  std::map<std::array<int64_t, 3>, std::vector<uint32_t>> cells_;
};

}  // namespace

std::vector<uint32_t> CanonicalTriangleMaterials(const Frame& source, const Frame& canonical, bool exact_layout) {
  std::vector<uint32_t> out(canonical.triangles.size(), 0);
  if (source.triangle_materials.size() != source.triangles.size()) return out;
  if (exact_layout && canonical.triangles.size() == source.triangles.size()) return source.triangle_materials;
  std::vector<Vec3> centroids(source.triangles.size());
  for (size_t f = 0; f < centroids.size(); ++f) centroids[f] = Centroid(source, source.triangles[f]);
  const CentroidIndex index(std::move(centroids));
  for (size_t f = 0; f < out.size(); ++f) {
    const uint32_t s = index.Nearest(Centroid(canonical, canonical.triangles[f]));
    if (s != kInvalidIndex) out[f] = source.triangle_materials[s];
  }
  return out;
}

Status AttachFaceMaterials(const Frame& source, bool exact_layout, uint32_t material_count, EncodedBaseMesh* base) {
  base->mesh.triangle_materials.clear();
  base->face_materials.clear();
  if (material_count < 2) return Status::Ok();
  std::vector<uint32_t> ids = CanonicalTriangleMaterials(source, base->mesh, exact_layout);
  if (std::all_of(ids.begin(), ids.end(), [](uint32_t m) { return m == 0; })) return Status::Ok();
  AMRG_ASSIGN_OR_RETURN(base->face_materials, EncodeFaceMaterials(ids, material_count));
  base->mesh.triangle_materials = std::move(ids);
  return Status::Ok();
}

const EncodedTexture* SequenceTexture(const EncodedSequence& sequence, uint32_t index) {
  if (index == 0) return sequence.texture ? &*sequence.texture : nullptr;
  return index - 1 < sequence.extra_textures.size() ? &sequence.extra_textures[index - 1] : nullptr;
}

std::vector<Material> SequenceMaterials(const EncodedSequence& sequence) {
  std::vector<Material> out;
  for (const EncodedMaterial& m : sequence.materials) {
    const EncodedTexture* texture = m.texture == kInvalidIndex ? nullptr : SequenceTexture(sequence, m.texture);
    out.push_back({m.name, texture ? texture->file_name : std::string()});
  }
  return out;
}

}  // namespace amrg

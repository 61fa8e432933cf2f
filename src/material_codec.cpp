// Per-triangle material indices of a base mesh: the FMAT chunk payload
// (docs/FORMAT.md §FMAT). Exporters write a material's faces together, so a
// triangle mostly has the material of the triangle before it: one adaptive
// "same as before" decision per triangle (its context: whether the previous
// triangle repeated too), an explicit index otherwise.
#include <string>
#include <vector>

#include "amrg/container.h"
#include "bitstream.h"
#include "entropy.h"

namespace amrg {
namespace {

using internal::BitModel;
using internal::ByteReader;
using internal::ByteWriter;
using internal::IntModel;
using internal::RangeDecoder;
using internal::RangeEncoder;

struct FaceMaterialModels {
  BitModel same_as_previous[2];  // [the previous triangle repeated its predecessor]
  IntModel index;
};

Status CheckMaterialCount(uint32_t material_count) {
  if (material_count < 2 || material_count > ContainerLimits::kMaxMaterials)
    return InvalidArgument("face materials: material count " + std::to_string(material_count) + " out of 2..1024");
  return Status::Ok();
}

}  // namespace

StatusOr<std::string> EncodeFaceMaterials(const std::vector<uint32_t>& triangle_materials, uint32_t material_count) {
  AMRG_RETURN_IF_ERROR(CheckMaterialCount(material_count));
  if (triangle_materials.empty() || triangle_materials.size() > ContainerLimits::kMaxTriangles)
    return InvalidArgument("face materials: " + std::to_string(triangle_materials.size()) + " triangles");
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(triangle_materials.size());
  RangeEncoder enc;
  FaceMaterialModels m;
  bool repeated = false;
  for (size_t f = 0; f < triangle_materials.size(); ++f) {
    const uint32_t id = triangle_materials[f];
    if (id >= material_count)
      return InvalidArgument("face materials: triangle " + std::to_string(f) + " has material " + std::to_string(id) +
                             " of " + std::to_string(material_count));
    if (f > 0) {
      const bool same = id == triangle_materials[f - 1];
      enc.EncodeBit(&m.same_as_previous[repeated], same);
      repeated = same;
      if (same) continue;
    }
    EncodeUnsigned(&enc, &m.index, id);
  }
  w.PutBytes(enc.Finish());
  return out;
}

StatusOr<std::vector<uint32_t>> DecodeFaceMaterials(std::string_view bytes, size_t triangle_count,
                                                    uint32_t material_count) {
  if (material_count < 2 || material_count > ContainerLimits::kMaxMaterials)
    return InvalidData("face materials: material count " + std::to_string(material_count) + " out of 2..1024");
  ByteReader r(bytes);
  uint32_t count = 0;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxTriangles, "triangle count", &count));
  if (count != triangle_count)
    return InvalidData("face materials: " + std::to_string(count) + " triangles for a base mesh of " +
                       std::to_string(triangle_count));
  if (count == 0) return InvalidData("face materials: no triangle");
  const std::string_view stream = r.rest();
  AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(count, stream.size(), "face materials"));
  RangeDecoder dec(stream);
  FaceMaterialModels m;
  std::vector<uint32_t> ids(count);
  bool repeated = false;
  for (uint32_t f = 0; f < count; ++f) {
    if (f > 0) {
      const bool same = dec.DecodeBit(&m.same_as_previous[repeated]) != 0;
      repeated = same;
      if (same) {
        ids[f] = ids[f - 1];
        continue;
      }
    }
    const uint64_t id = DecodeUnsigned(&dec, &m.index);
    if (id >= material_count)
      return InvalidData("face materials: triangle " + std::to_string(f) + " names material " + std::to_string(id) +
                         " of " + std::to_string(material_count));
    ids[f] = static_cast<uint32_t>(id);
    if (dec.overrun()) return InvalidData("face materials: the stream ends early");
  }
  AMRG_RETURN_IF_ERROR(dec.Finish("face materials"));
  return ids;
}

}  // namespace amrg

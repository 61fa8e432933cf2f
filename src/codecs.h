// Internal: helpers shared between the part coders and the container.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg::internal {

// The canonical vertex count declared in a BMSH payload's prefix (no Draco
// decode).
StatusOr<uint32_t> BaseMeshVertexCount(std::string_view bmsh_payload);

// The own-layout stream of an exact-layout base mesh (src/layout_mesh_codec.cpp,
// docs/FORMAT.md §"Own layout"): positions quantised to `position_bits` over
// the bounding box, the faces in their order, per-vertex colours if asked.
// Two codings: 1.4's, and 1.5's, which also names a new vertex as "the
// smallest not used yet" (one decision: meshes numbered in face order) and
// codes the shared edge's rank and rotation with the previous face's rank.
enum class LayoutCoding { k14, k15 };
StatusOr<std::string> EncodeLayoutMesh(const Frame& mesh, int position_bits, bool with_colors,
                                       LayoutCoding coding = LayoutCoding::k15);
// Decodes it into vertex_count vertices and triangle_count faces (no UVs).
StatusOr<Frame> DecodeLayoutMesh(std::string_view stream, uint32_t vertex_count, uint32_t triangle_count,
                                 bool with_colors, LayoutCoding coding);
// Peak memory of DecodeLayoutMesh, bytes (every half-edge open at once).
uint64_t EstimateLayoutMeshDecodeBytes(uint64_t vertices, uint64_t triangles);

}  // namespace amrg::internal

// Several materials through the codec: the sequence's material list (MATL),
// each frame's materials mapped onto it, and each canonical base triangle's
// material (FMAT). See docs/FORMAT.md §MATL, §FMAT.
#pragma once

#include <string>
#include <vector>

#include "amrg/encoded_sequence.h"
#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

// Rewrites frame->triangle_materials as indices into `sequence_materials`
// (by name), one per triangle, and sets frame->materials to that list. A
// material the list does not hold gets index 0 and is named in `warnings`
// (once per name). With an empty list (the first frame had one material), a
// frame of several keeps only its first, with a warning.
void MapFrameMaterials(const std::vector<Material>& sequence_materials, Frame* frame,
                       std::vector<std::string>* warnings);

// Material of each canonical base triangle, from the source frame it was
// encoded from (source.triangle_materials, one per source triangle):
// - exact layout (same triangle count, canonical triangle f = source
//   triangle f): copied;
// - otherwise (Draco's edgebreaker reorders faces and quantises positions):
//   the source triangle whose centroid is nearest the canonical triangle's
//   (ties: the lowest source index). Deterministic.
std::vector<uint32_t> CanonicalTriangleMaterials(const Frame& source, const Frame& canonical, bool exact_layout);

// Sets base->mesh.triangle_materials and base->face_materials (FMAT) from
// the source frame; leaves both empty when every triangle has material 0
// or material_count < 2.
Status AttachFaceMaterials(const Frame& source, bool exact_layout, uint32_t material_count, EncodedBaseMesh* base);

// Texture `index` of the sequence (0 = texture, k ≥ 1 = extra_textures[k-1]);
// nullptr when there is none.
const EncodedTexture* SequenceTexture(const EncodedSequence& sequence, uint32_t index);

// The sequence's materials as decoded frames carry them: each MATL entry's
// name, and its texture's file name as texture_path (empty: none). Empty for
// a sequence of one material or none.
std::vector<Material> SequenceMaterials(const EncodedSequence& sequence);

}  // namespace amrg

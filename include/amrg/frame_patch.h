// Stage 6d: local patches of remeshed frames (the PTCA chunk, format 1.9;
// PTCH in 1.8).
//
// A tracked segment holds while its pose layer, corrected along the normals,
// stays within the bound of every frame's surface. Where it fails, it mostly
// fails locally: a hand the tracker lost, a fold the base mesh's triangles
// bridge, a part the base frame did not have. Until 1.8 such a frame started
// a new segment (a base mesh of its own, ~5 KB on samba_tvm). A patch keeps
// the frame in its segment instead: the decoded triangles with a point
// beyond a distance of the input's surface are removed, and the input's own
// triangles with a point beyond that distance of what is left are added, as
// a small mesh quantised to the bound ("beyond": not proven within). Both directions of the surface
// distance are then covered: the kept decoded triangles lie near the input,
// and every part of the input lies near a kept or an added triangle. The
// patch is not stitched to the surface around it: its borders are cracks
// narrower than the bound.
//
// The decoder (ApplyFramePatch) only removes and appends; which triangles
// go and come is the encoder's search (BuildFramePatch), whose patched frame
// is proven within the bound like any decoded frame (proven_distance.h).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "amrg/container.h"
#include "amrg/encoded_sequence.h"
#include "amrg/mesh.h"
#include "amrg/proven_distance.h"
#include "amrg/status.h"
#include "amrg/surface_distance.h"

namespace amrg {

// The segment's patch of segment frame `frame`, or nullptr.
const FramePatch* FindFramePatch(const EncodedSegment& segment, uint32_t frame);

// `frame` (a corrected frame of the patch's segment: CorrectedMesh()'s
// triangles, UVs, colours, materials) with the patch applied: its removed
// triangles dropped, with their corner UVs and materials, and the vertices
// no remaining triangle uses; then the patch mesh's vertices, triangles,
// corner UVs, colours and materials appended. Fails (kInvalidData) where a
// removed index is out of range or the patch's attributes are not the
// frame's (UVs, colours: both or neither).
Status ApplyFramePatch(const FramePatch& patch, Frame& frame);

// How a patches chunk codes the triangles each patch removes.
enum class PatchCoding {
  kGaps,      // PTCH (1.8): each removed triangle as a varint, its gap from the one before
  kContexts,  // PTCA (1.9): one range-coded stream of every patch's removed set, bit by bit
              // in the context of the base triangle's neighbours and the previous patch
};

// What a patches chunk is coded against: the segment's frame count, its
// corrected mesh (the base mesh's triangles subdivided `subdivision_levels`
// times, each base triangle's 4^levels children consecutive), its
// attributes, the sequence's materials (MATL; 0 without).
struct PatchedSegmentShape {
  uint32_t frame_count = 0;
  const std::vector<Triangle>* base_triangles = nullptr;
  uint32_t subdivision_levels = 0;
  bool uvs = false, colors = false;
  uint32_t material_count = 0;
  uint64_t corrected_triangles() const;
};
// The shape of `segment` (its base mesh decoded, its subdivision levels set).
PatchedSegmentShape ShapeOfPatchedSegment(const EncodedSegment& segment, uint32_t material_count);

// PTCH or PTCA payload (docs/FORMAT.md §PTCH, §PTCA) of a segment's
// patches. `patch_bytes`, where given, receives each patch's share of it:
// its own bytes, and under kContexts its part of the removed triangles'
// stream by the bits its decisions cost.
StatusOr<std::string> EncodeFramePatches(const std::vector<FramePatch>& patches, const PatchedSegmentShape& shape,
                                         PatchCoding coding = PatchCoding::kContexts,
                                         std::vector<size_t>* patch_bytes = nullptr);
// What a writer stores: the smaller of the two payloads. PTCA is smaller
// wherever the patches remove regions (samba_tvm at E 0.5: 9.5 KB of gaps
// → 2.8 KB), PTCH where they remove a few scattered triangles of a large
// mesh (PTCA spends at least 0.011 bit, the least an adaptive decision
// costs, on each base triangle of each patch).
struct EncodedPatches {
  PatchCoding coding = PatchCoding::kContexts;
  std::string payload;
  std::vector<size_t> patch_bytes;  // each patch's share of it
};
StatusOr<EncodedPatches> EncodeSmallerFramePatches(const std::vector<FramePatch>& patches,
                                                   const PatchedSegmentShape& shape);
// Decodes a PTCH or PTCA payload (file offset `offset`, for messages). Each
// patch mesh is decoded within `budget` (DecodeBaseMesh), all of them within
// its max_triangles.
StatusOr<std::vector<FramePatch>> DecodeFramePatches(std::string_view payload, uint64_t offset,
                                                     const PatchedSegmentShape& shape, PatchCoding coding,
                                                     const DecodeBudget& budget = {});

// ---------------------------------------------------------------------------
// The encoder's search.
// ---------------------------------------------------------------------------

struct PatchOptions {
  // Absolute. A decoded triangle goes unless every point of it is proven
  // within this of the input's surface; an input triangle comes in unless
  // every point of it is proven within this of the decoded triangles kept
  // (proven_distance.h).
  // The patched frame is then within max(distance, quantisation) of the
  // input in both directions.
  double distance = 0;
  // Absolute: the largest distance of a patch vertex, decoded, from its
  // input vertex (half the diagonal of Draco's quantisation cell at most).
  double quantisation = 0;
  // UV bits, keep_uvs, keep_colors, encoding speed: the base mesh's.
  BaseMeshOptions base_mesh;
  // Where the caller has it: ProveTrianglesWithin of the decoded frame's
  // triangles against the input's surface at `distance` (the search's first
  // step, not done again).
  const ProvenTriangles* decoded_proof = nullptr;
  // And ProveTrianglesWithin of the input's triangles against the whole
  // decoded frame at `distance`, with record_leant (ProveFrameDistance's
  // `input`): an input triangle whose proof leant only
  // on decoded triangles kept (StillProvenOn) is not proven again against
  // the kept ones.
  const ProvenTriangles* input_proof = nullptr;
};

struct BuiltPatch {
  FramePatch patch;
  // Whether the patched frame is proven within max(distance, quantisation)
  // of the input in both directions: so where the added triangles, as
  // Draco decodes them, match the input's one to one within the
  // quantisation (MatchedVertexBound). Where not (Draco dropped a sliver or
  // merged vertices), the caller must measure the patched frame.
  bool proven = false;
  // The largest distance the proofs measured on the patched frame: the kept
  // decoded triangles', the input triangles' not added, and the added
  // vertices' match (absolute).
  double largest_measured = 0;
};

// The patch of `decoded` (a corrected frame, CorrectedMesh()'s faces)
// against its `input` frame (materials mapped to the sequence's) and the
// input's surface; none where nothing is beyond `options.distance` or no
// decoded triangle would be kept.
StatusOr<std::optional<BuiltPatch>> BuildFramePatch(const Frame& input, const SurfaceDistance& input_surface,
                                                    const Frame& decoded, uint32_t frame,
                                                    const PatchOptions& options);

// Bytes the patch would take in a PTCH payload, coded alone: what the
// encoder weighs against a restart. Its share of PTCA is smaller where it
// removes more than a few triangles (the removed ones cost about a third).
size_t FramePatchBytes(const FramePatch& patch);

}  // namespace amrg

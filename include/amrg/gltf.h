// Export: the decoded sequence as one skinned, animated binary glTF 2.0
// (docs/GLTF.md).
//
// amrg's default reconstruction (kSkin) already is linear blend skinning with
// at most four influences per vertex, x' = Σ_j w_j (R_j(t) (x − p_j(0)) +
// p_j(t)), so the export is exact up to float32 rounding:
//  - one joint per node that moves a vertex, with world transform
//    translate(p_j(t)) · R_j(t) and inverse bind matrix translate(−p_j(0));
//    joints form a tree that follows the graph outward from the lowest-μ
//    node, under one root joint per segment (identity; it carries the
//    vertices no node moves, and the segment's visibility);
//  - one animation: a translation and a rotation key per joint per frame at
//    the sequence's fps (LINEAR), local to the parent joint;
//  - glTF vertices 0..V−1 are the decoded frames' vertices in their order;
//    copies made at UV seams (glTF has one UV per vertex) follow;
//  - per-frame corrections: morph targets (bind-space displacements, a
//    reduced basis within GltfOptions::morph_max_error_pct) with one weight
//    key per frame;
//  - several segments: one mesh + skin per segment, all in the one
//    animation; a segment's root joint is scaled to 0 (STEP keys) outside
//    its frames, which collapses its mesh to a point.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

#include "amrg/container.h"
#include "amrg/status.h"

namespace amrg {

struct GltfOptions {
  double fallback_fps = 30.0;  // used when the sequence's fps is unknown (0)
  // glTF images are PNG or JPEG. A stored texture in another format is
  // turned into JPEG bytes by this function (amrg-encode passes OpenImageIO's,
  // TranscodeTextureBytesToJpeg); when it is empty, such a texture is refused
  // (Unsupported). The exporter itself does not link OpenImageIO: loading it
  // costs a process about 0.4 s and 125 MB of RSS.
  std::function<StatusOr<std::string>(const EncodedTexture&)> texture_to_jpeg;
  // Per-frame corrections (CORR) become morph targets (gltf_morph.h): as
  // many as make every vertex of every frame within morph_max_error_pct of
  // the segment's base bounding-box diagonal from the corrected decode, at
  // most max_morph_targets per segment. 0 targets: the pose layer only.
  double morph_max_error_pct = 0.02;
  size_t max_morph_targets = 128;
};

struct GltfReport {
  size_t segments = 0, joints = 0, vertices = 0, triangles = 0, keyframes = 0;
  size_t seam_copies = 0;      // glTF vertices added at UV seams
  size_t static_vertices = 0;  // base vertices no node moves (bound to the segment root)
  double fps = 0;
  bool fps_assumed = false;        // the sequence stores none: fallback_fps was used
  bool texture_transcoded = false; // the stored texture was not PNG/JPEG
  // Segments with corrections, the morph targets that carry them, and the
  // largest distance of a glTF vertex (skinned and morphed, exact
  // arithmetic) from the corrected decode over their frames, % of the
  // segment's base bounding-box diagonal. Capped: segments where
  // max_morph_targets was reached before the tolerance.
  size_t corrected_segments = 0, morph_targets = 0, morph_capped_segments = 0;
  double morph_max_error_pct = 0;
  // Of that: vertex-frames between joints whose rotations nearly cancel,
  // where no bind-pose displacement reaches the decode, and the largest
  // distance left there (% of the diagonal).
  size_t morph_blend_limited = 0;
  double morph_blend_error_pct = 0;
  // Frames with a local patch (PTCH), exported without it (a glTF mesh keeps
  // its triangles in every frame), and the largest Hausdorff distance
  // (sampled, both directions) between such a frame as decoded and as
  // exported (before skinning's float rounding), % of the decoded frame's
  // diagonal.
  size_t patched_frames = 0;
  double patch_error_pct = 0;
  size_t bytes = 0;
};

// The .glb bytes of `sequence`, whose segments must be bound (BindSegments).
StatusOr<std::string> ExportGltf(const EncodedSequence& sequence, const GltfOptions& options = {},
                                 GltfReport* report = nullptr);

// Convenience for a .amrg file's bytes: ReadContainer + BindSegments +
// ExportGltf, i.e. exactly what a decoder of those bytes sees.
StatusOr<std::string> ExportGltfFromContainer(std::string_view amrg_bytes, const GltfOptions& options = {},
                                              GltfReport* report = nullptr);

}  // namespace amrg

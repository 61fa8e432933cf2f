// Stage 6d: local patches of remeshed frames. See include/amrg/frame_patch.h.
#include "amrg/frame_patch.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "amrg/materials.h"
#include "amrg/metrics.h"
#include "amrg/proven_distance.h"
#include "bitstream.h"
#include "entropy.h"

namespace amrg {

using internal::ByteReader;
using internal::ByteWriter;

const FramePatch* FindFramePatch(const EncodedSegment& segment, uint32_t frame) {
  const auto it = std::lower_bound(segment.patches.begin(), segment.patches.end(), frame,
                                   [](const FramePatch& p, uint32_t f) { return p.frame < f; });
  return it != segment.patches.end() && it->frame == frame ? &*it : nullptr;
}

Status ApplyFramePatch(const FramePatch& patch, Frame& frame) {
  const Frame& add = patch.mesh.mesh;
  const size_t F = frame.triangles.size();
  if (!patch.removed.empty() && patch.removed.back() >= F)
    return InvalidData("patch of frame " + std::to_string(patch.frame) + ": removes triangle " +
                       std::to_string(patch.removed.back()) + " of " + std::to_string(F));
  if (!add.triangles.empty() && (add.has_uvs() != frame.has_uvs() || add.has_colors() != frame.has_colors()))
    return InvalidData("patch of frame " + std::to_string(patch.frame) +
                       ": its mesh's UVs or colours are not the frame's");
  // Triangles kept, in order, with their corner UVs and materials.
  const bool materials = !frame.triangle_materials.empty() || !add.triangle_materials.empty();
  size_t kept = 0;
  for (size_t f = 0, r = 0; f < F; ++f) {
    if (r < patch.removed.size() && patch.removed[r] == f) {
      ++r;
      continue;
    }
    frame.triangles[kept] = frame.triangles[f];
    if (frame.has_uvs()) frame.uv_triangles[kept] = frame.uv_triangles[f];
    if (!frame.triangle_materials.empty()) frame.triangle_materials[kept] = frame.triangle_materials[f];
    ++kept;
  }
  frame.triangles.resize(kept);
  if (frame.has_uvs()) frame.uv_triangles.resize(kept);
  if (materials) frame.triangle_materials.resize(kept, 0);
  // Vertices no kept triangle uses are dropped (they would stand alone in
  // the output, where the decoded surface was removed).
  std::vector<uint32_t> index(frame.positions.size(), kInvalidIndex);
  for (const Triangle& t : frame.triangles)
    for (uint32_t v : t) index[v] = 0;
  uint32_t next = 0;
  for (size_t v = 0; v < index.size(); ++v) {
    if (index[v] == kInvalidIndex) continue;
    index[v] = next;
    frame.positions[next] = frame.positions[v];
    if (frame.has_colors()) frame.colors[next] = frame.colors[v];
    ++next;
  }
  frame.positions.resize(next);
  if (frame.has_colors()) frame.colors.resize(next);
  for (Triangle& t : frame.triangles)
    for (uint32_t& v : t) v = index[v];
  // The patch's mesh after them.
  const uint32_t vertex_base = next, uv_base = static_cast<uint32_t>(frame.uvs.size());
  frame.positions.insert(frame.positions.end(), add.positions.begin(), add.positions.end());
  if (frame.has_colors()) frame.colors.insert(frame.colors.end(), add.colors.begin(), add.colors.end());
  for (const Triangle& t : add.triangles) frame.triangles.push_back({t[0] + vertex_base, t[1] + vertex_base, t[2] + vertex_base});
  if (frame.has_uvs()) {
    frame.uvs.insert(frame.uvs.end(), add.uvs.begin(), add.uvs.end());
    for (const Triangle& t : add.uv_triangles) frame.uv_triangles.push_back({t[0] + uv_base, t[1] + uv_base, t[2] + uv_base});
  }
  if (materials) {
    if (add.triangle_materials.empty())
      frame.triangle_materials.resize(frame.triangles.size(), 0);
    else
      frame.triangle_materials.insert(frame.triangle_materials.end(), add.triangle_materials.begin(),
                                      add.triangle_materials.end());
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------
// PTCH and PTCA payloads
// ---------------------------------------------------------------------------

namespace {

using internal::BitModel;
using internal::RangeDecoder;
using internal::RangeEncoder;

// PTCA's removed sets (docs/FORMAT.md §PTCA): one bit per corrected-mesh
// triangle and patch. A patch removes a few connected regions, much like
// the previous patch's (the same hand, the same fold), so each base
// triangle first says whether any of its children goes, in the context of
// that bit in the previous patch and of its edge neighbours' bits (those
// already coded in this patch, and all of the previous patch's); then, where
// one does, each child says whether it goes. On samba_tvm at E 0.5 the
// removed triangles took 9.5 KB as PTCH's gaps, 2.8 KB so.
class RemovedSetCoder {
 public:
  RemovedSetCoder(const std::vector<Triangle>& base, uint32_t levels)
      : groups_(base.size()), children_(size_t{1} << (2 * levels)) {
    // Edge neighbours: the other triangles with the same two corners.
    std::vector<std::pair<uint64_t, uint32_t>> edges;
    edges.reserve(3 * base.size());
    for (uint32_t f = 0; f < base.size(); ++f)
      for (int c = 0; c < 3; ++c) {
        const uint32_t a = base[f][c], b = base[f][(c + 1) % 3];
        if (a != b) edges.emplace_back((uint64_t{std::min(a, b)} << 32) | std::max(a, b), f);
      }
    std::sort(edges.begin(), edges.end());
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    for (size_t i = 0; i < edges.size();) {
      size_t j = i;
      while (j < edges.size() && edges[j].first == edges[i].first) ++j;
      for (size_t x = i; x < j; ++x)
        for (size_t y = i; y < j; ++y)
          if (edges[x].second != edges[y].second) pairs.emplace_back(edges[x].second, edges[y].second);
      i = j;
    }
    std::sort(pairs.begin(), pairs.end());
    offsets_.assign(groups_ + 1, 0);
    for (const auto& [f, g] : pairs) ++offsets_[f + 1];
    for (size_t f = 0; f < groups_; ++f) offsets_[f + 1] += offsets_[f];
    neighbours_.reserve(pairs.size());
    for (const auto& pair : pairs) neighbours_.push_back(pair.second);
    previous_bits_.assign(groups_ * children_, 0);
    previous_groups_.assign(groups_, 0);
    groups_now_.assign(groups_, 0);
  }

  // Codes one patch's bits, one per corrected triangle (1: removed), in
  // order: `code(model, bit)` encodes `bit` and returns it, or decodes and
  // returns what it read; `bits` holds the patch's (encoder) or zeros
  // (decoder) and ends with the patch's.
  template <class Code>
  void Patch(std::vector<uint8_t>& bits, Code&& code) {
    for (size_t j = 0; j < groups_; ++j) {
      int coded = 0, before = 0;
      for (uint32_t k = offsets_[j]; k < offsets_[j + 1]; ++k) {
        const uint32_t n = neighbours_[k];
        coded += n < j && groups_now_[n];
        before += previous_groups_[n];
      }
      uint8_t* child = &bits[j * children_];
      int any = 0;
      for (size_t c = 0; c < children_; ++c) any |= child[c];
      any = code(&group_[previous_groups_[j]][std::min(coded, 2)][std::min(before, 2)], any);
      groups_now_[j] = static_cast<uint8_t>(any);
      if (!any || children_ == 1) {
        child[0] = static_cast<uint8_t>(any);
        continue;
      }
      const uint8_t* was = &previous_bits_[j * children_];
      int seen = 0;
      for (size_t c = 0; c < children_; ++c) {
        if (c + 1 == children_ && !seen) {
          child[c] = 1;  // some child goes, and none before it did
          break;
        }
        child[c] = static_cast<uint8_t>(code(&child_[was[c]][c & 3][c > 0 ? child[c - 1] : 0][seen], child[c]));
        seen |= child[c];
      }
    }
    previous_bits_ = bits;
    previous_groups_.swap(groups_now_);
  }

 private:
  size_t groups_, children_;
  std::vector<uint32_t> offsets_, neighbours_;
  std::vector<uint8_t> previous_bits_, previous_groups_, groups_now_;
  // group_[before][coded neighbours][neighbours before], child_[before][position][previous child][one before]
  BitModel group_[2][3][3];
  BitModel child_[2][4][2][2];
};

// PTCH's removed triangles: their count, then each as its gap from the one
// after the previous (ascending, checked by the caller).
void PutRemovedGaps(ByteWriter& w, const std::vector<uint32_t>& removed) {
  w.PutVarint(removed.size());
  uint64_t next = 0;
  for (uint32_t f : removed) {
    w.PutVarint(f - next);
    next = uint64_t{f} + 1;
  }
}

void PutPatchMesh(ByteWriter& w, const FramePatch& p) {
  w.PutString(p.mesh.bytes);
  w.PutString(p.mesh.face_materials);
}

}  // namespace

uint64_t PatchedSegmentShape::corrected_triangles() const {
  return base_triangles == nullptr ? 0 : uint64_t{base_triangles->size()} << (2 * subdivision_levels);
}

PatchedSegmentShape ShapeOfPatchedSegment(const EncodedSegment& segment, uint32_t material_count) {
  const Frame& base = segment.base_mesh.mesh;
  PatchedSegmentShape shape;
  shape.frame_count = segment.frame_count;
  shape.base_triangles = &base.triangles;
  shape.subdivision_levels = segment.subdivision_levels;
  shape.uvs = base.has_uvs();
  shape.colors = base.has_colors();
  shape.material_count = material_count;
  return shape;
}

StatusOr<std::string> EncodeFramePatches(const std::vector<FramePatch>& patches, const PatchedSegmentShape& shape,
                                         PatchCoding coding, std::vector<size_t>* patch_bytes) {
  if (shape.base_triangles == nullptr) return InvalidArgument("patches: no corrected mesh to code them against");
  const uint64_t F = shape.corrected_triangles();
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(patches.size());
  std::vector<size_t> own(patches.size());
  uint64_t next_frame = 0;
  for (size_t i = 0; i < patches.size(); ++i) {
    const FramePatch& p = patches[i];
    if (p.frame < next_frame) return InvalidArgument("patches: frames not ascending");
    if (p.mesh.bytes.empty() && p.removed.empty())
      return InvalidArgument("patch of frame " + std::to_string(p.frame) + " neither removes nor adds");
    const size_t at = out.size();
    w.PutVarint(p.frame - next_frame);
    next_frame = uint64_t{p.frame} + 1;
    uint64_t next = 0;
    for (uint32_t f : p.removed) {
      if (f < next || f >= F)
        return InvalidArgument("patch of frame " + std::to_string(p.frame) +
                               ": removed triangles not ascending within the corrected mesh's " + std::to_string(F));
      next = uint64_t{f} + 1;
    }
    if (coding == PatchCoding::kGaps) PutRemovedGaps(w, p.removed);
    PutPatchMesh(w, p);
    own[i] = out.size() - at;
  }
  if (coding == PatchCoding::kContexts) {
    // Each patch's share of the stream: the bits its decisions cost.
    RemovedSetCoder coder(*shape.base_triangles, shape.subdivision_levels);
    RangeEncoder enc;
    std::vector<double> bits_of(patches.size(), 0.0);
    std::vector<uint8_t> bits(F);
    for (size_t i = 0; i < patches.size(); ++i) {
      std::fill(bits.begin(), bits.end(), 0);
      for (uint32_t f : patches[i].removed) bits[f] = 1;
      coder.Patch(bits, [&](BitModel* model, int bit) {
        const double zero = model->p / 4096.0;
        bits_of[i] -= std::log2(bit ? 1.0 - zero : zero);
        enc.EncodeBit(model, bit);
        return bit;
      });
    }
    const std::string stream = enc.Finish();
    w.PutString(stream);
    double total = 0;
    for (double b : bits_of) total += b;
    for (size_t i = 0; i < patches.size(); ++i)
      own[i] += static_cast<size_t>(std::lround(total > 0 ? stream.size() * bits_of[i] / total : 0.0));
  }
  if (patch_bytes != nullptr) *patch_bytes = std::move(own);
  return out;
}

StatusOr<EncodedPatches> EncodeSmallerFramePatches(const std::vector<FramePatch>& patches,
                                                   const PatchedSegmentShape& shape) {
  EncodedPatches gaps, contexts;
  gaps.coding = PatchCoding::kGaps;
  AMRG_ASSIGN_OR_RETURN(gaps.payload, EncodeFramePatches(patches, shape, gaps.coding, &gaps.patch_bytes));
  AMRG_ASSIGN_OR_RETURN(contexts.payload, EncodeFramePatches(patches, shape, contexts.coding, &contexts.patch_bytes));
  return contexts.payload.size() <= gaps.payload.size() ? contexts : gaps;
}

StatusOr<std::vector<FramePatch>> DecodeFramePatches(std::string_view payload, uint64_t offset,
                                                     const PatchedSegmentShape& shape, PatchCoding coding,
                                                     const DecodeBudget& budget) {
  if (shape.base_triangles == nullptr) return InvalidArgument("patches: no corrected mesh to decode them against");
  ByteReader r(payload, offset);
  const uint64_t F = shape.corrected_triangles();
  const uint32_t frame_count = shape.frame_count, material_count = shape.material_count;
  uint32_t count = 0;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(frame_count, "patch count", &count));
  if (count == 0) return r.Invalid("a patches chunk of no patches");
  std::vector<FramePatch> patches(count);
  uint64_t next_frame = 0;
  uint64_t decoded_triangles = 0;
  for (FramePatch& p : patches) {
    uint64_t gap = 0;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(frame_count, "patch frame", &gap));
    if (next_frame + gap >= frame_count) return r.Invalid("a patch past the segment's last frame");
    p.frame = static_cast<uint32_t>(next_frame + gap);
    next_frame = uint64_t{p.frame} + 1;
    if (coding == PatchCoding::kGaps) {
      uint32_t removed = 0;
      AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(static_cast<uint32_t>(std::min<uint64_t>(F, ContainerLimits::kMaxTriangles)),
                                             "removed triangle count", &removed));
      // Each index takes at least one byte: no allocation beyond the payload.
      if (removed > r.remaining()) return r.Truncated("removed triangles", removed);
      p.removed.resize(removed);
      uint64_t next = 0;
      for (uint32_t& f : p.removed) {
        AMRG_RETURN_IF_ERROR(r.ReadVarintMax(F, "removed triangle", &gap));
        if (next + gap >= F) return r.Invalid("a removed triangle past the corrected mesh's " + std::to_string(F));
        f = static_cast<uint32_t>(next + gap);
        next = uint64_t{f} + 1;
      }
    }
    std::string_view mesh, materials;
    uint64_t length = 0;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(r.remaining(), "patch mesh length", &length));
    AMRG_RETURN_IF_ERROR(r.ReadBytes(length, &mesh));
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(r.remaining(), "patch materials length", &length));
    AMRG_RETURN_IF_ERROR(r.ReadBytes(length, &materials));
    if (mesh.empty() && !materials.empty()) return r.Invalid("patch materials without a patch mesh");
    if (!mesh.empty()) {
      auto decoded = DecodeBaseMesh(mesh, budget);
      if (!decoded.ok())
        return Status(decoded.status().code(), "patch of frame " + std::to_string(p.frame) + ": " +
                                                   decoded.status().message());
      p.mesh.bytes.assign(mesh);
      p.mesh.mesh = std::move(decoded).value();
      const Frame& add = p.mesh.mesh;
      if (add.has_uvs() != shape.uvs || add.has_colors() != shape.colors)
        return r.Invalid("patch of frame " + std::to_string(p.frame) + ": its mesh's UVs or colours are not the segment's");
      decoded_triangles += add.triangles.size();
      if (decoded_triangles > budget.max_triangles)
        return ResourceExhausted("patches of " + std::to_string(decoded_triangles) +
                                 " triangles exceed the decode budget's max_triangles");
      if (!materials.empty()) {
        if (material_count < 2) return r.Invalid("patch materials in a sequence without materials");
        auto ids = DecodeFaceMaterials(materials, add.triangles.size(), material_count);
        if (!ids.ok())
          return Status(ids.status().code(), "patch of frame " + std::to_string(p.frame) + ": " + ids.status().message());
        p.mesh.face_materials.assign(materials);
        p.mesh.mesh.triangle_materials = std::move(ids).value();
      }
    }
  }
  if (coding == PatchCoding::kContexts) {
    uint64_t length = 0;
    std::string_view stream;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(r.remaining(), "removed triangles' stream length", &length));
    AMRG_RETURN_IF_ERROR(r.ReadBytes(length, &stream));
    // Every base triangle of every patch is a decision: bounded by the
    // stream's length before any work.
    AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(uint64_t{count} * shape.base_triangles->size(), stream.size(),
                                                    "patches' removed triangles"));
    RemovedSetCoder coder(*shape.base_triangles, shape.subdivision_levels);
    RangeDecoder dec(stream);
    std::vector<uint8_t> bits(F);
    for (FramePatch& p : patches) {
      std::fill(bits.begin(), bits.end(), 0);
      coder.Patch(bits, [&](BitModel* model, int) { return dec.DecodeBit(model); });
      if (dec.overrun()) return r.Invalid("the removed triangles' stream ends early");
      for (size_t f = 0; f < F; ++f)
        if (bits[f]) p.removed.push_back(static_cast<uint32_t>(f));
    }
    AMRG_RETURN_IF_ERROR(dec.Finish("patches' removed triangles"));
  }
  for (const FramePatch& p : patches)
    if (p.mesh.bytes.empty() && p.removed.empty()) return r.Invalid("a patch that neither removes nor adds");
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s)");
  return patches;
}

size_t FramePatchBytes(const FramePatch& p) {
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(p.frame);
  PutRemovedGaps(w, p.removed);
  PutPatchMesh(w, p);
  return out.size();
}

// ---------------------------------------------------------------------------
// The encoder's search
// ---------------------------------------------------------------------------

StatusOr<std::optional<BuiltPatch>> BuildFramePatch(const Frame& input, const SurfaceDistance& input_surface,
                                                    const Frame& decoded, uint32_t frame,
                                                    const PatchOptions& options) {
  if (!(options.distance > 0) || !(options.quantisation > 0))
    return InvalidArgument("patch: distance and quantisation must be > 0");
  // Decoded triangles not proven within the distance of the input go; input
  // triangles not proven within it of the decoded triangles kept come in.
  // The patched frame is then within max(distance, quantisation) of the
  // input in both directions (the added triangles' points are within the
  // quantisation of the input's).
  BuiltPatch built;
  FramePatch& patch = built.patch;
  patch.frame = frame;
  ProvenTriangles own_proof;
  if (options.decoded_proof == nullptr)
    own_proof = ProveTrianglesWithin(decoded.positions, decoded.triangles, input_surface, options.distance);
  const ProvenTriangles& removal = options.decoded_proof != nullptr ? *options.decoded_proof : own_proof;
  if (removal.beyond.size() != decoded.triangles.size())
    return InvalidArgument("patch: the decoded proof is not of the decoded frame's triangles");
  std::vector<Triangle> kept;
  kept.reserve(decoded.triangles.size());
  for (size_t f = 0; f < decoded.triangles.size(); ++f) {
    if (removal.beyond[f]) {
      patch.removed.push_back(static_cast<uint32_t>(f));
    } else {
      kept.push_back(decoded.triangles[f]);
      built.largest_measured = std::max(built.largest_measured, removal.largest[f]);
    }
  }
  auto kept_surface = SurfaceDistance::Build(decoded.positions, kept);
  if (!kept_surface.ok()) return std::optional<BuiltPatch>();  // nothing of the decoded frame would stay
  // Only the input triangles whose proof against the whole decoded frame
  // leant on a triangle removed (or that it did not prove) are proven again.
  std::vector<uint8_t> again;
  const ProvenTriangles* earlier = options.input_proof;
  if (earlier != nullptr && earlier->beyond.size() == input.triangles.size()) {
    again.assign(input.triangles.size(), 1);
    for (size_t f = 0; f < input.triangles.size(); ++f)
      again[f] = !StillProvenOn(*earlier, input.triangles, f, removal.beyond);
  } else {
    earlier = nullptr;
  }
  ProofOptions subset;
  if (earlier != nullptr) subset.only = &again;
  ProvenTriangles addition = ProveTrianglesWithin(input.positions, input.triangles, *kept_surface, options.distance, subset);
  if (earlier != nullptr)
    for (size_t f = 0; f < input.triangles.size(); ++f)
      if (!again[f]) addition.largest[f] = earlier->largest[f];
  std::vector<uint32_t> added;
  for (size_t f = 0; f < input.triangles.size(); ++f) {
    if (addition.beyond[f])
      added.push_back(static_cast<uint32_t>(f));
    else
      built.largest_measured = std::max(built.largest_measured, addition.largest[f]);
  }
  if (added.empty() && patch.removed.empty()) return std::optional<BuiltPatch>();
  built.proven = true;
  if (!added.empty()) {
    // The added triangles as a mesh of their own: their vertices, corner UVs,
    // colours and materials, in the input's order.
    Frame sub;
    sub.materials = input.materials;
    std::vector<uint32_t> vertex(input.positions.size(), kInvalidIndex), uv(input.uvs.size(), kInvalidIndex);
    for (uint32_t f : added) {
      Triangle t;
      for (int c = 0; c < 3; ++c) {
        uint32_t& to = vertex[input.triangles[f][c]];
        if (to == kInvalidIndex) {
          to = static_cast<uint32_t>(sub.positions.size());
          sub.positions.push_back(input.positions[input.triangles[f][c]]);
          if (input.has_colors()) sub.colors.push_back(input.colors[input.triangles[f][c]]);
        }
        t[c] = to;
      }
      sub.triangles.push_back(t);
      if (input.has_uvs()) {
        Triangle u;
        for (int c = 0; c < 3; ++c) {
          uint32_t& to = uv[input.uv_triangles[f][c]];
          if (to == kInvalidIndex) {
            to = static_cast<uint32_t>(sub.uvs.size());
            sub.uvs.push_back(input.uvs[input.uv_triangles[f][c]]);
          }
          u[c] = to;
        }
        sub.uv_triangles.push_back(u);
      }
      if (!input.triangle_materials.empty()) sub.triangle_materials.push_back(input.triangle_materials[f]);
    }
    // The fewest position bits whose cell's half diagonal is within the
    // quantisation distance, over the patch's own box.
    Vec3 lo = sub.positions[0], hi = lo;
    for (const Vec3& p : sub.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    const double side = (hi - lo).maxCoeff();
    BaseMeshOptions quantisation = options.base_mesh;
    quantisation.exact_layout = false;
    quantisation.position_bits =
        side > 0 ? std::clamp(static_cast<int>(std::ceil(std::log2(side * std::sqrt(3.0) / (2.0 * options.quantisation) + 1.0))), 1, 30)
                 : 1;
    auto encoded = EncodeBaseMeshCanonical(sub, quantisation);
    if (!encoded.ok()) return std::optional<BuiltPatch>();  // Draco kept none of them (slivers): no patch
    patch.mesh = std::move(encoded).value();
    AMRG_RETURN_IF_ERROR(AttachFaceMaterials(sub, /*exact_layout=*/false, static_cast<uint32_t>(sub.materials.size()),
                                             &patch.mesh));
    // The decoded frame's attributes: a patch without them cannot be applied.
    if (patch.mesh.mesh.has_uvs() != decoded.has_uvs() || patch.mesh.mesh.has_colors() != decoded.has_colors())
      return std::optional<BuiltPatch>();
    // The added triangles as decoded, each within the quantisation of its
    // input triangle (point for point), or the caller measures.
    const std::optional<double> moved = MatchedVertexBound(sub, patch.mesh.mesh, 2 * options.quantisation);
    built.proven = moved.has_value() && *moved <= options.quantisation;
    if (moved) built.largest_measured = std::max(built.largest_measured, *moved);
  }
  return std::optional<BuiltPatch>(std::move(built));
}

}  // namespace amrg

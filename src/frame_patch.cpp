// Stage 6d: local patches of remeshed frames. See include/amrg/frame_patch.h.
#include "amrg/frame_patch.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "amrg/materials.h"
#include "bitstream.h"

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
// PTCH payload
// ---------------------------------------------------------------------------

StatusOr<std::string> EncodeFramePatches(const std::vector<FramePatch>& patches) {
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(patches.size());
  uint64_t next_frame = 0;
  for (const FramePatch& p : patches) {
    if (p.frame < next_frame) return InvalidArgument("patches: frames not ascending");
    if (p.mesh.bytes.empty() && p.removed.empty())
      return InvalidArgument("patch of frame " + std::to_string(p.frame) + " neither removes nor adds");
    w.PutVarint(p.frame - next_frame);
    next_frame = uint64_t{p.frame} + 1;
    w.PutVarint(p.removed.size());
    uint64_t next = 0;
    for (uint32_t f : p.removed) {
      if (f < next) return InvalidArgument("patch of frame " + std::to_string(p.frame) + ": removed triangles not ascending");
      w.PutVarint(f - next);
      next = uint64_t{f} + 1;
    }
    w.PutString(p.mesh.bytes);
    w.PutString(p.mesh.face_materials);
  }
  return out;
}

StatusOr<std::vector<FramePatch>> DecodeFramePatches(std::string_view payload, uint64_t offset,
                                                     const PatchedSegmentShape& shape, const DecodeBudget& budget) {
  ByteReader r(payload, offset);
  const uint64_t F = shape.corrected_triangles;
  const uint32_t frame_count = shape.frame_count, material_count = shape.material_count;
  uint32_t count = 0;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(frame_count, "patch count", &count));
  if (count == 0) return r.Invalid("a PTCH chunk of no patches");
  std::vector<FramePatch> patches(count);
  uint64_t next_frame = 0;
  uint64_t decoded_triangles = 0;
  for (FramePatch& p : patches) {
    uint64_t gap = 0;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(frame_count, "patch frame", &gap));
    if (next_frame + gap >= frame_count) return r.Invalid("a patch past the segment's last frame");
    p.frame = static_cast<uint32_t>(next_frame + gap);
    next_frame = uint64_t{p.frame} + 1;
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
    std::string_view mesh, materials;
    uint64_t length = 0;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(r.remaining(), "patch mesh length", &length));
    AMRG_RETURN_IF_ERROR(r.ReadBytes(length, &mesh));
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(r.remaining(), "patch materials length", &length));
    AMRG_RETURN_IF_ERROR(r.ReadBytes(length, &materials));
    if (mesh.empty() && removed == 0) return r.Invalid("a patch that neither removes nor adds");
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
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s)");
  return patches;
}

size_t FramePatchBytes(const FramePatch& p) {
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(p.frame);
  w.PutVarint(p.removed.size());
  uint64_t next = 0;
  for (uint32_t f : p.removed) {
    w.PutVarint(f - next);
    next = uint64_t{f} + 1;
  }
  w.PutVarint(p.mesh.bytes.size());
  w.PutVarint(p.mesh.face_materials.size());
  return out.size() + p.mesh.bytes.size() + p.mesh.face_materials.size();
}

// ---------------------------------------------------------------------------
// The encoder's search
// ---------------------------------------------------------------------------

namespace {

// How deep WithinDistance splits a triangle: 4^6 pieces, edges 1/64 of it.
constexpr int kMaxSplitDepth = 6;

// Whether every point of triangle (a, b, c), whose corners are da, db, dc
// from `surface`, is within `limit` of it. The distance to a surface is
// 1-Lipschitz, and every point of a triangle is within its longest edge /
// √3 of a corner (the circumradius of an acute triangle, at most that; half
// the longest edge otherwise), so the largest corner distance plus that
// bounds the triangle; so does the largest corner distance to any one
// surface triangle (below). Where neither is within the limit, the
// triangle is split at its edge midpoints, down to kMaxSplitDepth levels;
// a piece still unproven there counts as beyond. So "within" is a proof
// (up to the rounding of the closest points), not a sample.
bool WithinDistance(const SurfaceDistance& surface, const Vec3& a, const Vec3& b, const Vec3& c,
                    const SurfaceDistance::Closest& ca, const SurfaceDistance::Closest& cb,
                    const SurfaceDistance::Closest& cc, double limit, int depth = 0) {
  const double corner = std::sqrt(std::max({ca.squared_distance, cb.squared_distance, cc.squared_distance}));
  if (corner > limit) return false;
  const double edge = std::sqrt(std::max({(a - b).squaredNorm(), (b - c).squaredNorm(), (c - a).squaredNorm()}));
  if (corner + edge / std::sqrt(3.0) <= limit) return true;
  // The distance to one surface triangle is convex, so over (a, b, c) it is
  // largest at a corner; the surface is at least that near. Tried on the
  // corners' own closest triangles: where the triangle lies along one of
  // them, no split is needed.
  const double squared_limit = limit * limit;
  for (const uint32_t f : {ca.triangle, cb.triangle, cc.triangle}) {
    if (surface.SquaredDistanceToTriangle(a, f) <= squared_limit &&
        surface.SquaredDistanceToTriangle(b, f) <= squared_limit &&
        surface.SquaredDistanceToTriangle(c, f) <= squared_limit)
      return true;
  }
  if (depth == kMaxSplitDepth) return false;
  // The midpoints' closest points, searched from a corner's (they are near).
  const Vec3 ab = 0.5 * (a + b), bc = 0.5 * (b + c), cx = 0.5 * (c + a);
  const SurfaceDistance::Closest cab = surface.Query(ab, ca), cbc = surface.Query(bc, cb), ccx = surface.Query(cx, cc);
  return WithinDistance(surface, a, ab, cx, ca, cab, ccx, limit, depth + 1) &&
         WithinDistance(surface, ab, b, bc, cab, cb, cbc, limit, depth + 1) &&
         WithinDistance(surface, cx, bc, c, ccx, cbc, cc, limit, depth + 1) &&
         WithinDistance(surface, ab, bc, cx, cab, cbc, ccx, limit, depth + 1);
}

// Per triangle of (positions, triangles): whether some point of it may be
// farther than `limit` from `surface` (not WithinDistance). Parallel;
// deterministic.
std::vector<uint8_t> TrianglesBeyond(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                                     const SurfaceDistance& surface, double limit) {
  std::vector<SurfaceDistance::Closest> closest(positions.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, positions.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v != r.end(); ++v) closest[v] = surface.Query(positions[v]);
  });
  std::vector<uint8_t> beyond(triangles.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangles.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t f = r.begin(); f != r.end(); ++f) {
      const Triangle& t = triangles[f];
      beyond[f] = !WithinDistance(surface, positions[t[0]], positions[t[1]], positions[t[2]], closest[t[0]],
                                  closest[t[1]], closest[t[2]], limit);
    }
  });
  return beyond;
}

}  // namespace

StatusOr<std::optional<FramePatch>> BuildFramePatch(const Frame& input, const SurfaceDistance& input_surface,
                                                    const Frame& decoded, uint32_t frame,
                                                    const PatchOptions& options) {
  if (!(options.distance > 0) || !(options.quantisation > 0))
    return InvalidArgument("patch: distance and quantisation must be > 0");
  // Decoded triangles not proven within the distance of the input go; input
  // triangles not proven within it of the decoded triangles kept come in.
  // The patched frame is then within max(distance, quantisation) of the
  // input in both directions (the added triangles' points are within the
  // quantisation of the input's), whatever the sampled measure finds.
  FramePatch patch;
  patch.frame = frame;
  const std::vector<uint8_t> remove = TrianglesBeyond(decoded.positions, decoded.triangles, input_surface,
                                                      options.distance);
  std::vector<Triangle> kept;
  kept.reserve(decoded.triangles.size());
  for (size_t f = 0; f < decoded.triangles.size(); ++f) {
    if (remove[f])
      patch.removed.push_back(static_cast<uint32_t>(f));
    else
      kept.push_back(decoded.triangles[f]);
  }
  auto kept_surface = SurfaceDistance::Build(decoded.positions, kept);
  if (!kept_surface.ok()) return std::optional<FramePatch>();  // nothing of the decoded frame would stay
  const std::vector<uint8_t> add = TrianglesBeyond(input.positions, input.triangles, *kept_surface, options.distance);
  std::vector<uint32_t> added;
  for (size_t f = 0; f < input.triangles.size(); ++f)
    if (add[f]) added.push_back(static_cast<uint32_t>(f));
  if (added.empty() && patch.removed.empty()) return std::optional<FramePatch>();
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
    if (!encoded.ok()) return std::optional<FramePatch>();  // Draco kept none of them (slivers): no patch
    patch.mesh = std::move(encoded).value();
    AMRG_RETURN_IF_ERROR(AttachFaceMaterials(sub, /*exact_layout=*/false, static_cast<uint32_t>(sub.materials.size()),
                                             &patch.mesh));
    // The decoded frame's attributes: a patch without them cannot be applied.
    if (patch.mesh.mesh.has_uvs() != decoded.has_uvs() || patch.mesh.mesh.has_colors() != decoded.has_colors())
      return std::optional<FramePatch>();
  }
  return std::optional<FramePatch>(std::move(patch));
}

}  // namespace amrg

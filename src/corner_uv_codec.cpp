// Corner UVs of an exact-layout base mesh: the CUVS chunk payload
// (docs/FORMAT.md §CUVS). A vertex mostly keeps one UV (seams are the
// exception), so a corner's UV index is coded against its vertex: "the UV this
// vertex had last", "the next UV never used yet", or an explicit index.
// Values are quantised over their bounding box and coded as differences in
// index order (exporters number UVs as they walk the faces).
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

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

// Adaptive models of the corner stream.
struct CornerModels {
  BitModel same_as_vertex[2];  // [vertex seen before]
  BitModel next_new;
  IntModel explicit_index;
  IntModel du, dv;
};

// Vertices the triangles index (the base mesh's vertex count, or fewer when
// its last vertices are unreferenced).
uint32_t IndexedVertexCount(const std::vector<Triangle>& triangles) {
  uint32_t n = 0;
  for (const Triangle& t : triangles) n = std::max({n, t[0] + 1, t[1] + 1, t[2] + 1});
  return n;
}

}  // namespace

StatusOr<std::string> EncodeCornerUvs(const std::vector<Vec2>& uvs, const std::vector<Triangle>& uv_triangles,
                                      const std::vector<Triangle>& triangles, int uv_bits) {
  if (uv_bits < 1 || uv_bits > 30) return InvalidArgument("corner UVs: uv_bits must be in 1..30");
  if (uvs.empty() || uv_triangles.size() != triangles.size() || triangles.empty())
    return InvalidArgument("corner UVs: " + std::to_string(uv_triangles.size()) + " UV triangles for " +
                           std::to_string(triangles.size()) + " triangles, " + std::to_string(uvs.size()) + " UVs");
  if (uvs.size() > ContainerLimits::kMaxUvs || triangles.size() > ContainerLimits::kMaxTriangles)
    return InvalidArgument("corner UVs: counts exceed the limits");
  Vec2 lo(std::numeric_limits<double>::max(), std::numeric_limits<double>::max()), hi = -lo;
  for (size_t i = 0; i < uvs.size(); ++i) {
    if (!std::isfinite(uvs[i].x()) || !std::isfinite(uvs[i].y()) || std::fabs(uvs[i].x()) > 1e30 ||
        std::fabs(uvs[i].y()) > 1e30)
      return InvalidArgument("corner UVs: UV " + std::to_string(i) + " is not finite");
    lo = lo.cwiseMin(uvs[i]);
    hi = hi.cwiseMax(uvs[i]);
  }
  const double range = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  const double step = range > 0 ? range / static_cast<double>((uint64_t{1} << uv_bits) - 1) : 1.0;

  std::string out;
  ByteWriter w(&out);
  w.PutU8(static_cast<uint8_t>(uv_bits));
  w.PutVarint(uvs.size());
  w.PutVarint(triangles.size());
  w.PutF64(lo.x());
  w.PutF64(lo.y());
  w.PutF64(step);
  RangeEncoder enc;
  CornerModels m;
  int64_t pu = 0, pv = 0;
  for (const Vec2& uv : uvs) {
    const int64_t qu = std::llround((uv.x() - lo.x()) / step), qv = std::llround((uv.y() - lo.y()) / step);
    EncodeSigned(&enc, &m.du, qu - pu);
    EncodeSigned(&enc, &m.dv, qv - pv);
    pu = qu, pv = qv;
  }
  std::vector<uint32_t> last(IndexedVertexCount(triangles), kInvalidIndex);
  uint32_t next_new = 0;
  for (size_t f = 0; f < triangles.size(); ++f)
    for (int c = 0; c < 3; ++c) {
      const uint32_t v = triangles[f][c], t = uv_triangles[f][c];
      if (t >= uvs.size()) return InvalidArgument("corner UVs: triangle " + std::to_string(f) + " names UV " + std::to_string(t));
      const bool seen = last[v] != kInvalidIndex;
      const bool same = seen && last[v] == t;
      enc.EncodeBit(&m.same_as_vertex[seen], same);
      if (!same) {
        const bool is_next = t == next_new;
        enc.EncodeBit(&m.next_new, is_next);
        if (!is_next) EncodeUnsigned(&enc, &m.explicit_index, t);
      }
      last[v] = t;
      if (t >= next_new) next_new = t + 1;
    }
  out += enc.Finish();
  return out;
}

Status DecodeCornerUvs(std::string_view bytes, const std::vector<Triangle>& triangles, std::vector<Vec2>* uvs,
                       std::vector<Triangle>* uv_triangles) {
  ByteReader r(bytes);
  uint8_t uv_bits = 0;
  uint32_t uv_count = 0, triangle_count = 0;
  AMRG_RETURN_IF_ERROR(r.ReadU8(&uv_bits));
  if (uv_bits < 1 || uv_bits > 30) return InvalidData("corner UVs: uv_bits out of 1..30");
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxUvs, "UV count", &uv_count));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxTriangles, "triangle count", &triangle_count));
  if (uv_count == 0) return InvalidData("corner UVs: no UV");
  if (triangle_count != triangles.size())
    return InvalidData("corner UVs: " + std::to_string(triangle_count) + " triangles for a base mesh of " +
                       std::to_string(triangles.size()));
  double u0 = 0, v0 = 0, step = 0;
  AMRG_RETURN_IF_ERROR(r.ReadF64(&u0));
  AMRG_RETURN_IF_ERROR(r.ReadF64(&v0));
  AMRG_RETURN_IF_ERROR(r.ReadF64(&step));
  if (!std::isfinite(u0) || !std::isfinite(v0) || std::fabs(u0) > 1e30 || std::fabs(v0) > 1e30)
    return InvalidData("corner UVs: origin is not finite");
  if (!std::isfinite(step) || step <= 0 || step > 1e30) return InvalidData("corner UVs: step is not finite and > 0");
  const std::string_view stream = r.rest();
  AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(uint64_t{uv_count} + 3ull * triangle_count, stream.size(), "corner UVs"));
  RangeDecoder dec(stream);
  CornerModels m;
  std::vector<Vec2> values(uv_count);
  // |q| ≤ 2^31 per component: beyond it, doubles would lose the integers.
  constexpr int64_t kMaxQ = int64_t{1} << 31;
  int64_t qu = 0, qv = 0;
  for (uint32_t i = 0; i < uv_count; ++i) {
    qu += DecodeSigned(&dec, &m.du);
    qv += DecodeSigned(&dec, &m.dv);
    if (qu < -kMaxQ || qu > kMaxQ || qv < -kMaxQ || qv > kMaxQ)
      return InvalidData("corner UVs: UV " + std::to_string(i) + " out of range");
    values[i] = Vec2(u0 + static_cast<double>(qu) * step, v0 + static_cast<double>(qv) * step);
    if (!std::isfinite(values[i].x()) || !std::isfinite(values[i].y()))
      return InvalidData("corner UVs: UV " + std::to_string(i) + " is not finite");
    if (dec.overrun()) return InvalidData("corner UVs: the stream ends early");
  }
  std::vector<uint32_t> last(IndexedVertexCount(triangles), kInvalidIndex);
  std::vector<Triangle> corners(triangle_count);
  uint32_t next_new = 0;
  for (uint32_t f = 0; f < triangle_count; ++f) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t v = triangles[f][c];
      const bool seen = last[v] != kInvalidIndex;
      uint64_t t = 0;
      if (dec.DecodeBit(&m.same_as_vertex[seen])) {
        if (!seen) return InvalidData("corner UVs: triangle " + std::to_string(f) + " repeats the UV of an unseen vertex");
        t = last[v];
      } else if (dec.DecodeBit(&m.next_new)) {
        t = next_new;
      } else {
        t = DecodeUnsigned(&dec, &m.explicit_index);
      }
      if (t >= uv_count)
        return InvalidData("corner UVs: triangle " + std::to_string(f) + " names UV " + std::to_string(t) + " of " +
                           std::to_string(uv_count));
      corners[f][c] = static_cast<uint32_t>(t);
      last[v] = static_cast<uint32_t>(t);
      if (t >= next_new) next_new = static_cast<uint32_t>(t) + 1;
    }
    if (dec.overrun()) return InvalidData("corner UVs: the stream ends early");
  }
  AMRG_RETURN_IF_ERROR(dec.Finish("corner UVs"));
  *uvs = std::move(values);
  *uv_triangles = std::move(corners);
  return Status::Ok();
}

}  // namespace amrg

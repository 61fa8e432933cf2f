// Proven surface distances: see amrg/proven_distance.h.
#include "amrg/proven_distance.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace amrg {
namespace {

// How deep a triangle is split: 4^6 pieces, edges 1/64 of it.
constexpr int kMaxSplitDepth = 6;

// A corner's distance as the proof knows it: `closest` is the point of the
// surface nearest to it where `exact`, else some surface point within the
// target its query stopped at (an upper bound of the distance, enough for
// the test it serves).
struct Corner {
  SurfaceDistance::Closest closest;
  bool exact = true;
};

// Whether every point of triangle (a, b, c), whose corners are ca, cb, cc,
// is within `limit` of `surface` (the header says why this is a proof);
// `largest` gets the largest exact distance measured on the way (corners
// and split points).
bool WithinDistance(const SurfaceDistance& surface, const Vec3& a, const Vec3& b, const Vec3& c, const Corner& ca,
                    const Corner& cb, const Corner& cc, double limit, double* largest, std::vector<uint32_t>* leant,
                    int depth = 0) {
  for (const Corner* k : {&ca, &cb, &cc})
    if (k->exact) *largest = std::max(*largest, std::sqrt(k->closest.squared_distance));
  const double corner = std::sqrt(std::max(
      {ca.closest.squared_distance, cb.closest.squared_distance, cc.closest.squared_distance}));
  if (corner > limit) return false;
  // Every point of a triangle is within this of a corner.
  const double cover = CornerCoverRadius(a, b, c);
  if (corner + cover <= limit) return true;
  // The distance to one surface triangle is convex, so over (a, b, c) it is
  // largest at a corner; the surface is at least that near. Tried on the
  // corners' own closest triangles: where the triangle lies along one of
  // them, no split is needed.
  const double squared_limit = limit * limit;
  for (const uint32_t f : {ca.closest.triangle, cb.closest.triangle, cc.closest.triangle}) {
    if (surface.SquaredDistanceToTriangle(a, f) <= squared_limit &&
        surface.SquaredDistanceToTriangle(b, f) <= squared_limit &&
        surface.SquaredDistanceToTriangle(c, f) <= squared_limit)
      return true;
  }
  if (depth == kMaxSplitDepth) return false;
  // The midpoints, searched from a corner's closest point (they are near).
  // Every child is this triangle halved (the four are similar to it), so
  // its cover radius is half this one, and a child whose corners are all
  // within `target` passes the Lipschitz test: a midpoint's search
  // stops at the first surface point within it (the test's outcome is the
  // one its exact distance would give), and finds the closest point only
  // where the midpoint is farther.
  const double target = limit - 0.5 * cover;
  const double squared_target = target > 0 ? target * target : -1.0;
  auto midpoint = [&](const Vec3& p, const Corner& near) {
    Corner m;
    m.closest = surface.QueryBeyond(p, near.closest, squared_target);
    m.exact = !(m.closest.squared_distance <= squared_target);
    return m;
  };
  const Vec3 ab = 0.5 * (a + b), bc = 0.5 * (b + c), cx = 0.5 * (c + a);
  const Corner cab = midpoint(ab, ca), cbc = midpoint(bc, cb), ccx = midpoint(cx, cc);
  // The surface triangles the pieces' tests lean on, beyond the corners'.
  if (leant != nullptr)
    for (const Corner* k : {&cab, &cbc, &ccx}) leant->push_back(k->closest.triangle);
  return WithinDistance(surface, a, ab, cx, ca, cab, ccx, limit, largest, leant, depth + 1) &&
         WithinDistance(surface, ab, b, bc, cab, cb, cbc, limit, largest, leant, depth + 1) &&
         WithinDistance(surface, cx, bc, c, ccx, cbc, cc, limit, largest, leant, depth + 1) &&
         WithinDistance(surface, ab, bc, cx, cab, cbc, ccx, limit, largest, leant, depth + 1);
}

}  // namespace

double CornerCoverRadius(const Vec3& a, const Vec3& b, const Vec3& c) {
  constexpr double kRoundUp = 1.0 + 1e-12;
  const double ab = (a - b).squaredNorm(), bc = (b - c).squaredNorm(), ca = (c - a).squaredNorm();
  const double longest = std::max({ab, bc, ca});
  const double half = 0.5 * std::sqrt(longest) * kRoundUp;
  const double uniform = std::sqrt(longest / 3.0) * kRoundUp;  // the equilateral triangle's
  if (2.0 * longest >= ab + bc + ca) {
    // Not acute: with (p, q) the longest edge and r the corner opposite, the
    // farthest points are where the perpendicular bisectors of rp and rq
    // meet pq, |rp|² / (2 d) from p, d the projection of rp on pq (the same
    // from q), both at most half of pq.
    const Vec3 *p = &a, *q = &b, *r = &c;
    if (longest == bc) p = &b, q = &c, r = &a;
    else if (longest == ca) p = &c, q = &a, r = &b;
    const double length = std::sqrt(longest);
    if (!(length > 0)) return 0.0;
    const Vec3 along = (*q - *p) / length;
    const double from_p = (*r - *p).dot(along), from_q = length - from_p;
    if (!(from_p > 0) || !(from_q > 0)) return half;
    const double farthest =
        std::max((*r - *p).squaredNorm() / (2.0 * from_p), (*r - *q).squaredNorm() / (2.0 * from_q)) * kRoundUp;
    return std::min(farthest, half);
  }
  const double twice_area_squared = (b - a).cross(c - a).squaredNorm();
  if (!(twice_area_squared > 0)) return uniform;
  // Acute: the circumcentre, R = |ab| |bc| |ca| / (4 area) from all three.
  const double circumradius = 0.5 * std::sqrt(ab * bc * ca / twice_area_squared) * kRoundUp;
  return std::clamp(circumradius, half, uniform);
}

bool StillProvenOn(const ProvenTriangles& proof, const std::vector<Triangle>& triangles, size_t f,
                   const std::vector<uint8_t>& removed) {
  if (f >= triangles.size() || f >= proof.beyond.size() || f + 1 >= proof.split_offsets.size() || proof.beyond[f])
    return false;
  auto kept = [&](uint32_t near) { return near < removed.size() && !removed[near]; };
  for (const uint32_t v : triangles[f])
    if (v >= proof.corner_triangle.size() || !kept(proof.corner_triangle[v])) return false;
  for (uint32_t i = proof.split_offsets[f]; i < proof.split_offsets[f + 1]; ++i)
    if (!kept(proof.split_triangles[i])) return false;
  return true;
}

size_t ProvenTriangles::beyond_count() const {
  return static_cast<size_t>(std::count(beyond.begin(), beyond.end(), uint8_t{1}));
}

ProvenTriangles ProveTrianglesWithin(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                                     const SurfaceDistance& surface, double limit, const ProofOptions& proof_options) {
  const std::vector<uint8_t>* only = proof_options.only;
  const bool record = proof_options.record_leant;
  auto proven = [&](size_t f) { return only == nullptr || (f < only->size() && (*only)[f]); };
  std::vector<uint8_t> used(positions.size(), 0);
  for (size_t f = 0; f < triangles.size(); ++f)
    if (proven(f))
      for (const uint32_t v : triangles[f]) used[v] = 1;
  std::vector<Corner> closest(positions.size());  // exact
  tbb::parallel_for(tbb::blocked_range<size_t>(0, positions.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v != r.end(); ++v)
      if (used[v]) closest[v].closest = surface.Query(positions[v]);
  });
  ProvenTriangles proof;
  proof.beyond.assign(triangles.size(), 0);
  std::vector<std::vector<uint32_t>> leant(record ? triangles.size() : 0);
  std::vector<double>& largest = proof.largest;
  largest.assign(triangles.size(), 0.0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, triangles.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t f = r.begin(); f != r.end(); ++f) {
      if (!proven(f)) continue;
      const Triangle& t = triangles[f];
      proof.beyond[f] = !WithinDistance(surface, positions[t[0]], positions[t[1]], positions[t[2]], closest[t[0]],
                                        closest[t[1]], closest[t[2]], limit, &largest[f], record ? &leant[f] : nullptr);
    }
  });
  if (record) {
    proof.split_offsets.assign(triangles.size() + 1, 0);
    for (size_t f = 0; f < triangles.size(); ++f) {
      proof.split_offsets[f + 1] = proof.split_offsets[f] + static_cast<uint32_t>(leant[f].size());
      proof.split_triangles.insert(proof.split_triangles.end(), leant[f].begin(), leant[f].end());
    }
    proof.corner_triangle.assign(positions.size(), kInvalidIndex);
    for (size_t v = 0; v < positions.size(); ++v)
      if (used[v]) proof.corner_triangle[v] = closest[v].closest.triangle;
  }
  // Serial sums, so that the result does not depend on the threads.
  for (const double d : largest) proof.largest_measured = std::max(proof.largest_measured, d);
  double sum = 0;
  size_t count = 0;
  for (size_t v = 0; v < positions.size(); ++v)
    if (used[v]) sum += closest[v].closest.squared_distance, ++count;
  proof.vertex_rms = count > 0 ? std::sqrt(sum / static_cast<double>(count)) : 0.0;
  return proof;
}

StatusOr<ProvenFrameDistance> ProveFrameDistance(const Frame& input, const SurfaceDistance& input_surface,
                                                 const Frame& decoded, double limit) {
  AMRG_ASSIGN_OR_RETURN(SurfaceDistance decoded_surface, SurfaceDistance::Build(decoded.positions, decoded.triangles));
  ProvenFrameDistance d;
  d.decoded = ProveTrianglesWithin(decoded.positions, decoded.triangles, input_surface, limit);
  ProofOptions recorded;
  recorded.record_leant = true;
  d.input = ProveTrianglesWithin(input.positions, input.triangles, decoded_surface, limit, recorded);
  d.within = d.decoded.beyond_count() == 0 && d.input.beyond_count() == 0;
  d.largest_measured = std::max(d.decoded.largest_measured, d.input.largest_measured);
  d.vertex_rms = std::max(d.decoded.vertex_rms, d.input.vertex_rms);
  return d;
}

}  // namespace amrg

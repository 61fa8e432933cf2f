// Stage 6c: corrections of a remeshed segment. See include/amrg/surface_corrections.h.
#include "amrg/surface_corrections.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>

#include "amrg/container.h"
#include "amrg/corrections.h"
#include "amrg/reconstruct.h"

namespace amrg {

namespace {
// Below this cosine between the line and the surface's normal, a Newton
// step along the line is too long to trust.
constexpr double kGrazingCosine = 0.3;
}  // namespace

namespace {

// Where a vertex's normal line comes closest to the surface: the offset
// along it, and the surface point closest to posed + offset · normal.
struct LineLanding {
  double offset = 0;
  SurfaceDistance::Closest closest;
};

// Per vertex, the best of the Newton iterates (NormalOffsetsToSurface);
// non-finite vertices or normals keep offset 0 and an unset closest point.
std::vector<LineLanding> LandAlongNormals(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                          const SurfaceDistance& surface, const SurfaceFitOptions& options) {
  std::vector<LineLanding> landing(posed.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, posed.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      const Vec3& p = posed[v];
      const Vec3& n = normals[v];
      if (!p.allFinite() || !n.allFinite()) continue;
      // Each query starts from the one before it: the next point is close by.
      SurfaceDistance::Closest c = surface.Query(p);
      LineLanding best{0.0, c};
      double s = 0;
      for (int step = 0; step < options.newton_steps && best.closest.squared_distance > 0; ++step) {
        const Vec3 x = p + s * n;
        if (step > 0) {
          c = surface.Query(x, c);
          if (c.squared_distance < best.closest.squared_distance && std::fabs(s) <= options.max_offset)
            best = {s, c};
        }
        // Newton on the distance along the line: the surface's normal at the
        // closest point is u = (x - c)/|x - c|, so the line meets it after
        // |x - c| / (n·u) more. Near grazing (|n·u| small) that step is
        // unreliable: the projection of x - c on n instead.
        const Vec3 to_surface = c.point - x;
        const double along = to_surface.dot(n);
        const double d2 = to_surface.squaredNorm();
        s += std::fabs(along) >= kGrazingCosine * std::sqrt(d2) ? d2 / along : along;
      }
      if (std::fabs(s) <= options.max_offset && best.closest.squared_distance > 0) {
        const SurfaceDistance::Closest last = surface.Query(p + s * n, c);
        if (last.squared_distance < best.closest.squared_distance) best = {s, last};
      }
      landing[v] = best;
    }
  });
  return landing;
}

// A welded group decodes at the mean of its vertices' corrected positions
// (WeldCopies), and the copies share one goal. Each vertex after the first
// aims where the mean of the group so far comes to the goal: vertex i of n
// targets (i + 1)·goal − (the vertices before it, as they will round). The
// mean is then off the goal by the last vertex's rounding over n, not by
// each one's, which at a crease lies along the other copies' normals. With
// plain rounding (slack ½ step) a value is its target's nearest integer,
// so the vertices before are known before the frame is quantised.
void CompensateWeldedCopies(const CorrectionFrames& frames, const std::vector<RigidTransform>& transforms,
                            const CorrectionSteps& steps, const std::vector<Vec3>& posed,
                            const std::vector<Vec3>& goal, std::vector<std::array<double, 3>>& target) {
  const double step[3] = {steps.tangent, steps.tangent, steps.normal};
  for (const std::vector<uint32_t>& group : frames.coincident) {
    const Vec3& shared = goal[group[0]];
    if (!shared.allFinite()) continue;
    Vec3 sum = Vec3::Zero();
    for (size_t i = 0; i < group.size(); ++i) {
      const uint32_t v = group[i];
      const Mat3 frame = LocalFrame(frames, transforms, v);
      if (i > 0) {
        const Vec3 local = frame.transpose() * (static_cast<double>(i + 1) * shared - sum - posed[v]);
        target[v] = {local.x() / step[0], local.y() / step[1], local.z() / step[2]};
      }
      Vec3 rounded;
      for (int c = 0; c < 3; ++c) rounded[c] = std::round(target[v][c]) * step[c];
      if (!rounded.allFinite()) break;
      sum += posed[v] + frame * rounded;
    }
  }
}

}  // namespace

std::vector<double> NormalOffsetsToSurface(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                           const SurfaceDistance& surface, const SurfaceFitOptions& options) {
  const std::vector<LineLanding> landing = LandAlongNormals(posed, normals, surface, options);
  std::vector<double> offset(landing.size());
  for (size_t v = 0; v < landing.size(); ++v) offset[v] = landing[v].offset;
  return offset;
}

CoincidentVertices FindCoincidentVertices(const Frame& base, const CorrectionFrames& frames) {
  const size_t V = base.positions.size();
  CoincidentVertices c;
  c.representative.resize(V);
  for (size_t v = 0; v < V; ++v) c.representative[v] = static_cast<uint32_t>(v);
  c.rest_normal.assign(V, Vec3::Zero());
  if (frames.coincident.empty()) return c;
  const std::vector<Vec3> sums = AreaWeightedNormalSums(base);
  for (const std::vector<uint32_t>& group : frames.coincident) {
    // The shared normal: the area-weighted face normals of every copy.
    const uint32_t r = group[0];
    Vec3 sum = Vec3::Zero();
    for (uint32_t v : group) c.representative[v] = r, sum += sums[v];
    const double len = sum.norm();
    c.rest_normal[r] = len > 0 && std::isfinite(len) ? Vec3(sum / len) : Vec3::UnitZ();
    c.shared.insert(c.shared.end(), group.begin(), group.end());
  }
  std::sort(c.shared.begin(), c.shared.end());
  return c;
}

StatusOr<SurfaceGoals> FitGoalsToSurface(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                         const CoincidentVertices& coincident, const SurfaceDistance& surface,
                                         const SurfaceFitOptions& options) {
  const size_t V = posed.size();
  if (normals.size() != V || coincident.representative.size() != V)
    return Internal("surface goals: " + std::to_string(V) + " posed vertices, " + std::to_string(normals.size()) +
                    " normals, " + std::to_string(coincident.representative.size()) + " representatives");
  SurfaceGoals g;
  g.goal = posed;
  g.off_normal.assign(V, 0);
  const std::vector<LineLanding> landing = LandAlongNormals(posed, normals, surface, options);
  const double max2 = options.max_offset * options.max_offset;
  const double off2 = options.off_normal_distance * options.off_normal_distance;
  std::vector<uint8_t> closest(V, 0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, V, 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      if (coincident.representative[v] != v || !posed[v].allFinite() || !normals[v].allFinite()) continue;
      g.goal[v] = posed[v] + landing[v].offset * normals[v];
      if (!(off2 > 0) || landing[v].closest.squared_distance <= off2) continue;
      const SurfaceDistance::Closest c = surface.Query(posed[v], landing[v].closest);
      if ((c.point - posed[v]).squaredNorm() > max2) continue;
      g.goal[v] = c.point;
      closest[v] = 1;
    }
  });
  for (size_t v = 0; v < V; ++v) g.closest_moves += closest[v], g.off_normal[v] = closest[v];
  for (uint32_t v : coincident.shared) {
    // Every copy, the representative too: the shared normal is none's own.
    g.goal[v] = g.goal[coincident.representative[v]];
    g.off_normal[v] = 1;
  }
  return g;
}

StatusOr<std::vector<Vec3>> AppendSurfaceCorrectionFrame(const EncodedSegment& segment,
                                                         const CorrectionFrames& frames,
                                                         const CoincidentVertices& coincident, uint32_t t,
                                                         const SurfaceDistance& input, const CorrectionSteps& steps,
                                                         double slack, const SurfaceFitOptions& fit,
                                                         VertexCorrections* corrections) {
  const Frame& base = segment.CorrectedMesh();
  const SkinBinding& binding = segment.CorrectedBinding();
  const size_t V = base.positions.size();
  if (binding.vertices.size() != V || frames.basis.size() != V || corrections->vertex_count != V ||
      coincident.representative.size() != V || corrections->frame_count != t ||
      t >= segment.tracks.frame_count)
    return Internal("surface corrections: frame " + std::to_string(t) + " does not fit the segment");
  // The decoder's pose layer (ReconstructCorrected: the same transforms for both).
  const std::vector<RigidTransform> transforms = NodeTransforms(segment.tracks, segment.graph, t);
  std::vector<Vec3> decoded;
  SkinPositions(base.positions, binding, transforms, decoded);
  std::vector<Vec3> normals(V);
  for (size_t v = 0; v < V; ++v) normals[v] = LocalFrame(frames, transforms, v).col(2);
  // Copies of one position (a crack or a split vertex of the input) search
  // along their shared normal from the representative, so that they land on
  // one point: each copy's own normal would take them apart (a tear).
  for (uint32_t v : coincident.shared) {
    if (coincident.representative[v] != v) continue;
    const uint32_t j = frames.node[v];
    normals[v] = j < transforms.size() ? Vec3(transforms[j].rotation * coincident.rest_normal[v])
                                       : coincident.rest_normal[v];
  }
  AMRG_ASSIGN_OR_RETURN(SurfaceGoals goals, FitGoalsToSurface(decoded, normals, coincident, input, fit));
  // Normal-line goals keep their exact normal form (zero tangents); the
  // others are expressed in the vertex's own local frame.
  std::vector<std::array<double, 3>> target(V);
  for (size_t v = 0; v < V; ++v) {
    if (!goals.off_normal[v]) {
      target[v] = {0.0, 0.0, normals[v].dot(goals.goal[v] - decoded[v]) / steps.normal};
      continue;
    }
    const Vec3 local = LocalFrame(frames, transforms, v).transpose() * (goals.goal[v] - decoded[v]);
    target[v] = {local.x() / steps.tangent, local.y() / steps.tangent, local.z() / steps.normal};
  }
  if (segment.welded_corrections) CompensateWeldedCopies(frames, transforms, steps, decoded, goals.goal, target);
  AMRG_RETURN_IF_ERROR(AppendQuantizedFrame(corrections, base.triangles, steps, target, slack));
  ApplyCorrections(&corrections->values[size_t{t} * V], frames, transforms, steps, decoded);
  if (segment.welded_corrections) WeldCopies(frames, decoded);
  return decoded;
}

}  // namespace amrg

// Stage 6c: corrections of a remeshed segment. See include/amrg/surface_corrections.h.
#include "amrg/surface_corrections.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>

#include "amrg/corrections.h"
#include "amrg/reconstruct.h"

namespace amrg {

std::vector<double> NormalOffsetsToSurface(const std::vector<Vec3>& posed, const std::vector<Vec3>& normals,
                                           const SurfaceDistance& surface, const SurfaceFitOptions& options) {
  std::vector<double> offset(posed.size(), 0.0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, posed.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t v = r.begin(); v < r.end(); ++v) {
      const Vec3& p = posed[v];
      const Vec3& n = normals[v];
      if (!p.allFinite() || !n.allFinite()) continue;
      // Each query starts from the one before it: the next point is close by.
      SurfaceDistance::Closest c = surface.Query(p);
      double best_offset = 0, best = c.squared_distance;
      double s = 0;
      for (int step = 0; step < options.newton_steps && best > 0; ++step) {
        const Vec3 x = p + s * n;
        if (step > 0) {
          c = surface.Query(x, c);
          if (c.squared_distance < best && std::fabs(s) <= options.max_offset) {
            best = c.squared_distance;
            best_offset = s;
          }
        }
        s += (c.point - x).dot(n);  // the signed distance along n, linearised at the closest point
      }
      const Vec3 x = p + s * n;
      if (std::fabs(s) <= options.max_offset && best > 0 && surface.Query(x, c).squared_distance < best)
        best_offset = s;
      offset[v] = best_offset;
    }
  });
  return offset;
}

StatusOr<std::vector<Vec3>> AppendSurfaceCorrectionFrame(const EncodedSegment& segment,
                                                         const CorrectionFrames& frames, uint32_t t,
                                                         const Frame& input, const CorrectionSteps& steps,
                                                         double slack, const SurfaceFitOptions& fit,
                                                         VertexCorrections* corrections) {
  const Frame& base = segment.base_mesh.mesh;
  const size_t V = base.positions.size();
  if (segment.binding.vertices.size() != V || frames.basis.size() != V || corrections->vertex_count != V ||
      corrections->frame_count != t || t >= segment.tracks.frame_count)
    return Internal("surface corrections: frame " + std::to_string(t) + " does not fit the segment");
  // The decoder's pose layer (ReconstructCorrected: the same transforms for both).
  const std::vector<RigidTransform> transforms = NodeTransforms(segment.tracks, segment.graph, t);
  std::vector<Vec3> decoded;
  SkinPositions(base.positions, segment.binding, transforms, decoded);
  std::vector<Vec3> normals(V);
  for (size_t v = 0; v < V; ++v) normals[v] = LocalFrame(frames, transforms, v).col(2);
  AMRG_ASSIGN_OR_RETURN(SurfaceDistance surface, SurfaceDistance::Build(input.positions, input.triangles));
  const std::vector<double> offset = NormalOffsetsToSurface(decoded, normals, surface, fit);
  std::vector<std::array<double, 3>> target(V);
  for (size_t v = 0; v < V; ++v) target[v] = {0.0, 0.0, offset[v] / steps.normal};
  AMRG_RETURN_IF_ERROR(AppendQuantizedFrame(corrections, base.triangles, steps, target, slack));
  ApplyCorrections(&corrections->values[size_t{t} * V], frames, transforms, steps, decoded);
  return decoded;
}

}  // namespace amrg

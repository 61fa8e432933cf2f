// The frame: one triangle mesh of the sequence, exactly as read from its file.
//
// Positions keep the file's vertex order (the order of its `v` lines / PLY
// vertices), so that vertex i of a consistent sequence is the same point of
// the body in every frame. Vertices the reader had to add (OpenMesh duplicates
// the vertices of non-manifold faces) are appended after the file's vertices
// and counted in ReadReport.
#pragma once

#include <string>
#include <vector>

#include "amrg/types.h"

namespace amrg {

struct Frame {
  std::vector<Vec3> positions;       // #V
  std::vector<Triangle> triangles;   // #F, indices into positions
  // Texture coordinates, per corner: uv_triangles[f][c] indexes uvs. Either
  // both empty (no UVs) or uv_triangles.size() == triangles.size().
  std::vector<Vec2> uvs;
  std::vector<Triangle> uv_triangles;
  std::vector<Rgb8> colors;          // per vertex, empty or #V
  // Texture image of the material (map_Kd), resolved to a path that opens
  // from the current directory; empty when the frame has none.
  std::string texture_path;
  std::string material_name;         // the material's name in the MTL, if any

  size_t vertex_count() const { return positions.size(); }
  size_t triangle_count() const { return triangles.size(); }
  bool has_uvs() const { return !uv_triangles.empty(); }
  bool has_colors() const { return !colors.empty(); }
};

// Axis-aligned bounding box diagonal of the frame's finite positions.
double BoundingBoxDiagonal(const std::vector<Vec3>& positions);

}  // namespace amrg

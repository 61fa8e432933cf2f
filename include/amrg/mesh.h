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

// One material of an OBJ's MTL, as far as amrg carries it: its name and its
// diffuse texture (map_Kd). Other MTL statements are not carried (the reader
// names them in ReadReport::warnings).
struct Material {
  std::string name;
  std::string texture_path;  // resolved like Frame::texture_path; empty: no texture
  bool operator==(const Material& o) const { return name == o.name && texture_path == o.texture_path; }
};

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
  // Every material the faces use, in order of first use; texture_path and
  // material_name above are materials[0]'s. Empty when the frame names none.
  std::vector<Material> materials;
  // Per triangle: its index into `materials`. Empty when every triangle has
  // materials[0] (or there is none); else triangle_materials.size() ==
  // triangles.size().
  std::vector<uint32_t> triangle_materials;

  size_t vertex_count() const { return positions.size(); }
  size_t triangle_count() const { return triangles.size(); }
  bool has_uvs() const { return !uv_triangles.empty(); }
  bool has_colors() const { return !colors.empty(); }
  // Material index of triangle f (0 when the frame has one material or none).
  uint32_t triangle_material(size_t f) const { return triangle_materials.empty() ? 0 : triangle_materials[f]; }
};

// Axis-aligned bounding box diagonal of the frame's finite positions.
double BoundingBoxDiagonal(const std::vector<Vec3>& positions);

// Groups of ≥ 2 vertices with identical positions (coordinate-wise ==): each
// group sorted, groups ordered by their first vertex. The positions must be
// finite (NaN has no order to group by).
std::vector<std::vector<uint32_t>> CoincidentVertexGroups(const std::vector<Vec3>& positions);

}  // namespace amrg

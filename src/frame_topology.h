// Stage 1, topology of a parsed frame: which faces keep the file's vertices
// and which get copies of their own.
//
// The rule is OpenMesh's importer (IO::ImporterT<TriMesh>, what read_mesh
// uses): faces are added in file order, and a face the halfedge mesh cannot
// take (non-manifold edge or vertex, orientation conflict) gets three new
// vertices, copies of its corners, appended after the file's. A frame is then
// exactly what an OpenMesh-based reader builds.
//
// Building that halfedge mesh was half of a frame's read time, and almost
// every real frame needs no copy at all. So the importer runs only when the
// triangles are not an oriented manifold (IsOrientedManifold): on an oriented
// manifold, with or without boundary, it takes every face as it is, in any
// order (tests/frame_topology_test.cpp checks the two agree, and the reader
// fuzz targets check it on every input).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

// True when no triangle names a vertex twice, every directed edge belongs to
// one triangle, and the triangles around every vertex form one fan (a disc,
// or a half-disc at the boundary). Indices must be < vertex_count. Linear in
// the triangle count (a vertex of valence k costs k log k).
bool IsOrientedManifold(size_t vertex_count, const std::vector<Triangle>& triangles);

// OpenMesh's importer over the triangles in order. Each triangle it refuses
// is rewritten in place to three new vertices vertex_count + j, ...; the
// result lists the file vertex each new vertex copies (empty when none).
// `name` labels the (internal) errors of an importer that behaves otherwise.
StatusOr<std::vector<uint32_t>> SplitFacesThroughOpenMesh(size_t vertex_count, std::vector<Triangle>& triangles,
                                                          const std::string& name);

// IsOrientedManifold, else SplitFacesThroughOpenMesh: the same result as the
// latter, without its cost where nothing is split.
StatusOr<std::vector<uint32_t>> SplitNonManifoldFaces(size_t vertex_count, std::vector<Triangle>& triangles,
                                                      const std::string& name);

}  // namespace amrg

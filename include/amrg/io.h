// Stage 1: sequence input and frame output (OBJ, PLY; plain or gzipped).
#pragma once

#include <string>
#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

enum class MeshFormat { kObj, kPly };

// What the reader saw and had to repair while reading one file.
struct ReadReport {
  size_t file_vertices = 0;            // vertices as listed in the file
  size_t file_faces = 0;               // faces as listed in the file (before triangulation)
  size_t duplicated_vertices = 0;      // vertices OpenMesh added for non-manifold faces
  size_t nonmanifold_faces = 0;        // faces that needed such duplicates
  size_t polygons_triangulated = 0;    // faces with > 3 corners, fanned into triangles
  size_t dropped_faces = 0;            // faces the reader could not add (see io.cpp)
  size_t input_bytes = 0;              // size of the file on disk
};

// The frames of a sequence directory: files ending in .obj, .ply, .obj.gz or
// .ply.gz, in natural order ("f2" before "f10"). Fails if the directory does
// not exist, holds no mesh file, or mixes OBJ and PLY.
StatusOr<std::vector<std::string>> ListFrames(const std::string& directory);

// Reads one OBJ/PLY (optionally .gz) file. The frame keeps the file's vertex
// order; see mesh.h. Never modifies the file.
StatusOr<Frame> ReadFrame(const std::string& path, ReadReport* report = nullptr);

struct WriteOptions {
  MeshFormat format = MeshFormat::kObj;
  // OBJ: name of the MTL file to reference (written by the caller, once per
  // sequence); empty to write no mtllib/usemtl.
  std::string mtl_file_name;
  std::string material_name = "material0";
  bool binary_ply = true;
};

// Writes a frame to `path` atomically (temporary name, then rename).
Status WriteFrame(const Frame& frame, const std::string& path, const WriteOptions& options);

// Writes an MTL with one material whose map_Kd is `texture_file_name`.
Status WriteMtl(const std::string& path, const std::string& material_name,
                const std::string& texture_file_name);

// Reads a whole file, transparently gunzipping when it starts with the gzip magic.
StatusOr<std::string> ReadFileMaybeGzip(const std::string& path);

// Atomic file write: writes `bytes` to path.tmp.<pid>, then renames onto path.
Status WriteFileAtomic(const std::string& path, const std::string& bytes);

}  // namespace amrg

// Stage 1: sequence input and frame output (OBJ, PLY; plain or gzipped).
#pragma once

#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "amrg/mesh.h"
#include "amrg/status.h"

namespace amrg {

enum class MeshFormat { kObj, kPly };

// What the reader saw and had to repair while reading one file.
//
// Rules (each counted here, none is an error):
// - Polygons are fanned from their first corner: (c0, ci, ci+1).
// - A triangle (after fanning) that names one vertex twice has no area and
//   cannot enter a halfedge mesh: it is dropped (dropped_faces).
// - Every other triangle goes through OpenMesh's importer in file order. When
//   OpenMesh cannot add it (non-manifold edge or vertex, or an orientation
//   that conflicts with its neighbours) the importer gives it three new
//   vertices, copies of its corners; those copies are appended after the
//   file's vertices (duplicated_vertices) and the face is counted
//   (nonmanifold_faces). CleanFrame welds them back by position.
// - NaN/Inf coordinates are loaded as they are (CleanFrame drops their faces).
// Malformed files (bad numbers, indices out of range, truncated binary or
// gzip data, element counts that do not match the data, no faces at all) are
// InvalidData errors naming the file and, for text, the line.
struct ReadReport {
  MeshFormat format = MeshFormat::kObj;
  bool gzipped = false;
  size_t file_vertices = 0;            // vertices as listed in the file
  size_t file_faces = 0;               // faces as listed in the file (before triangulation)
  size_t duplicated_vertices = 0;      // vertices OpenMesh added for non-manifold faces
  size_t nonmanifold_faces = 0;        // faces that needed such duplicates
  size_t polygons_triangulated = 0;    // faces with > 3 corners, fanned into triangles
  size_t dropped_faces = 0;            // triangles naming a vertex twice (see the rules above)
  size_t input_bytes = 0;              // size of the file on disk
  // Things the reader ignored or worked around (missing MTL, MTL statements
  // not carried, faces without vt in a file with UVs, ...), one line each.
  std::vector<std::string> warnings;
};

// Format from a file name: .obj/.obj.gz -> kObj, .ply/.ply.gz -> kPly
// (case-insensitive); InvalidArgument otherwise.
StatusOr<MeshFormat> MeshFormatFromPath(const std::string& path);

// Natural order of file names: runs of digits compare as numbers ("f2" <
// "f10"), other characters case-insensitively; ties ("f02" vs "f2", "A" vs
// "a") are broken by byte order, so the order is total.
bool NaturalLess(const std::string& a, const std::string& b);

// The frames of a sequence directory: files ending in .obj, .ply, .obj.gz or
// .ply.gz (case-insensitive), in natural order ("f2" before "f10"), as paths
// directory/name. Other files and hidden files (".name") are ignored. Fails
// if the directory does not exist (NotFound), holds no mesh file or mixes OBJ
// and PLY (InvalidData).
StatusOr<std::vector<std::string>> ListFrames(const std::string& directory);

// Reads one OBJ/PLY (optionally .gz) file. The frame keeps the file's vertex
// order; see mesh.h. Never modifies the file. A file whose content starts
// with the PLY magic is read as PLY whatever its name. OBJ: v (optionally
// followed by r g b in 0..1), vt, f with v, v/vt, v//vn, v/vt/vn and negative
// indices; mtllib + usemtl give materials (each with its map_Kd, resolved
// against the OBJ's directory), triangle_materials, and material_name /
// texture_path (the first material's); MTL statements other than newmtl and
// map_Kd are named in report->warnings. PLY: ascii, binary little/big
// endian; vertex x y z (any scalar type), red green blue (uchar, or float in
// 0..1), face vertex_indices (any list type), optional face texcoord list;
// other elements and properties are skipped. Safe to call from several
// threads at once.
StatusOr<Frame> ReadFrame(const std::string& path, ReadReport* report = nullptr);

// Parses the bytes of a mesh file (gzipped or not) exactly as ReadFrame
// does. `name` stands for the file: its extension gives the format (unless
// the bytes are PLY), messages name it, and mtllib / TextureFile are looked
// up in its directory. For fuzzing and for frames that come from memory.
StatusOr<Frame> ParseFrame(const std::string& bytes, const std::string& name, ReadReport* report = nullptr);

struct WriteOptions {
  MeshFormat format = MeshFormat::kObj;
  // OBJ: name of the MTL file to reference (written by the caller, once per
  // sequence); empty to write no mtllib/usemtl.
  std::string mtl_file_name;
  std::string material_name = "material0";
  bool binary_ply = true;
};

// Writes a frame to `path` atomically (temporary name, then rename); a path
// ending in .gz is gzipped. OBJ: positions and UVs in shortest round-trip
// form (exact for doubles), colours as "v x y z r g b" in 0..1, faces as
// v/vt when the frame has UVs; with mtl_file_name and several materials
// (triangle_materials), a usemtl line (see WriteMtl) wherever the material
// changes, else one usemtl material_name. PLY: float32 positions, uchar colours, and a
// per-face "texcoord" list (MeshLab's convention) when the frame has UVs.
// InvalidArgument if the frame is inconsistent (index out of range, sizes).
Status WriteFrame(const Frame& frame, const std::string& path, const WriteOptions& options);

// Writes an MTL with one material whose map_Kd is `texture_file_name`
// (omitted when empty), atomically.
Status WriteMtl(const std::string& path, const std::string& material_name,
                const std::string& texture_file_name);
// Writes an MTL with one material per entry, in order, each under its name
// (material<i> when empty) with map_Kd = the file name of its texture_path
// (omitted when empty), atomically. The names WriteFrame's usemtl lines use.
Status WriteMtl(const std::string& path, const std::vector<Material>& materials);

// Reads a whole file, transparently gunzipping when it starts with the gzip
// magic. Decompressed data over `max_inflated_bytes` (a decoder's budget:
// DecodeBudget::max_memory_bytes) is kResourceExhausted; over 4 GiB it is
// refused as a gzip bomb whatever the budget.
StatusOr<std::string> ReadFileMaybeGzip(const std::string& path, uint64_t max_inflated_bytes = UINT64_MAX);

// Atomic file write: writes `bytes` to path.tmp.<pid>.<n>, then renames onto
// path; the temporary is removed on failure. SIGINT, SIGTERM and SIGHUP are
// held back meanwhile (delivered after the rename), so Ctrl-C leaves the
// whole file or none. Atomic against crashes of this process (no fsync: not
// against power loss).
Status WriteFileAtomic(const std::string& path, const std::string& bytes);
// The same with the bytes written by `write` into the temporary (a file too
// large to assemble in memory); its error is returned, the temporary removed.
Status WriteFileAtomicWith(const std::string& path, const std::function<Status(std::FILE* file)>& write);

}  // namespace amrg

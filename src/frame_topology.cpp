// Stage 1, topology of a parsed frame. See src/frame_topology.h.
#include "frame_topology.h"

// OpenMesh's VectorT default constructor leaves its data uninitialised by
// design; gcc 12 then flags the property containers' push_back(T()) when
// they are inlined here. Not our code, not a bug: silenced for this file.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

#include <OpenMesh/Core/IO/MeshIO.hh>  // must come first of the OpenMesh headers
#include <OpenMesh/Core/IO/importer/ImporterT.hh>
#include <OpenMesh/Core/Mesh/DefaultTriMesh.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <mutex>

namespace amrg {

bool IsOrientedManifold(size_t vertex_count, const std::vector<Triangle>& triangles) {
  // Corners grouped by vertex: for the corner of triangle (v, a, b) at v,
  // `out` = a (the edge v→a leaves v) and `in` = b (the edge b→v enters v).
  std::vector<uint32_t> start(vertex_count + 1, 0);
  for (const Triangle& t : triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) return false;
    for (uint32_t v : t) ++start[v + 1];
  }
  for (size_t v = 0; v < vertex_count; ++v) start[v + 1] += start[v];
  struct Corner { uint32_t out, in; };
  std::vector<Corner> corners(start[vertex_count]);
  {
    std::vector<uint32_t> cursor(start.begin(), start.end() - 1);
    for (const Triangle& t : triangles)
      for (int c = 0; c < 3; ++c) corners[cursor[t[c]]++] = {t[(c + 1) % 3], t[(c + 2) % 3]};
  }
  std::vector<uint8_t> reached;
  for (size_t v = 0; v < vertex_count; ++v) {
    Corner* const first = corners.data() + start[v];
    Corner* const last = corners.data() + start[v + 1];
    const size_t k = static_cast<size_t>(last - first);
    if (k < 2) continue;
    std::sort(first, last, [](const Corner& l, const Corner& r) { return l.out < r.out; });
    // A directed edge v→a in two triangles. (Checking every vertex's `out`
    // covers every directed edge, so the `in` of a vertex are distinct too.)
    for (Corner* c = first + 1; c < last; ++c)
      if (c->out == (c - 1)->out) return false;
    // Around v, the triangle after (v, a, b) is the one whose edge leaves v
    // towards b: successor(c) = the corner with out == c.in. That map is
    // injective, so the corners form paths and cycles; one fan means exactly
    // one of them: a single path (boundary vertex) or a single cycle.
    auto successor = [&](const Corner* c) -> const Corner* {
      const Corner* s = std::lower_bound(first, last, c->in, [](const Corner& x, uint32_t in) { return x.out < in; });
      return s != last && s->out == c->in ? s : nullptr;
    };
    reached.assign(k, 0);
    size_t path_ends = 0;
    for (const Corner* c = first; c < last; ++c) {
      const Corner* s = successor(c);
      if (s) reached[static_cast<size_t>(s - first)] = 1;
      else if (++path_ends > 1) return false;
    }
    // The walk starts where nothing leads in (a path's start), or anywhere on
    // a cycle, and must visit all k corners.
    size_t begin = 0;
    if (path_ends == 1) {
      while (begin < k && reached[begin]) ++begin;
      if (begin == k) return false;  // unreachable for an injective map; kept for safety
    }
    size_t visited = 0;
    const Corner* c = first + begin;
    do {
      ++visited;
      c = successor(c);
    } while (c && c != first + begin && visited <= k);
    if (visited != k) return false;
  }
  return true;
}

namespace {

// Serialises our use of OpenMesh's global streams.
std::mutex& OpenMeshMutex() {
  static std::mutex mu;
  return mu;
}

// Silences omerr() while alive, so OpenMesh's messages ("complex edge", ...)
// do not reach stderr; what they say is counted in ReadReport instead. Uses
// disable()/enable(): mostream::disconnect() does not free its target (a leak
// per call).
class OmerrSilencer {
 public:
  OmerrSilencer() : lock_(OpenMeshMutex()), was_enabled_(::omerr().is_enabled()) { ::omerr().disable(); }
  ~OmerrSilencer() {
    ::omerr().flush();
    if (was_enabled_) ::omerr().enable();
  }
  OmerrSilencer(const OmerrSilencer&) = delete;
  OmerrSilencer& operator=(const OmerrSilencer&) = delete;

 private:
  std::lock_guard<std::mutex> lock_;
  bool was_enabled_;
};

}  // namespace

StatusOr<std::vector<uint32_t>> SplitFacesThroughOpenMesh(size_t vertex_count, std::vector<Triangle>& triangles,
                                                          const std::string& name) {
  const size_t nt = triangles.size();
  std::vector<uint32_t> duplicate_of;  // source vertex of each appended copy
  OpenMesh::TriMesh mesh;
  mesh.request_vertex_status();
  mesh.request_face_status();
  mesh.reserve(static_cast<unsigned>(vertex_count), static_cast<unsigned>(nt * 3 / 2 + 3), static_cast<unsigned>(nt));
  OpenMesh::IO::ImporterT<OpenMesh::TriMesh> importer(mesh);
  OmerrSilencer silence;
  // Where the vertices are does not change what the importer accepts.
  for (size_t v = 0; v < vertex_count; ++v) importer.add_vertex(OpenMesh::Vec3d(0, 0, 0));
  OpenMesh::IO::BaseImporter::VHandles vh(3);
  for (size_t f = 0; f < nt; ++f) {
    Triangle& t = triangles[f];
    for (int c = 0; c < 3; ++c) vh[c] = OpenMesh::VertexHandle(static_cast<int>(t[c]));
    const size_t before = mesh.n_vertices();
    const OpenMesh::FaceHandle fh = importer.add_face(vh);
    if (!fh.is_valid()) return Internal(name + ": OpenMesh refused triangle " + std::to_string(f));
    if (mesh.n_vertices() == before) continue;
    // The importer appended one copy per corner, in corner order, and
    // marked them fixed_nonmanifold.
    if (mesh.n_vertices() != before + 3 || !mesh.status(OpenMesh::VertexHandle(int(before))).fixed_nonmanifold()) {
      return Internal(name + ": unexpected OpenMesh importer behaviour at triangle " + std::to_string(f));
    }
    for (int c = 0; c < 3; ++c) {
      duplicate_of.push_back(t[c]);
      t[c] = static_cast<uint32_t>(before + size_t(c));
    }
  }
  return duplicate_of;
}

StatusOr<std::vector<uint32_t>> SplitNonManifoldFaces(size_t vertex_count, std::vector<Triangle>& triangles,
                                                      const std::string& name) {
  if (IsOrientedManifold(vertex_count, triangles)) return std::vector<uint32_t>{};
  return SplitFacesThroughOpenMesh(vertex_count, triangles, name);
}

}  // namespace amrg

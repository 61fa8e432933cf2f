// Frame input and output: OBJ and PLY, plain or gzipped.
//
// How reading is split, and why:
//
//  1. Bytes: ReadFileMaybeGzip (zlib, in memory; truncated or corrupt gzip
//     data is an error).
//  2. Parsing: our own exact parsers for OBJ and PLY (below). We first fed
//     OpenMesh's readers (IO::read_mesh on an istream) and measured what they
//     give; they cannot give the frame correctly:
//       - OBJ: positions go through Vec3f (0.49353 comes back as
//         0.49353000521659851), vt indices are lost (texcoords are stored per
//         halfedge by value), a polygon's texcoords are written along the
//         first fanned triangle only, corners removed as duplicates leave the
//         texcoords misaligned, mtllib is opened relative to a path kept in
//         the reader singleton (stale or the working directory when reading
//         an istream), and the singleton's state makes concurrent reads
//         unsafe. It also parses with a stringstream per line (26 ms for the
//         20k-triangle samba frame, against a few ms here).
//       - PLY: a binary file whose header declares more vertices than it
//         holds reads back "successfully" with face bytes taken as vertices
//         and every face silently dropped; a truncated ascii file reads back
//         "successfully" with garbage faces. Neither gives a usable error.
//     So the parsers are ours: exact doubles, exact UV indices, errors with
//     file and line (or element and item).
//  3. Topology (src/frame_topology.h): faces an OpenMesh halfedge mesh
//     cannot take (non-manifold, orientation conflict) get duplicated
//     vertices, exactly as OpenMesh's importer gives them, counted in the
//     report. The importer runs only where the frame is not an oriented
//     manifold.
#include "amrg/io.h"

#include <pthread.h>
#include <unistd.h>
#include <zlib.h>

#include <csignal>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <sstream>

#include "frame_topology.h"

namespace amrg {

namespace fs = std::filesystem;

namespace {

// ---------------------------------------------------------------------------
// Small helpers

std::string FileName(const std::string& path) { return fs::path(path).filename().string(); }

bool EndsWithNoCase(const std::string& s, const char* suffix) {
  const size_t n = std::strlen(suffix);
  if (s.size() < n) return false;
  for (size_t i = 0; i < n; ++i) {
    char a = s[s.size() - n + i], b = suffix[i];
    if (a >= 'A' && a <= 'Z') a = char(a - 'A' + 'a');
    if (a != b) return false;
  }
  return true;
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// Parses a double at [p, end), accepting a leading '+', "nan" and "inf".
// Advances p past the number. False if there is no number at p.
bool ParseDouble(const char*& p, const char* end, double* out) {
  const char* q = p;
  if (q < end && *q == '+') ++q;
  auto [ptr, ec] = std::from_chars(q, end, *out);
  if (ec == std::errc::result_out_of_range) {
    // Overflow/underflow: keep the sign and magnitude class, like strtod.
    char buf[64];
    const size_t n = std::min<size_t>(size_t(ptr - q), sizeof(buf) - 1);
    std::memcpy(buf, q, n);
    buf[n] = 0;
    *out = std::strtod(buf, nullptr);
  } else if (ec != std::errc()) {
    return false;
  }
  p = ptr;
  return true;
}

bool ParseInt64(const char*& p, const char* end, long long* out) {
  const char* q = p;
  if (q < end && *q == '+') ++q;
  auto [ptr, ec] = std::from_chars(q, end, *out);
  if (ec != std::errc()) return false;
  p = ptr;
  return true;
}

void SkipSpaces(const char*& p, const char* end) {
  while (p < end && IsSpace(*p)) ++p;
}

std::string Join(const std::vector<std::string>& parts, const char* separator) {
  std::string out;
  for (size_t i = 0; i < parts.size(); ++i) out += (i ? separator : "") + parts[i];
  return out;
}

std::string Trim(std::string s) {
  size_t a = 0, b = s.size();
  while (a < b && (IsSpace(s[a]) || s[a] == '\n')) ++a;
  while (b > a && (IsSpace(s[b - 1]) || s[b - 1] == '\n')) --b;
  return s.substr(a, b - a);
}

// What a parser hands to the topology stage: the file's vertices in order and
// its faces already fanned into triangles.
struct ParsedMesh {
  std::vector<Vec3> positions;
  std::vector<Rgb8> colors;            // empty or one per position
  std::vector<Vec2> uvs;
  std::vector<Triangle> triangles;
  std::vector<Triangle> uv_triangles;  // empty or one per triangle
  std::string mtllib;                  // OBJ: first mtllib, as written
  std::vector<std::string> usemtl;     // OBJ: usemtl names, in order of first use
  std::vector<uint32_t> triangle_usemtl;  // OBJ: per triangle, index into usemtl (kInvalidIndex: before any)
  std::string ply_texture;             // PLY: "comment TextureFile", when it has UVs
  size_t file_faces = 0;
  size_t polygons = 0;
  size_t dropped = 0;
  std::vector<std::string> warnings;
};

// Appends the fan of one polygon; drops triangles that name a vertex twice.
void AddPolygon(const uint32_t* v, const uint32_t* vt, size_t n, ParsedMesh* m) {
  ++m->file_faces;
  if (n > 3) ++m->polygons;
  for (size_t i = 1; i + 1 < n; ++i) {
    const Triangle t{v[0], v[i], v[i + 1]};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++m->dropped;
      continue;
    }
    m->triangles.push_back(t);
    if (vt) m->uv_triangles.push_back(Triangle{vt[0], vt[i], vt[i + 1]});
  }
}

Rgb8 ColorFromUnit(double r, double g, double b) {
  auto c = [](double x) {
    if (!(x > 0)) return uint8_t(0);
    if (x >= 1) return uint8_t(255);
    return uint8_t(std::lround(x * 255.0));
  };
  return Rgb8{c(r), c(g), c(b)};
}

// ---------------------------------------------------------------------------
// OBJ

Status ObjError(const std::string& path, size_t line, const std::string& what) {
  return InvalidData(FileName(path) + ": line " + std::to_string(line) + ": " + what);
}

StatusOr<ParsedMesh> ParseObj(const std::string& text, const std::string& path) {
  ParsedMesh m;
  if (const void* nul = std::memchr(text.data(), 0, text.size())) {
    return InvalidData(FileName(path) + ": not a text OBJ file (NUL byte at offset " +
                       std::to_string(static_cast<const char*>(nul) - text.data()) + ")");
  }
  // Rough reservation from the size: ~30 bytes per v line, ~2 f lines per v.
  m.positions.reserve(text.size() / 80);
  m.triangles.reserve(text.size() / 40);

  std::vector<uint32_t> face_v, face_vt;
  std::vector<uint32_t> tri_line;     // source line of each triangle, for index errors
  tri_line.reserve(text.size() / 40);
  size_t colored_vertices = 0;
  bool any_uv_face = false, any_plain_face = false;
  size_t unknown_lines = 0, normals = 0;
  uint32_t current_usemtl = kInvalidIndex;

  const char* p = text.data();
  const char* const end = p + text.size();
  size_t line = 0;
  while (p < end) {
    ++line;
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
    if (!eol) eol = end;
    const char* q = p;
    p = eol < end ? eol + 1 : end;
    SkipSpaces(q, eol);
    if (q == eol || *q == '#') continue;
    const char* kw = q;
    while (q < eol && !IsSpace(*q)) ++q;
    const size_t kwlen = size_t(q - kw);
    SkipSpaces(q, eol);

    if (kwlen == 1 && kw[0] == 'v') {
      double x[7];
      int n = 0;
      while (n < 7) {
        SkipSpaces(q, eol);
        if (q == eol || !ParseDouble(q, eol, &x[n])) break;
        ++n;
      }
      SkipSpaces(q, eol);
      if (n < 3 || q != eol) {
        return ObjError(path, line, n < 3 ? "vertex needs 3 coordinates" : "bad number in vertex");
      }
      m.positions.emplace_back(x[0], x[1], x[2]);
      if (n >= 6) {
        if (colored_vertices + 1 == m.positions.size()) {
          m.colors.push_back(ColorFromUnit(x[3], x[4], x[5]));
        }
        ++colored_vertices;
      }
    } else if (kwlen == 2 && kw[0] == 'v' && kw[1] == 't') {
      double u = 0, v = 0, w = 0;
      if (!ParseDouble(q, eol, &u)) return ObjError(path, line, "texture coordinate needs a number");
      SkipSpaces(q, eol);
      if (q < eol && !ParseDouble(q, eol, &v)) return ObjError(path, line, "bad number in texture coordinate");
      SkipSpaces(q, eol);
      if (q < eol && !ParseDouble(q, eol, &w)) return ObjError(path, line, "bad number in texture coordinate");
      SkipSpaces(q, eol);
      if (q != eol) return ObjError(path, line, "bad texture coordinate");
      m.uvs.emplace_back(u, v);
    } else if (kwlen == 2 && kw[0] == 'v' && kw[1] == 'n') {
      ++normals;  // normals are not part of a frame; they are recomputed
    } else if (kwlen == 1 && kw[0] == 'f') {
      face_v.clear();
      face_vt.clear();
      bool has_vt = true;
      while (true) {
        SkipSpaces(q, eol);
        if (q == eol) break;
        long long vi = 0, ti = 0, ni = 0;
        if (!ParseInt64(q, eol, &vi)) return ObjError(path, line, "bad vertex index in face");
        bool this_vt = false;
        if (q < eol && *q == '/') {
          ++q;
          if (q < eol && *q != '/') {
            if (!ParseInt64(q, eol, &ti)) return ObjError(path, line, "bad texture index in face");
            this_vt = true;
          }
          if (q < eol && *q == '/') {
            ++q;
            if (!ParseInt64(q, eol, &ni)) return ObjError(path, line, "bad normal index in face");
          }
        }
        if (q < eol && !IsSpace(*q)) return ObjError(path, line, "bad corner in face");
        // OBJ indices are 1-based; negative ones count back from the last
        // vertex read so far. 0 is invalid.
        const long long nv = static_cast<long long>(m.positions.size());
        const long long v0 = vi > 0 ? vi - 1 : nv + vi;
        if (vi == 0 || v0 < 0 || v0 >= (1LL << 32) - 1) {
          return ObjError(path, line, "vertex index " + std::to_string(vi) + " out of range");
        }
        face_v.push_back(uint32_t(v0));
        if (this_vt) {
          const long long nt = static_cast<long long>(m.uvs.size());
          const long long t0 = ti > 0 ? ti - 1 : nt + ti;
          if (ti == 0 || t0 < 0 || t0 >= nt) {
            return ObjError(path, line, "texture index " + std::to_string(ti) + " out of range (" +
                                            std::to_string(nt) + " vt so far)");
          }
          face_vt.push_back(uint32_t(t0));
        } else {
          has_vt = false;
        }
      }
      if (face_v.size() < 3) {
        return ObjError(path, line, "face with " + std::to_string(face_v.size()) +
                                        " corners (needs 3; truncated file?)");
      }
      const size_t before = m.triangles.size();
      if (has_vt) {
        any_uv_face = true;
        // Faces read before the first face with vt get their UV slots now.
        if (m.uv_triangles.size() < before) m.uv_triangles.resize(before, Triangle{kInvalidIndex, kInvalidIndex, kInvalidIndex});
        AddPolygon(face_v.data(), face_vt.data(), face_v.size(), &m);
      } else {
        any_plain_face = true;
        AddPolygon(face_v.data(), nullptr, face_v.size(), &m);
        if (any_uv_face) m.uv_triangles.resize(m.triangles.size(), Triangle{kInvalidIndex, kInvalidIndex, kInvalidIndex});
      }
      tri_line.resize(m.triangles.size(), uint32_t(std::min<size_t>(line, UINT32_MAX)));
      m.triangle_usemtl.resize(m.triangles.size(), current_usemtl);
    } else if (kwlen == 6 && std::memcmp(kw, "mtllib", 6) == 0) {
      if (m.mtllib.empty()) m.mtllib = Trim(std::string(q, eol));
    } else if (kwlen == 6 && std::memcmp(kw, "usemtl", 6) == 0) {
      const std::string name = Trim(std::string(q, eol));
      const auto it = std::find(m.usemtl.begin(), m.usemtl.end(), name);
      current_usemtl = static_cast<uint32_t>(it - m.usemtl.begin());
      if (it == m.usemtl.end()) m.usemtl.push_back(name);
    } else if ((kwlen == 1 && (kw[0] == 'o' || kw[0] == 'g' || kw[0] == 's' || kw[0] == 'l' || kw[0] == 'p')) ||
               (kwlen == 2 && kw[0] == 'v' && kw[1] == 'p')) {
      // groups, smoothing, lines, points: not part of a frame
    } else {
      ++unknown_lines;
    }
  }

  // Forward references are legal OBJ; check every index against the final count.
  const uint32_t nv = static_cast<uint32_t>(m.positions.size());
  for (size_t t = 0; t < m.triangles.size(); ++t) {
    for (uint32_t v : m.triangles[t]) {
      if (v >= nv) {
        return ObjError(path, tri_line[t], "vertex index " + std::to_string(uint64_t(v) + 1) +
                                               " out of range (file has " + std::to_string(nv) + " vertices)");
      }
    }
  }
  if (m.positions.empty()) return InvalidData(FileName(path) + ": no vertices (not an OBJ mesh?)");
  if (m.triangles.empty()) {
    return InvalidData(FileName(path) + ": no faces" +
                       (m.file_faces ? " left (every face names a vertex twice)" : " (point cloud?)"));
  }

  if (colored_vertices != 0 && colored_vertices != m.positions.size()) {
    m.warnings.push_back("only " + std::to_string(colored_vertices) + " of " +
                         std::to_string(m.positions.size()) + " vertices have a colour: colours ignored");
    m.colors.clear();
  }
  if (any_uv_face && any_plain_face) {
    // Faces without vt in a textured file: they get one extra UV at (0, 0).
    size_t missing = 0;
    const uint32_t extra = static_cast<uint32_t>(m.uvs.size());
    for (Triangle& t : m.uv_triangles) {
      if (t[0] == kInvalidIndex) {
        t = Triangle{extra, extra, extra};
        ++missing;
      }
    }
    if (missing) {
      m.uvs.emplace_back(0.0, 0.0);
      m.warnings.push_back(std::to_string(missing) + " triangles have no vt: given UV (0, 0)");
    }
  }
  if (!any_uv_face) m.uvs.clear();
  if (unknown_lines) m.warnings.push_back(std::to_string(unknown_lines) + " lines with an unknown keyword ignored");
  (void)normals;
  return m;
}

// map_Kd [options] file: skips the options (and their arguments) of the MTL spec;
// *had_options tells whether there were any (they are not carried).
std::string MapKdFile(const std::string& rest, bool* had_options) {
  static const struct {
    const char* name;
    int args;
  } kOptions[] = {{"-blendu", 1}, {"-blendv", 1}, {"-bm", 1},     {"-boost", 1},   {"-cc", 1},
                  {"-clamp", 1},  {"-imfchan", 1}, {"-mm", 2},    {"-o", 3},       {"-s", 3},
                  {"-t", 3},      {"-texres", 1},  {"-type", 1}};
  std::istringstream in(rest);
  std::string tok;
  while (in >> tok) {
    bool is_option = false;
    for (const auto& o : kOptions) {
      if (tok == o.name) {
        is_option = true;
        *had_options = true;
        std::string arg;
        // -o/-s/-t take 1 to 3 numbers.
        for (int k = 0; k < o.args; ++k) {
          const std::streampos here = in.tellg();
          if (!(in >> arg)) break;
          if (o.args == 3 && k > 0) {
            char* e = nullptr;
            std::strtod(arg.c_str(), &e);
            if (e == arg.c_str() || *e) {
              in.clear();
              in.seekg(here);
              break;
            }
          }
        }
      }
    }
    if (!is_option) {
      std::string file = tok;
      std::string more;
      std::getline(in, more);
      return Trim(file + more);
    }
  }
  return "";
}

// The materials of an MTL file: name, first map_Kd, in file order.
struct MtlMaterial {
  std::string name;
  std::string map_kd;
};

struct MtlFile {
  std::vector<MtlMaterial> materials;
  std::vector<std::string> dropped_statements;  // keywords amrg does not carry, in order of first appearance
  bool map_kd_options = false;
};

// The statements WriteMtl writes for every material ("Ka 1 1 1", ...): one
// that says the same loses nothing.
bool IsWrittenMtlDefault(const std::string& keyword, const std::string& rest) {
  static const struct {
    const char* keyword;
    double value;
    int count;
  } kDefaults[] = {{"Ka", 1, 3}, {"Kd", 1, 3}, {"Ks", 0, 3}, {"d", 1, 1}, {"illum", 1, 1}};
  for (const auto& d : kDefaults) {
    if (keyword != d.keyword) continue;
    std::istringstream in(rest);
    double x = 0;
    int n = 0;
    while (in >> x) {
      if (x != d.value) return false;
      ++n;
    }
    return in.eof() && n == d.count;
  }
  return false;
}

MtlFile ParseMtl(const std::string& text) {
  MtlFile mtl;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::istringstream ls(t);
    std::string kw;
    ls >> kw;
    std::string rest;
    std::getline(ls, rest);
    rest = Trim(rest);
    if (kw == "newmtl") {
      mtl.materials.push_back({rest, ""});
    } else if (kw == "map_Kd" || kw == "map_kd") {
      if (!mtl.materials.empty() && mtl.materials.back().map_kd.empty())
        mtl.materials.back().map_kd = MapKdFile(rest, &mtl.map_kd_options);
    } else if (!IsWrittenMtlDefault(kw, rest) && std::find(mtl.dropped_statements.begin(),
                                                           mtl.dropped_statements.end(),
                                                           kw) == mtl.dropped_statements.end()) {
      mtl.dropped_statements.push_back(kw);
    }
  }
  return mtl;
}

// Reads the MTL named by the OBJ and gives the frame its materials: every
// material the faces use (usemtl) with its map_Kd, and each triangle's
// material. Faces before any usemtl take the MTL's first material (no MTL:
// one named "default"). What the MTL holds beyond names and map_Kd is named
// in a warning.
void ResolveMaterials(const std::string& obj_path, const ParsedMesh& pm, Frame* frame,
                      std::vector<std::string>* warnings) {
  const fs::path dir = fs::path(obj_path).parent_path();
  auto resolve = [&dir](const std::string& n) { return fs::path(n).is_absolute() ? fs::path(n) : dir / n; };
  MtlFile mtl;
  std::string mtl_shown;
  bool mtl_read = false;
  if (!pm.mtllib.empty()) {
    std::string mtl_name = pm.mtllib;
    std::replace(mtl_name.begin(), mtl_name.end(), '\\', '/');
    fs::path mtl_path = resolve(mtl_name);
    std::error_code ec;
    if (!fs::is_regular_file(mtl_path, ec)) {
      // "mtllib a.mtl b.mtl" names several files: use the first that exists.
      std::istringstream names(mtl_name);
      std::string n;
      while (names >> n) {
        if (fs::is_regular_file(resolve(n), ec)) {
          mtl_path = resolve(n);
          break;
        }
      }
    }
    mtl_shown = mtl_path.string();
    if (!fs::is_regular_file(mtl_path, ec)) {
      warnings->push_back("material file " + mtl_shown + " not found: no texture");
    } else if (StatusOr<std::string> text = ReadFileMaybeGzip(mtl_shown); !text.ok()) {
      warnings->push_back("cannot read " + mtl_shown + ": " + text.status().message());
    } else {
      mtl = ParseMtl(*text);
      mtl_read = true;
    }
  }
  const bool any_usemtl = !pm.usemtl.empty();
  const bool any_unassigned =
      std::find(pm.triangle_usemtl.begin(), pm.triangle_usemtl.end(), kInvalidIndex) != pm.triangle_usemtl.end();
  if (!any_usemtl && mtl.materials.empty()) return;  // the frame names no material
  const std::string fallback = !mtl.materials.empty() ? mtl.materials.front().name : "default";

  // Material of each usemtl entry (and of the faces before any), in order of first use by a triangle.
  std::vector<uint32_t> material_of_usemtl(pm.usemtl.size(), kInvalidIndex);
  uint32_t material_of_unassigned = kInvalidIndex;
  auto material_index = [&](const std::string& name) {
    for (uint32_t i = 0; i < frame->materials.size(); ++i)
      if (frame->materials[i].name == name) return i;
    frame->materials.push_back({name, ""});
    return static_cast<uint32_t>(frame->materials.size() - 1);
  };
  std::vector<uint32_t> triangle_materials(pm.triangle_usemtl.size());
  for (size_t f = 0; f < pm.triangle_usemtl.size(); ++f) {
    const uint32_t u = pm.triangle_usemtl[f];
    uint32_t& slot = u == kInvalidIndex ? material_of_unassigned : material_of_usemtl[u];
    if (slot == kInvalidIndex) slot = material_index(u == kInvalidIndex ? fallback : pm.usemtl[u]);
    triangle_materials[f] = slot;
  }
  if (frame->materials.empty()) frame->materials.push_back({fallback, ""});  // usemtl but no face
  if (any_usemtl && any_unassigned && mtl.materials.empty())
    warnings->push_back("faces before the first usemtl: given material 'default'");

  std::error_code ec;
  for (Material& m : frame->materials) {
    auto it = std::find_if(mtl.materials.begin(), mtl.materials.end(), [&](const MtlMaterial& x) { return x.name == m.name; });
    if (it == mtl.materials.end()) {
      if (mtl_read)
        warnings->push_back("material '" + m.name + "' is not in " + mtl_shown + ": no texture");
      continue;
    }
    if (it->map_kd.empty()) continue;
    std::string texture = it->map_kd;
    std::replace(texture.begin(), texture.end(), '\\', '/');
    m.texture_path = resolve(texture).lexically_normal().string();
    if (!fs::exists(m.texture_path, ec)) warnings->push_back("texture " + m.texture_path + " not found");
  }
  std::vector<std::string> unused;
  for (const MtlMaterial& x : mtl.materials)
    if (std::none_of(frame->materials.begin(), frame->materials.end(), [&](const Material& m) { return m.name == x.name; }))
      unused.push_back("'" + x.name + "'");
  if (!unused.empty()) warnings->push_back("MTL materials no face uses, not kept: " + Join(unused, ", "));
  if (!mtl.dropped_statements.empty())
    warnings->push_back("MTL statements not carried (the decoder writes its defaults): " +
                        Join(mtl.dropped_statements, ", "));
  if (mtl.map_kd_options) warnings->push_back("map_Kd options (-s, -o, -bm, ...) not carried");

  frame->material_name = frame->materials.front().name;
  frame->texture_path = frame->materials.front().texture_path;
  if (frame->materials.size() > 1) frame->triangle_materials = std::move(triangle_materials);
}

// ---------------------------------------------------------------------------
// PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool PlyTypeFromName(const std::string& s, PlyType* t) {
  static const struct {
    const char* name;
    PlyType type;
  } kTypes[] = {{"char", PlyType::kInt8},     {"int8", PlyType::kInt8},     {"uchar", PlyType::kUint8},
                {"uint8", PlyType::kUint8},   {"short", PlyType::kInt16},   {"int16", PlyType::kInt16},
                {"ushort", PlyType::kUint16}, {"uint16", PlyType::kUint16}, {"int", PlyType::kInt32},
                {"int32", PlyType::kInt32},   {"uint", PlyType::kUint32},   {"uint32", PlyType::kUint32},
                {"float", PlyType::kFloat32}, {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
                {"float64", PlyType::kFloat64}};
  for (const auto& k : kTypes) {
    if (s == k.name) {
      *t = k.type;
      return true;
    }
  }
  return false;
}

size_t PlyTypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8: case PlyType::kUint8: return 1;
    case PlyType::kInt16: case PlyType::kUint16: return 2;
    case PlyType::kInt32: case PlyType::kUint32: case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 1;
}

bool PlyTypeIsFloat(PlyType t) { return t == PlyType::kFloat32 || t == PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
};

enum class PlyFormat { kAscii, kBinaryLE, kBinaryBE };

// Reads values one by one from the body, ascii or binary, with bounds checks.
class PlyBody {
 public:
  PlyBody(const std::string& data, size_t offset, PlyFormat format)
      : p_(data.data() + offset), end_(data.data() + data.size()), format_(format) {}

  // False at end of data or on a malformed number.
  bool Read(PlyType t, double* out) {
    if (format_ == PlyFormat::kAscii) {
      while (p_ < end_ && (IsSpace(*p_) || *p_ == '\n')) ++p_;
      if (p_ == end_) return false;
      const char* q = p_;
      while (q < end_ && !IsSpace(*q) && *q != '\n') ++q;
      const char* s = p_;
      if (!ParseDouble(s, q, out) || s != q) return false;
      p_ = q;
      if (!PlyTypeIsFloat(t) && *out != std::floor(*out)) return false;
      return true;
    }
    const size_t n = PlyTypeSize(t);
    if (size_t(end_ - p_) < n) return false;
    unsigned char b[8];
    std::memcpy(b, p_, n);
    p_ += n;
    if (format_ == PlyFormat::kBinaryBE) std::reverse(b, b + n);
    switch (t) {
      case PlyType::kInt8: { int8_t v; std::memcpy(&v, b, 1); *out = v; break; }
      case PlyType::kUint8: { *out = b[0]; break; }
      case PlyType::kInt16: { int16_t v; std::memcpy(&v, b, 2); *out = v; break; }
      case PlyType::kUint16: { uint16_t v; std::memcpy(&v, b, 2); *out = v; break; }
      case PlyType::kInt32: { int32_t v; std::memcpy(&v, b, 4); *out = v; break; }
      case PlyType::kUint32: { uint32_t v; std::memcpy(&v, b, 4); *out = v; break; }
      case PlyType::kFloat32: { float v; std::memcpy(&v, b, 4); *out = v; break; }
      case PlyType::kFloat64: { double v; std::memcpy(&v, b, 8); *out = v; break; }
    }
    return true;
  }

  // Whether a failed Read was the data running out (always so for binary).
  bool Exhausted() const { return format_ != PlyFormat::kAscii || p_ == end_; }
  bool AtEnd() const { return p_ == end_; }
  size_t Remaining() const { return size_t(end_ - p_); }
  // Ascii: whether only whitespace is left.
  bool OnlySpaceLeft() const {
    for (const char* q = p_; q < end_; ++q) {
      if (!IsSpace(*q) && *q != '\n' && *q != 0) return false;
    }
    return true;
  }

 private:
  const char* p_;
  const char* end_;
  PlyFormat format_;
};

StatusOr<ParsedMesh> ParsePly(const std::string& data, const std::string& path) {
  const std::string name = FileName(path);
  auto header_error = [&](size_t line, const std::string& what) {
    return InvalidData(name + ": PLY header line " + std::to_string(line) + ": " + what);
  };
  // Header: text lines up to "end_header".
  size_t pos = 0, line_no = 0;
  PlyFormat format = PlyFormat::kAscii;
  bool have_format = false;
  std::vector<PlyElement> elements;
  std::string texture_file;
  bool ended = false;
  while (pos < data.size()) {
    size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) break;
    std::string line = data.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (line_no == 1) {
      if (kw != "ply") return InvalidData(name + ": not a PLY file (no 'ply' magic)");
      continue;
    }
    if (kw == "format") {
      std::string f, version;
      ls >> f >> version;
      if (f == "ascii") format = PlyFormat::kAscii;
      else if (f == "binary_little_endian") format = PlyFormat::kBinaryLE;
      else if (f == "binary_big_endian") format = PlyFormat::kBinaryBE;
      else return header_error(line_no, "unknown format '" + f + "'");
      have_format = true;
    } else if (kw == "element") {
      PlyElement e;
      std::string count;
      ls >> e.name >> count;
      const char* s = count.c_str();
      long long c = -1;
      if (e.name.empty() || !ParseInt64(s, count.c_str() + count.size(), &c) || *s || c < 0) {
        return header_error(line_no, "bad element line '" + line + "'");
      }
      e.count = uint64_t(c);
      elements.push_back(e);
    } else if (kw == "property") {
      if (elements.empty()) return header_error(line_no, "property before any element");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.is_list = true;
        if (!PlyTypeFromName(ct, &p.count_type) || !PlyTypeFromName(it, &p.type) || p.name.empty() ||
            PlyTypeIsFloat(p.count_type)) {
          return header_error(line_no, "bad list property '" + line + "'");
        }
      } else {
        ls >> p.name;
        if (!PlyTypeFromName(t, &p.type) || p.name.empty()) {
          return header_error(line_no, "bad property '" + line + "'");
        }
      }
      elements.back().props.push_back(p);
    } else if (kw == "comment") {
      std::string what;
      ls >> what;
      if (what == "TextureFile") {
        std::string rest;
        std::getline(ls, rest);
        texture_file = Trim(rest);
      }
    } else if (kw == "obj_info" || kw.empty()) {
    } else if (kw == "end_header") {
      ended = true;
      break;
    } else {
      return header_error(line_no, "unknown keyword '" + kw + "'");
    }
  }
  if (!ended) return InvalidData(name + ": PLY header has no end_header (truncated or not a PLY file)");
  if (!have_format) return InvalidData(name + ": PLY header has no format line");

  ParsedMesh m;
  PlyBody body(data, pos, format);
  // Every item takes at least one byte (binary) or two (ascii: value + separator);
  // reject counts the data cannot hold before allocating anything.
  const size_t remaining = body.Remaining();
  bool seen_vertex = false;
  for (const PlyElement& e : elements) {
    size_t min_item = 0;
    for (const PlyProperty& p : e.props) min_item += p.is_list ? PlyTypeSize(p.count_type) : PlyTypeSize(p.type);
    if (format == PlyFormat::kAscii) min_item = std::max<size_t>(2 * e.props.size(), 1);
    if (!e.props.empty() && e.count > remaining / std::max<size_t>(min_item, 1)) {
      return InvalidData(name + ": element '" + e.name + "' declares " + std::to_string(e.count) +
                         " items but the file holds " + std::to_string(remaining) +
                         " bytes of data (wrong count or truncated file)");
    }
    if (e.name == "vertex") seen_vertex = true;
  }
  if (!seen_vertex) return InvalidData(name + ": PLY has no vertex element");

  std::vector<double> list_v, list_tc;
  std::vector<uint32_t> corners, uv_corners;
  bool any_uv = false;
  bool have_vertex_uvs = false;  // the vertex element had s/t (u/v) properties
  for (const PlyElement& e : elements) {
    const bool is_vertex = e.name == "vertex" && m.positions.empty();
    const bool is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, iu = -1, iv = -1, ilist = -1, itc = -1;
    for (size_t k = 0; k < e.props.size(); ++k) {
      const std::string& pn = e.props[k].name;
      const bool list = e.props[k].is_list;
      const int kk = int(k);
      if (is_vertex && !list) {
        if (pn == "x") ix = kk;
        else if (pn == "y") iy = kk;
        else if (pn == "z") iz = kk;
        else if (pn == "red" || pn == "diffuse_red" || pn == "r") ir = kk;
        else if (pn == "green" || pn == "diffuse_green" || pn == "g") ig = kk;
        else if (pn == "blue" || pn == "diffuse_blue" || pn == "b") ib = kk;
        else if (pn == "s" || pn == "u" || pn == "texture_u" || pn == "texture_s") iu = kk;
        else if (pn == "t" || pn == "v" || pn == "texture_v" || pn == "texture_t") iv = kk;
      } else if (is_face && list) {
        if ((pn == "vertex_indices" || pn == "vertex_index") && ilist < 0) ilist = kk;
        else if (pn == "texcoord") itc = kk;
      }
    }
    if (is_vertex && (ix < 0 || iy < 0 || iz < 0)) {
      return InvalidData(name + ": PLY vertex element lacks x, y or z");
    }
    if (is_face && ilist < 0) return InvalidData(name + ": PLY face element has no vertex_indices list");
    const bool colors = is_vertex && ir >= 0 && ig >= 0 && ib >= 0;
    const bool vertex_uv = is_vertex && iu >= 0 && iv >= 0;
    if (is_vertex) {
      m.positions.reserve(e.count);
      if (colors) m.colors.reserve(e.count);
      if (vertex_uv) m.uvs.reserve(e.count);
    }
    if (is_face) m.triangles.reserve(e.count);
    if (e.props.empty()) continue;  // nothing stored per item
    std::vector<double> vals(e.props.size(), 0.0);
    for (uint64_t item = 0; item < e.count; ++item) {
      auto item_error = [&](const std::string& what) {
        return InvalidData(name + ": element '" + e.name + "' item " + std::to_string(item) + " of " +
                           std::to_string(e.count) + ": " + what);
      };
      for (size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        if (!p.is_list) {
          double v;
          if (!body.Read(p.type, &v)) {
            return item_error(body.Exhausted() ? "file ends here (truncated, or the header's counts are wrong)"
                                           : "bad value for '" + p.name + "'");
          }
          vals[k] = v;
          continue;
        }
        double cnt_d;
        if (!body.Read(p.count_type, &cnt_d)) {
          return item_error(body.Exhausted() ? "file ends here (truncated, or the header's counts are wrong)"
                                         : "bad list length for '" + p.name + "'");
        }
        if (!(cnt_d >= 0 && cnt_d <= 1e6)) return item_error("list length " + std::to_string(cnt_d) + " is not valid");
        const size_t cnt = size_t(cnt_d);
        std::vector<double>* dst = int(k) == ilist ? &list_v : int(k) == itc ? &list_tc : nullptr;
        if (dst) dst->resize(cnt);
        for (size_t j = 0; j < cnt; ++j) {
          double v;
          if (!body.Read(p.type, &v)) {
            return item_error(body.Exhausted() ? "file ends inside a list (truncated, or the header's counts are wrong)"
                                           : "bad list value for '" + p.name + "'");
          }
          if (dst) (*dst)[j] = v;
        }
      }
      if (is_vertex) {
        m.positions.emplace_back(vals[ix], vals[iy], vals[iz]);
        if (colors) {
          const PlyType ct = e.props[size_t(ir)].type;
          if (PlyTypeIsFloat(ct)) {
            m.colors.push_back(ColorFromUnit(vals[ir], vals[ig], vals[ib]));
          } else {
            // ASCII files can hold any number here, NaN included.
            auto c8 = [](double x) { return x > 0 ? uint8_t(std::min(x, 255.0)) : uint8_t(0); };
            m.colors.push_back(Rgb8{c8(vals[ir]), c8(vals[ig]), c8(vals[ib])});
          }
        }
        if (vertex_uv) m.uvs.emplace_back(vals[iu], vals[iv]);
        have_vertex_uvs = vertex_uv;
      } else if (is_face) {
        if (list_v.size() < 3) {
          // A face with fewer than 3 corners has no surface: dropped, counted.
          ++m.file_faces;
          ++m.dropped;
          continue;
        }
        corners.resize(list_v.size());
        for (size_t j = 0; j < list_v.size(); ++j) {
          const double v = list_v[j];
          if (!(v >= 0) || v >= double(m.positions.size()) || v != std::floor(v)) {
            // v may be NaN or beyond any integer (ASCII): print it as a double then.
            const std::string shown = std::fabs(v) < 9e18 && v == std::floor(v)
                                          ? std::to_string(static_cast<long long>(v)) : std::to_string(v);
            return item_error("vertex index " + shown + " out of range (" + std::to_string(m.positions.size()) +
                              " vertices)");
          }
          corners[j] = uint32_t(v);
        }
        const uint32_t* uvp = nullptr;
        if (itc >= 0 && list_tc.size() == 2 * list_v.size()) {
          uv_corners.resize(list_v.size());
          for (size_t j = 0; j < list_v.size(); ++j) {
            uv_corners[j] = uint32_t(m.uvs.size());
            m.uvs.emplace_back(list_tc[2 * j], list_tc[2 * j + 1]);
          }
          uvp = uv_corners.data();
          any_uv = true;
        } else if (have_vertex_uvs && m.uvs.size() >= m.positions.size()) {
          uvp = corners.data();  // per-vertex UVs: uv index = vertex index
        }
        if (any_uv && !uvp) {
          return item_error("face without texcoord in a file whose other faces have them");
        }
        AddPolygon(corners.data(), uvp, corners.size(), &m);
        if (any_uv && m.uv_triangles.size() != m.triangles.size()) {
          return item_error("face without texcoord in a file whose other faces have them");
        }
      }
    }
  }
  if (format == PlyFormat::kAscii ? !body.OnlySpaceLeft() : !body.AtEnd()) {
    return InvalidData(name + ": " + std::to_string(body.Remaining()) +
                       " bytes after the last element (the header's counts are wrong)");
  }
  if (m.positions.empty()) return InvalidData(name + ": no vertices");
  if (m.triangles.empty()) return InvalidData(name + ": no faces (point cloud?)");
  if (!m.uv_triangles.empty() && m.uv_triangles.size() != m.triangles.size()) m.uv_triangles.clear();
  if (m.uv_triangles.empty()) m.uvs.clear();
  if (!m.uv_triangles.empty()) m.ply_texture = texture_file;
  return m;
}

// ---------------------------------------------------------------------------
// Topology (src/frame_topology.h)

StatusOr<Frame> BuildFrame(ParsedMesh&& pm, const std::string& path, ReadReport* report) {
  Frame frame;
  const size_t nv = pm.positions.size();
  const size_t nt = pm.triangles.size();
  if (nv >= kInvalidIndex / 2 || nt >= kInvalidIndex / 2) {
    return InvalidData(FileName(path) + ": too many vertices or faces");
  }
  report->file_vertices = nv;
  report->file_faces = pm.file_faces;
  report->polygons_triangulated = pm.polygons;
  report->dropped_faces = pm.dropped;
  report->warnings.insert(report->warnings.end(), pm.warnings.begin(), pm.warnings.end());

  frame.triangles = std::move(pm.triangles);
  AMRG_ASSIGN_OR_RETURN(const std::vector<uint32_t> duplicate_of,
                        SplitNonManifoldFaces(nv, frame.triangles, FileName(path)));
  report->nonmanifold_faces = duplicate_of.size() / 3;
  report->duplicated_vertices = duplicate_of.size();

  frame.positions = std::move(pm.positions);
  frame.positions.reserve(nv + duplicate_of.size());
  for (uint32_t s : duplicate_of) frame.positions.push_back(frame.positions[s]);
  if (!pm.colors.empty()) {
    frame.colors = std::move(pm.colors);
    frame.colors.reserve(frame.positions.size());
    for (uint32_t s : duplicate_of) frame.colors.push_back(frame.colors[s]);
  }
  if (!pm.uv_triangles.empty()) {
    frame.uvs = std::move(pm.uvs);
    frame.uv_triangles = std::move(pm.uv_triangles);
  }
  return frame;
}

// ---------------------------------------------------------------------------
// gzip

bool HasGzipMagic(const std::string& s) {
  return s.size() >= 2 && static_cast<unsigned char>(s[0]) == 0x1f && static_cast<unsigned char>(s[1]) == 0x8b;
}

constexpr size_t kMaxInflatedBytes = size_t(4) << 30;  // 4 GiB: refuse gzip bombs

// `max_bytes` below kMaxInflatedBytes is a caller's budget: exceeding it is
// kResourceExhausted rather than a broken file.
StatusOr<std::string> Gunzip(const std::string& in, const std::string& path, uint64_t max_bytes = kMaxInflatedBytes) {
  const uint64_t limit = std::min<uint64_t>(max_bytes, kMaxInflatedBytes);
  std::string out;
  // The gzip trailer holds the size mod 2^32: a good first guess, but only
  // a guess (a corrupted or hostile trailer can say anything), so it is
  // capped by what deflate can expand to (at most 1032:1).
  if (in.size() >= 18) {
    uint32_t isize;
    std::memcpy(&isize, in.data() + in.size() - 4, 4);
    const size_t cap = std::min<size_t>({in.size() * 1032, size_t(1) << 30, size_t(limit)});
    out.reserve(std::min<size_t>(std::max<size_t>(isize, in.size()), cap));
  }
  z_stream zs;
  std::memset(&zs, 0, sizeof(zs));
  if (inflateInit2(&zs, 15 + 32) != Z_OK) return Internal("inflateInit2 failed");
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = static_cast<uInt>(std::min<size_t>(in.size(), UINT32_MAX));
  char buf[1 << 16];
  int ret = Z_OK;
  while (true) {
    zs.next_out = reinterpret_cast<Bytef*>(buf);
    zs.avail_out = sizeof(buf);
    ret = inflate(&zs, Z_NO_FLUSH);
    out.append(buf, sizeof(buf) - zs.avail_out);
    if (out.size() > limit) {
      inflateEnd(&zs);
      if (limit < kMaxInflatedBytes)
        return ResourceExhausted(FileName(path) + ": decompresses to more than " + std::to_string(limit) +
                                 " bytes, the decode budget's max_memory_bytes");
      return InvalidData(FileName(path) + ": decompresses to more than 4 GiB");
    }
    if (ret == Z_STREAM_END) {
      // Concatenated gzip members are legal: continue with the next one.
      const size_t used = size_t(zs.next_in - reinterpret_cast<const Bytef*>(in.data()));
      if (in.size() - used >= 2 && static_cast<unsigned char>(in[used]) == 0x1f &&
          static_cast<unsigned char>(in[used + 1]) == 0x8b) {
        inflateReset(&zs);
        continue;
      }
      break;
    }
    if (ret == Z_OK) continue;
    if (ret == Z_BUF_ERROR && zs.avail_in == 0) {
      inflateEnd(&zs);
      return InvalidData(FileName(path) + ": gzip data ends early (truncated file)");
    }
    const std::string msg = zs.msg ? zs.msg : "error " + std::to_string(ret);
    inflateEnd(&zs);
    return InvalidData(FileName(path) + ": corrupt gzip data (" + msg + ")");
  }
  inflateEnd(&zs);
  return out;
}

StatusOr<std::string> Gzip(const std::string& in) {
  z_stream zs;
  std::memset(&zs, 0, sizeof(zs));
  if (deflateInit2(&zs, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) return Internal("deflateInit2 failed");
  std::string out;
  out.resize(deflateBound(&zs, static_cast<uLong>(in.size())) + 64);
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
  zs.avail_in = static_cast<uInt>(in.size());
  zs.next_out = reinterpret_cast<Bytef*>(&out[0]);
  zs.avail_out = static_cast<uInt>(out.size());
  const int ret = deflate(&zs, Z_FINISH);
  out.resize(zs.total_out);
  deflateEnd(&zs);
  if (ret != Z_STREAM_END) return Internal("deflate failed");
  return out;
}

// ---------------------------------------------------------------------------
// Writers

// Shortest text that reads back as exactly the same double.
void AppendNumber(std::string* s, double x) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof(buf), x);
  s->append(buf, r.ptr);
}

void AppendUint(std::string* s, uint64_t x) {
  char buf[24];
  auto r = std::to_chars(buf, buf + sizeof(buf), x);
  s->append(buf, r.ptr);
}

Status CheckFrame(const Frame& f, const std::string& path) {
  const std::string name = FileName(path);
  const size_t nv = f.positions.size();
  for (const Triangle& t : f.triangles) {
    for (uint32_t v : t) {
      if (v >= nv) return InvalidArgument(name + ": frame has a triangle index out of range");
    }
  }
  if (!f.colors.empty() && f.colors.size() != nv) {
    return InvalidArgument(name + ": frame has " + std::to_string(f.colors.size()) + " colours for " +
                           std::to_string(nv) + " vertices");
  }
  if (!f.triangle_materials.empty()) {
    if (f.triangle_materials.size() != f.triangles.size())
      return InvalidArgument(name + ": frame has materials for " + std::to_string(f.triangle_materials.size()) +
                             " of " + std::to_string(f.triangles.size()) + " triangles");
    for (uint32_t m : f.triangle_materials)
      if (m >= f.materials.size()) return InvalidArgument(name + ": frame has a material index out of range");
  }
  if (!f.uv_triangles.empty()) {
    if (f.uv_triangles.size() != f.triangles.size()) {
      return InvalidArgument(name + ": frame has UVs for " + std::to_string(f.uv_triangles.size()) + " of " +
                             std::to_string(f.triangles.size()) + " triangles");
    }
    for (const Triangle& t : f.uv_triangles) {
      for (uint32_t v : t) {
        if (v >= f.uvs.size()) return InvalidArgument(name + ": frame has a UV index out of range");
      }
    }
  }
  return Status::Ok();
}

// The name a material is written under: its own, or material<i> when it has none.
std::string MtlMaterialName(const std::vector<Material>& materials, uint32_t i) {
  return materials[i].name.empty() ? "material" + std::to_string(i) : materials[i].name;
}

std::string ObjText(const Frame& f, const WriteOptions& o) {
  std::string s;
  s.reserve(f.positions.size() * 40 + f.uvs.size() * 24 + f.triangles.size() * 40 + 128);
  s += "# written by amrg\n";
  if (!o.mtl_file_name.empty()) s += "mtllib " + o.mtl_file_name + "\n";
  const bool colors = f.has_colors();
  for (size_t i = 0; i < f.positions.size(); ++i) {
    const Vec3& p = f.positions[i];
    s += "v ";
    AppendNumber(&s, p.x());
    s += ' ';
    AppendNumber(&s, p.y());
    s += ' ';
    AppendNumber(&s, p.z());
    if (colors) {
      const Rgb8 c = f.colors[i];
      for (uint8_t ch : {c.r, c.g, c.b}) {
        s += ' ';
        AppendNumber(&s, ch / 255.0);
      }
    }
    s += '\n';
  }
  const bool uv = f.has_uvs();
  if (uv) {
    for (const Vec2& t : f.uvs) {
      s += "vt ";
      AppendNumber(&s, t.x());
      s += ' ';
      AppendNumber(&s, t.y());
      s += '\n';
    }
  }
  // Several materials: a usemtl line wherever the material changes, the faces in their order.
  const bool groups = !o.mtl_file_name.empty() && f.materials.size() > 1 && !f.triangle_materials.empty();
  // (A frame of a multi-material sequence whose faces all have material 0 names that one.)
  if (!o.mtl_file_name.empty() && !groups)
    s += "usemtl " + (f.materials.size() > 1 ? MtlMaterialName(f.materials, 0) : o.material_name) + "\n";
  uint32_t current = kInvalidIndex;
  for (size_t i = 0; i < f.triangles.size(); ++i) {
    if (groups && f.triangle_materials[i] != current) {
      current = f.triangle_materials[i];
      s += "usemtl " + MtlMaterialName(f.materials, current) + "\n";
    }
    s += 'f';
    for (int c = 0; c < 3; ++c) {
      s += ' ';
      AppendUint(&s, uint64_t(f.triangles[i][c]) + 1);
      if (uv) {
        s += '/';
        AppendUint(&s, uint64_t(f.uv_triangles[i][c]) + 1);
      }
    }
    s += '\n';
  }
  return s;
}

template <typename T>
void AppendLE(std::string* s, T v) {
  // The writer targets little-endian hosts (x86-64, arm64): bytes as in memory.
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  s->append(b, sizeof(T));
}

std::string PlyText(const Frame& f, const WriteOptions& o) {
  const bool colors = f.has_colors();
  const bool uv = f.has_uvs();
  std::string s;
  s += "ply\nformat ";
  s += o.binary_ply ? "binary_little_endian" : "ascii";
  s += " 1.0\ncomment written by amrg\n";
  if (uv && !f.texture_path.empty()) s += "comment TextureFile " + FileName(f.texture_path) + "\n";
  s += "element vertex " + std::to_string(f.positions.size()) + "\n";
  s += "property float x\nproperty float y\nproperty float z\n";
  if (colors) s += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  s += "element face " + std::to_string(f.triangles.size()) + "\n";
  s += "property list uchar int vertex_indices\n";
  if (uv) s += "property list uchar float texcoord\n";
  s += "end_header\n";
  if (o.binary_ply) {
    s.reserve(s.size() + f.positions.size() * 15 + f.triangles.size() * (uv ? 38 : 13));
    for (size_t i = 0; i < f.positions.size(); ++i) {
      for (int k = 0; k < 3; ++k) AppendLE(&s, static_cast<float>(f.positions[i][k]));
      if (colors) {
        s += char(f.colors[i].r);
        s += char(f.colors[i].g);
        s += char(f.colors[i].b);
      }
    }
    for (size_t i = 0; i < f.triangles.size(); ++i) {
      s += char(3);
      for (int c = 0; c < 3; ++c) AppendLE(&s, static_cast<int32_t>(f.triangles[i][c]));
      if (uv) {
        s += char(6);
        for (int c = 0; c < 3; ++c) {
          const Vec2& t = f.uvs[f.uv_triangles[i][c]];
          AppendLE(&s, static_cast<float>(t.x()));
          AppendLE(&s, static_cast<float>(t.y()));
        }
      }
    }
    return s;
  }
  for (size_t i = 0; i < f.positions.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      AppendNumber(&s, static_cast<double>(static_cast<float>(f.positions[i][k])));
      s += k < 2 ? ' ' : (colors ? ' ' : '\n');
    }
    if (colors) {
      s += std::to_string(f.colors[i].r) + ' ' + std::to_string(f.colors[i].g) + ' ' +
           std::to_string(f.colors[i].b) + '\n';
    }
  }
  for (size_t i = 0; i < f.triangles.size(); ++i) {
    s += '3';
    for (int c = 0; c < 3; ++c) {
      s += ' ';
      AppendUint(&s, f.triangles[i][c]);
    }
    if (uv) {
      s += " 6";
      for (int c = 0; c < 3; ++c) {
        const Vec2& t = f.uvs[f.uv_triangles[i][c]];
        s += ' ';
        AppendNumber(&s, static_cast<double>(static_cast<float>(t.x())));
        s += ' ';
        AppendNumber(&s, static_cast<double>(static_cast<float>(t.y())));
      }
    }
    s += '\n';
  }
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------
// Public API

StatusOr<MeshFormat> MeshFormatFromPath(const std::string& path) {
  if (EndsWithNoCase(path, ".obj") || EndsWithNoCase(path, ".obj.gz")) return MeshFormat::kObj;
  if (EndsWithNoCase(path, ".ply") || EndsWithNoCase(path, ".ply.gz")) return MeshFormat::kPly;
  return InvalidArgument(path + ": not a mesh file name (.obj, .ply, .obj.gz or .ply.gz)");
}

StatusOr<std::string> ReadFileMaybeGzip(const std::string& path, uint64_t max_inflated_bytes) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (ec || !fs::exists(st)) return NotFound(path + ": no such file");
  if (fs::is_directory(st)) return IoError(path + ": is a directory, not a file");
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return IoError(path + ": cannot open (" + std::strerror(errno) + ")");
  std::string data;
  const uintmax_t size = fs::is_regular_file(st) ? fs::file_size(path, ec) : 0;
  if (!ec && size > 0) data.reserve(size_t(size));
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), f)) > 0) data.append(buf, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) return IoError(path + ": read error");
  if (HasGzipMagic(data)) return Gunzip(data, path, max_inflated_bytes);
  return data;
}

namespace {

StatusOr<Frame> ParseDecompressed(std::string data, const std::string& path, ReadReport* r) {
  const bool ply_magic = data.compare(0, 4, "ply\n") == 0 || data.compare(0, 5, "ply\r\n") == 0;
  StatusOr<MeshFormat> by_name = MeshFormatFromPath(path);
  const MeshFormat format = ply_magic ? MeshFormat::kPly : by_name.ok() ? *by_name : MeshFormat::kObj;
  if (by_name.ok() && *by_name != format) r->warnings.push_back("content is PLY although the name says OBJ");
  r->format = format;
  if (format == MeshFormat::kPly) {
    AMRG_ASSIGN_OR_RETURN(ParsedMesh pm, ParsePly(data, path));
    std::string().swap(data);
    const std::string texture = pm.ply_texture;
    AMRG_ASSIGN_OR_RETURN(Frame frame, BuildFrame(std::move(pm), path, r));
    if (!texture.empty()) {
      frame.texture_path = (fs::path(path).parent_path() / texture).lexically_normal().string();
    }
    return frame;
  }
  AMRG_ASSIGN_OR_RETURN(ParsedMesh pm, ParseObj(data, path));
  std::string().swap(data);
  Frame material;
  std::vector<std::string> warnings;
  ResolveMaterials(path, pm, &material, &warnings);
  AMRG_ASSIGN_OR_RETURN(Frame frame, BuildFrame(std::move(pm), path, r));
  frame.material_name = std::move(material.material_name);
  frame.texture_path = std::move(material.texture_path);
  frame.materials = std::move(material.materials);
  frame.triangle_materials = std::move(material.triangle_materials);
  r->warnings.insert(r->warnings.end(), warnings.begin(), warnings.end());
  return frame;
}

}  // namespace

StatusOr<Frame> ReadFrame(const std::string& path, ReadReport* report) {
  ReadReport local;
  ReadReport* r = report ? report : &local;
  *r = ReadReport();
  std::error_code ec;
  const uintmax_t size = fs::file_size(path, ec);
  AMRG_ASSIGN_OR_RETURN(std::string data, ReadFileMaybeGzip(path));
  r->input_bytes = ec ? 0 : size_t(size);
  r->gzipped = EndsWithNoCase(path, ".gz");
  return ParseDecompressed(std::move(data), path, r);
}

StatusOr<Frame> ParseFrame(const std::string& bytes, const std::string& name, ReadReport* report) {
  ReadReport local;
  ReadReport* r = report ? report : &local;
  *r = ReadReport();
  r->input_bytes = bytes.size();
  r->gzipped = HasGzipMagic(bytes);
  if (r->gzipped) {
    AMRG_ASSIGN_OR_RETURN(std::string data, Gunzip(bytes, name));
    return ParseDecompressed(std::move(data), name, r);
  }
  return ParseDecompressed(bytes, name, r);
}

namespace {
// Holds SIGINT, SIGTERM and SIGHUP back while a file is written and renamed
// into place: Ctrl-C then lands after the rename (the complete file is
// there) or before the temporary exists, never in between with a partial
// temporary left behind. Process-wide: a signal mask is per thread, and the
// kernel delivers a process signal to any thread that does not block it
// (TBB's workers), so a handler records it instead, and the signal is
// raised again, to the previous disposition, when the last holder is done.
constexpr int kHeldSignals[] = {SIGINT, SIGTERM, SIGHUP};
volatile std::sig_atomic_t held_pending[3] = {0, 0, 0};

extern "C" void RecordHeldSignal(int signal) {
  for (int i = 0; i < 3; ++i)
    if (kHeldSignals[i] == signal) held_pending[i] = 1;
}

class TerminationSignalsHeld {
 public:
  TerminationSignalsHeld() {
    std::lock_guard<std::mutex> lock(Mutex());
    if (Depth()++ > 0) return;
    for (int i = 0; i < 3; ++i) {
      held_pending[i] = 0;
      struct sigaction record {};
      record.sa_handler = RecordHeldSignal;
      sigemptyset(&record.sa_mask);
      ::sigaction(kHeldSignals[i], &record, &Previous()[i]);
    }
  }
  ~TerminationSignalsHeld() {
    bool raise_now[3] = {false, false, false};
    {
      std::lock_guard<std::mutex> lock(Mutex());
      if (--Depth() > 0) return;
      for (int i = 0; i < 3; ++i) {
        ::sigaction(kHeldSignals[i], &Previous()[i], nullptr);
        raise_now[i] = held_pending[i] != 0;
        held_pending[i] = 0;
      }
    }
    for (int i = 0; i < 3; ++i)
      if (raise_now[i]) std::raise(kHeldSignals[i]);
  }
  TerminationSignalsHeld(const TerminationSignalsHeld&) = delete;
  TerminationSignalsHeld& operator=(const TerminationSignalsHeld&) = delete;

 private:
  static std::mutex& Mutex() {
    static std::mutex mu;
    return mu;
  }
  static int& Depth() {
    static int depth = 0;
    return depth;
  }
  static struct sigaction* Previous() {
    static struct sigaction previous[3];
    return previous;
  }
};
}  // namespace

Status WriteFileAtomicWith(const std::string& path, const std::function<Status(std::FILE* file)>& write) {
  const TerminationSignalsHeld held;
  static std::atomic<unsigned> counter{0};
  const std::string tmp = path + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return IoError(path + ": cannot create (" + std::strerror(errno) + ")");
  const Status written = write(f);
  const bool write_ok = written.ok() && std::fflush(f) == 0;
  const int saved_errno = errno;
  const bool close_ok = std::fclose(f) == 0;
  if (!write_ok || !close_ok) {
    std::remove(tmp.c_str());
    if (!written.ok()) return written;
    return IoError(path + ": write failed (" + std::strerror(write_ok ? errno : saved_errno) + ")");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    return IoError(path + ": cannot rename temporary file into place (" + std::strerror(e) + ")");
  }
  return Status::Ok();
}

Status WriteFileAtomic(const std::string& path, const std::string& bytes) {
  return WriteFileAtomicWith(path, [&](std::FILE* f) {
    const size_t written = bytes.empty() ? 0 : std::fwrite(bytes.data(), 1, bytes.size(), f);
    return written == bytes.size() ? Status::Ok() : IoError(path + ": write failed (" + std::strerror(errno) + ")");
  });
}

Status WriteFrame(const Frame& frame, const std::string& path, const WriteOptions& options) {
  AMRG_RETURN_IF_ERROR(CheckFrame(frame, path));
  std::string bytes = options.format == MeshFormat::kObj ? ObjText(frame, options) : PlyText(frame, options);
  if (EndsWithNoCase(path, ".gz")) {
    AMRG_ASSIGN_OR_RETURN(bytes, Gzip(bytes));
  }
  return WriteFileAtomic(path, bytes);
}

namespace {
void AppendMtlMaterial(std::string* s, const std::string& name, const std::string& texture_file_name) {
  *s += "newmtl " + name + "\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nd 1\nillum 1\n";
  if (!texture_file_name.empty()) *s += "map_Kd " + texture_file_name + "\n";
}
}  // namespace

Status WriteMtl(const std::string& path, const std::string& material_name, const std::string& texture_file_name) {
  std::string s = "# written by amrg\n";
  AppendMtlMaterial(&s, material_name, texture_file_name);
  return WriteFileAtomic(path, s);
}

Status WriteMtl(const std::string& path, const std::vector<Material>& materials) {
  std::string s = "# written by amrg\n";
  for (uint32_t i = 0; i < materials.size(); ++i) {
    if (i) s += "\n";
    AppendMtlMaterial(&s, MtlMaterialName(materials, i), FileName(materials[i].texture_path));
  }
  return WriteFileAtomic(path, s);
}

}  // namespace amrg

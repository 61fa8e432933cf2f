// Sequence input: the mesh files of a frames directory, in natural order.
#include <algorithm>
#include <filesystem>

#include "amrg/io.h"

namespace amrg {

namespace fs = std::filesystem;

namespace {

bool IsDigit(char c) { return c >= '0' && c <= '9'; }
char Lower(char c) { return c >= 'A' && c <= 'Z' ? char(c - 'A' + 'a') : c; }

}  // namespace

bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (IsDigit(a[i]) && IsDigit(b[j])) {
      size_t i0 = i, j0 = j;
      while (i0 < a.size() && a[i0] == '0') ++i0;
      while (j0 < b.size() && b[j0] == '0') ++j0;
      size_t i1 = i0, j1 = j0;
      while (i1 < a.size() && IsDigit(a[i1])) ++i1;
      while (j1 < b.size() && IsDigit(b[j1])) ++j1;
      // More significant digits = larger number; same length: compare digits.
      if (i1 - i0 != j1 - j0) return i1 - i0 < j1 - j0;
      const int c = a.compare(i0, i1 - i0, b, j0, j1 - j0);
      if (c != 0) return c < 0;
      i = i1;
      j = j1;
      continue;
    }
    const char ca = Lower(a[i]), cb = Lower(b[j]);
    if (ca != cb) return ca < cb;
    ++i;
    ++j;
  }
  if ((i < a.size()) != (j < b.size())) return i == a.size();  // prefix first
  return a < b;
}

StatusOr<std::vector<std::string>> ListFrames(const std::string& directory) {
  std::error_code ec;
  if (!fs::exists(directory, ec)) return NotFound(directory + ": no such directory");
  if (!fs::is_directory(directory, ec)) return InvalidArgument(directory + ": not a directory");
  std::vector<std::string> names;
  size_t obj = 0, ply = 0;
  fs::directory_iterator it(directory, ec);
  if (ec) return IoError(directory + ": cannot list (" + ec.message() + ")");
  for (const fs::directory_entry& e : it) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name[0] == '.') continue;  // hidden files, editors' temporaries
    StatusOr<MeshFormat> format = MeshFormatFromPath(name);
    if (!format.ok()) continue;  // not a mesh file: ignored
    std::error_code fec;
    if (!e.is_regular_file(fec)) continue;
    (*format == MeshFormat::kObj ? obj : ply)++;
    names.push_back(name);
  }
  if (names.empty()) {
    return InvalidData(directory + ": no mesh files (.obj, .ply, .obj.gz, .ply.gz)");
  }
  if (obj && ply) {
    return InvalidData(directory + ": mixes " + std::to_string(obj) + " OBJ and " + std::to_string(ply) +
                       " PLY files; a sequence has one format");
  }
  std::sort(names.begin(), names.end(), NaturalLess);
  std::vector<std::string> paths;
  paths.reserve(names.size());
  for (const std::string& n : names) paths.push_back((fs::path(directory) / n).string());
  return paths;
}

}  // namespace amrg

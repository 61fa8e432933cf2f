// Texture images. See include/amrg/texture.h.
//
// PNG and JPEG (nearly every texture) are inspected from their headers here;
// everything that needs pixels or another format goes to the OpenImageIO
// plugin (src/plugins/oiio_texture.cpp), opened on first use.
#include <dlfcn.h>
#include <stdlib.h>
#include <unistd.h>
#include <zlib.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <vector>

#include "amrg/io.h"
#include "amrg/texture.h"

#ifndef AMRG_PLUGIN_DIR
#define AMRG_PLUGIN_DIR ""
#endif

#ifdef AMRG_LEAK_CHECK_BEFORE_PLUGIN  // the sanitizer build (CMakeLists.txt)
#include <sanitizer/lsan_interface.h>
#endif

namespace amrg {
namespace {

constexpr char kPluginName[] = "libamrg_oiio.so";

uint32_t BigEndian32(const unsigned char* p) {
  return uint32_t{p[0]} << 24 | uint32_t{p[1]} << 16 | uint32_t{p[2]} << 8 | p[3];
}

// PNG: the signature, then IHDR first (width, height, bit depth, colour
// type), its CRC checked.
bool ParsePngHeader(const std::string& b, TextureInfo* info, std::string* why) {
  const auto* p = reinterpret_cast<const unsigned char*>(b.data());
  if (b.size() < 33 || std::memcmp(p + 12, "IHDR", 4) != 0 || BigEndian32(p + 8) != 13) {
    *why = "PNG without an IHDR chunk";
    return false;
  }
  if (crc32(crc32(0L, Z_NULL, 0), p + 12, 17) != BigEndian32(p + 29)) {
    *why = "PNG IHDR CRC mismatch";
    return false;
  }
  const uint32_t width = BigEndian32(p + 16), height = BigEndian32(p + 20);
  const int colour_type = p[25];
  static const int kChannels[7] = {1, 0, 3, 3, 2, 0, 4};  // grey, -, RGB, palette, grey+alpha, -, RGBA
  if (width == 0 || height == 0 || width > 0x7fffffffu || height > 0x7fffffffu || colour_type > 6 ||
      kChannels[colour_type] == 0) {
    *why = "PNG IHDR with an invalid size or colour type";
    return false;
  }
  info->width = static_cast<int>(width);
  info->height = static_cast<int>(height);
  info->channels = kChannels[colour_type];
  info->format = "png";
  return true;
}

// JPEG: markers from SOI up to the first start-of-frame (SOF0..SOF15 but
// DHT, JPG and DAC), which holds height, width and the component count.
bool ParseJpegHeader(const std::string& b, TextureInfo* info, std::string* why) {
  const auto* p = reinterpret_cast<const unsigned char*>(b.data());
  size_t at = 2;
  while (at + 4 <= b.size()) {
    if (p[at] != 0xff) break;
    const unsigned marker = p[at + 1];
    if (marker == 0xff) {  // fill byte
      ++at;
      continue;
    }
    if (marker == 0xd8 || (marker >= 0xd0 && marker <= 0xd7) || marker == 0x01) {  // no length
      at += 2;
      continue;
    }
    const size_t length = size_t{p[at + 2]} << 8 | p[at + 3];
    if (length < 2 || at + 2 + length > b.size()) break;
    const bool sof = marker >= 0xc0 && marker <= 0xcf && marker != 0xc4 && marker != 0xc8 && marker != 0xcc;
    if (sof) {
      if (length < 8) break;
      const unsigned char* s = p + at + 4;
      info->height = s[1] << 8 | s[2];
      info->width = s[3] << 8 | s[4];
      info->channels = s[5];
      info->format = "jpeg";
      if (info->width == 0 || info->height == 0 || info->channels == 0) {
        *why = "JPEG frame header with a zero size";
        return false;
      }
      return true;
    }
    if (marker == 0xda || marker == 0xd9) break;  // scan data or end before any frame header
    at += 2 + length;
  }
  *why = "JPEG without a readable frame header";
  return false;
}

// The plugin's entry points, resolved once. Where it is looked for, in
// order: $AMRG_PLUGIN_DIR, the running executable's directory, its
// ../lib/amrg, and the build tree's directory (AMRG_PLUGIN_DIR at compile time).
struct OiioPlugin {
  using Inspect = bool (*)(const std::string&, TextureInfo*, std::string*);
  using Transcode = bool (*)(const std::string&, int, std::string*, std::string*);
  Inspect inspect = nullptr;
  Transcode transcode = nullptr;
  std::string error;  // why it could not be loaded
};

const OiioPlugin& Plugin() {
  static OiioPlugin plugin;
  static std::once_flag once;
  std::call_once(once, [] {
    std::vector<std::filesystem::path> dirs;
    if (const char* env = std::getenv("AMRG_PLUGIN_DIR"); env && *env) dirs.emplace_back(env);
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (!ec) {
      dirs.push_back(exe.parent_path());
      dirs.push_back(exe.parent_path().parent_path() / "lib" / "amrg");
    }
    if (*AMRG_PLUGIN_DIR) dirs.emplace_back(AMRG_PLUGIN_DIR);
    std::string tried;
    for (const std::filesystem::path& dir : dirs) {
      const std::string path = (dir / kPluginName).string();
      if (!std::filesystem::exists(path, ec)) {
        tried += (tried.empty() ? "" : ", ") + path;
        continue;
      }
#ifdef AMRG_LEAK_CHECK_BEFORE_PLUGIN
      // LeakSanitizer crashes scanning a process with OpenImageIO opened: this
      // process's one leak check runs now (a leak so far still fails it), and
      // none at exit; AddressSanitizer and UBSan stay on.
      __lsan_do_leak_check();
#endif
      void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (!handle) {
        plugin.error = std::string("cannot load ") + path + ": " + ::dlerror();
        return;
      }
      plugin.inspect = reinterpret_cast<OiioPlugin::Inspect>(::dlsym(handle, "amrg_oiio_inspect"));
      plugin.transcode = reinterpret_cast<OiioPlugin::Transcode>(::dlsym(handle, "amrg_oiio_transcode_jpeg"));
      if (!plugin.inspect || !plugin.transcode) plugin.error = path + " lacks amrg's entry points";
      return;
    }
    plugin.error = std::string(kPluginName) + " (OpenImageIO) not found (looked for " + tried +
                   "; set AMRG_PLUGIN_DIR)";
  });
  return plugin;
}

StatusOr<const OiioPlugin*> LoadedPlugin(const std::string& what) {
  const OiioPlugin& plugin = Plugin();
  if (!plugin.error.empty()) return Unsupported(what + " needs OpenImageIO: " + plugin.error);
  return &plugin;
}

void PutBigEndian32(std::string& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<char>((v >> s) & 0xff));
}

void PutPngChunk(std::string& out, const char type[4], const std::string& data) {
  PutBigEndian32(out, static_cast<uint32_t>(data.size()));
  const size_t start = out.size();
  out.append(type, 4);
  out += data;
  PutBigEndian32(out, static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0),
                                                 reinterpret_cast<const Bytef*>(out.data() + start),
                                                 static_cast<uInt>(out.size() - start))));
}

}  // namespace

StatusOr<TextureInfo> InspectTexture(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    return InvalidData("texture " + path + ": not a readable image (not a file)");
  std::ifstream file(path, std::ios::binary);
  std::string head(64 * 1024, '\0');  // a JPEG's frame header follows its EXIF/ICC segments
  file.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(file.gcount()));
  if (!file.good() && !file.eof()) return InvalidData("texture " + path + ": not a readable image (cannot read)");
  TextureInfo info;
  std::string why;
  const bool png = head.size() >= 8 && std::memcmp(head.data(), "\x89PNG\r\n\x1a\n", 8) == 0;
  const bool jpeg = head.size() >= 3 && std::memcmp(head.data(), "\xff\xd8\xff", 3) == 0;
  if (png) {
    if (!ParsePngHeader(head, &info, &why)) return InvalidData("texture " + path + ": not a readable image (" + why + ")");
    return info;
  }
  // A JPEG whose frame header lies beyond the first 64 KB: OpenImageIO decides.
  if (jpeg && ParseJpegHeader(head, &info, &why)) return info;
  AMRG_ASSIGN_OR_RETURN(const OiioPlugin* plugin, LoadedPlugin("texture " + path));
  std::string error;
  if (!plugin->inspect(path, &info, &error))
    return InvalidData("texture " + path + ": not a readable image (" + (why.empty() ? error : why) + ")");
  if (info.width <= 0 || info.height <= 0) return InvalidData("texture " + path + ": empty image");
  return info;
}

StatusOr<std::string> TranscodeTextureToJpeg(const std::string& path, int quality) {
  if (quality < 1 || quality > 100) return InvalidArgument("texture quality must be in 1..100");
  AMRG_ASSIGN_OR_RETURN(const OiioPlugin* plugin, LoadedPlugin("transcoding texture " + path));
  std::string jpeg, error;
  if (!plugin->transcode(path, quality, &jpeg, &error)) return InvalidData("texture " + path + ": " + error);
  return jpeg;
}

StatusOr<std::string> TranscodeTextureBytesToJpeg(const std::string& bytes, const std::string& file_name,
                                                  int quality) {
  // OpenImageIO reads files: stage the bytes under a temporary name that
  // keeps the extension (it picks the reader by it).
  const std::string ext = std::filesystem::path(file_name).extension().string();
  std::string path = (std::filesystem::temp_directory_path() / ("amrg-texture-XXXXXX" + ext)).string();
  const int fd = ::mkstemps(path.data(), static_cast<int>(ext.size()));
  if (fd < 0) return IoError("cannot create a temporary file for texture " + file_name);
  const bool written = ::write(fd, bytes.data(), bytes.size()) == static_cast<ssize_t>(bytes.size());
  ::close(fd);
  StatusOr<std::string> jpeg =
      written ? TranscodeTextureToJpeg(path, quality) : StatusOr<std::string>(IoError("cannot write " + path));
  std::remove(path.c_str());
  if (!jpeg.ok()) return Status(jpeg.status().code(), "texture " + file_name + ": " + jpeg.status().message());
  return jpeg;
}

StatusOr<std::string> EncodePng(int width, int height, const std::vector<uint8_t>& rgb) {
  if (width <= 0 || height <= 0 || rgb.size() != size_t(width) * size_t(height) * 3)
    return InvalidArgument("EncodePng: " + std::to_string(rgb.size()) + " bytes for " + std::to_string(width) + "x" +
                           std::to_string(height) + " RGB");
  std::string raw;  // each row: filter type 0, then the row
  raw.reserve((size_t(width) * 3 + 1) * size_t(height));
  for (int y = 0; y < height; ++y) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(rgb.data()) + size_t(y) * width * 3, size_t(width) * 3);
  }
  uLongf packed_size = compressBound(static_cast<uLong>(raw.size()));
  std::string packed(packed_size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size, reinterpret_cast<const Bytef*>(raw.data()),
                static_cast<uLong>(raw.size()), Z_BEST_COMPRESSION) != Z_OK)
    return Internal("EncodePng: zlib failed");
  packed.resize(packed_size);
  std::string ihdr;
  PutBigEndian32(ihdr, static_cast<uint32_t>(width));
  PutBigEndian32(ihdr, static_cast<uint32_t>(height));
  ihdr += std::string("\x08\x02\x00\x00\x00", 5);  // 8 bits, RGB, deflate, no filter method, no interlace
  std::string out("\x89PNG\r\n\x1a\n", 8);
  PutPngChunk(out, "IHDR", ihdr);
  PutPngChunk(out, "IDAT", packed);
  PutPngChunk(out, "IEND", "");
  return out;
}

}  // namespace amrg

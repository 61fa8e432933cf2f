// Texture images through OpenImageIO. See include/amrg/texture.h.
#include <OpenImageIO/imageio.h>
#include <stdlib.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <vector>

#include "amrg/io.h"
#include "amrg/texture.h"

namespace amrg {

StatusOr<TextureInfo> InspectTexture(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) return InvalidData("texture " + path + ": not a readable image (" + OIIO::geterror() + ")");
  const OIIO::ImageSpec& spec = in->spec();
  TextureInfo info;
  info.width = spec.width;
  info.height = spec.height;
  info.channels = spec.nchannels;
  info.format = in->format_name();
  in->close();
  if (info.width <= 0 || info.height <= 0) return InvalidData("texture " + path + ": empty image");
  return info;
}

StatusOr<std::string> TranscodeTextureToJpeg(const std::string& path, int quality) {
  if (quality < 1 || quality > 100) return InvalidArgument("texture quality must be in 1..100");
  auto in = OIIO::ImageInput::open(path);
  if (!in) return InvalidData("texture " + path + ": not a readable image (" + OIIO::geterror() + ")");
  const OIIO::ImageSpec& src = in->spec();
  const int channels = std::min(src.nchannels, 3);
  std::vector<unsigned char> pixels(static_cast<size_t>(src.width) * src.height * src.nchannels);
  if (!in->read_image(0, 0, 0, src.nchannels, OIIO::TypeDesc::UINT8, pixels.data()))
    return InvalidData("texture " + path + ": cannot decode (" + in->geterror() + ")");
  in->close();
  const std::string tmp = (std::filesystem::temp_directory_path() /
                           ("amrg_texture_" + std::to_string(::getpid()) + ".jpg")).string();
  auto out = OIIO::ImageOutput::create("jpeg");
  if (!out) return Internal("OpenImageIO has no JPEG writer");
  OIIO::ImageSpec spec(src.width, src.height, channels, OIIO::TypeDesc::UINT8);
  spec.attribute("CompressionQuality", quality);
  spec.attribute("Compression", "jpeg:" + std::to_string(quality));
  if (!out->open(tmp, spec)) return IoError("cannot write " + tmp + ": " + out->geterror());
  const OIIO::stride_t xstride = src.nchannels;  // drop alpha: read only the first 3 channels
  const bool ok = out->write_image(OIIO::TypeDesc::UINT8, pixels.data(), xstride);
  out->close();
  if (!ok) {
    std::remove(tmp.c_str());
    return IoError("cannot encode JPEG: " + out->geterror());
  }
  auto bytes = ReadFileMaybeGzip(tmp);
  std::remove(tmp.c_str());
  return bytes;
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

}  // namespace amrg

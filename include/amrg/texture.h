// The texture image: checked and measured, stored as given or transcoded to
// JPEG. PNG and JPEG headers are read here; pixels and other formats go
// through OpenImageIO, in a plugin (libamrg_oiio.so) opened on first use, so
// that a run that needs neither never loads its ~265 shared libraries.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "amrg/status.h"

namespace amrg {

struct TextureInfo {
  int width = 0, height = 0, channels = 0;
  std::string format;  // OpenImageIO's format name, e.g. "jpeg", "png"
};

// The image's size and format from its header (PNG, JPEG; other formats
// through OpenImageIO); InvalidData if it is not a readable image,
// Unsupported if it needs OpenImageIO and the plugin cannot be loaded.
StatusOr<TextureInfo> InspectTexture(const std::string& path);

// Re-encodes the image as JPEG at `quality` (1..100); returns the JPEG bytes.
StatusOr<std::string> TranscodeTextureToJpeg(const std::string& path, int quality);

// The same for an image file's bytes; `file_name`'s extension tells
// OpenImageIO the format (e.g. "skin.tga").
StatusOr<std::string> TranscodeTextureBytesToJpeg(const std::string& bytes, const std::string& file_name,
                                                  int quality);

// An 8-bit RGB image (rows top to bottom) as PNG bytes (zlib only).
StatusOr<std::string> EncodePng(int width, int height, const std::vector<uint8_t>& rgb);

}  // namespace amrg

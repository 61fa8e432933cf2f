// The texture image: checked and measured through OpenImageIO, stored as
// given or transcoded to JPEG.
#pragma once

#include <string>

#include "amrg/status.h"

namespace amrg {

struct TextureInfo {
  int width = 0, height = 0, channels = 0;
  std::string format;  // OpenImageIO's format name, e.g. "jpeg", "png"
};

// Opens the image file with OpenImageIO; InvalidData if it is not a readable image.
StatusOr<TextureInfo> InspectTexture(const std::string& path);

// Re-encodes the image as JPEG at `quality` (1..100); returns the JPEG bytes.
StatusOr<std::string> TranscodeTextureToJpeg(const std::string& path, int quality);

// The same for an image file's bytes; `file_name`'s extension tells
// OpenImageIO the format (e.g. "skin.tga").
StatusOr<std::string> TranscodeTextureBytesToJpeg(const std::string& bytes, const std::string& file_name,
                                                  int quality);

}  // namespace amrg

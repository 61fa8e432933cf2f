// The OpenImageIO plugin (libamrg_oiio.so): what amrg needs of OpenImageIO,
// behind a small C entry point that src/io_texture.cpp opens with dlopen the
// first time a run needs it. OpenImageIO's dependency tree (about 265 shared
// libraries on Debian 12) costs a process about 0.4 s and 125 MB to load, so
// no tool links it: a run that reads no texture in another format than PNG
// or JPEG and transcodes nothing never loads it.
//
// The plugin is built from this tree with the same compiler, so the entry
// points take C++ types; the C names only make dlsym simple.
#include <OpenImageIO/imageio.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "amrg/texture.h"

extern "C" {

// Fills `info` from the image's header; false with `error` set if it is not
// a readable image.
bool amrg_oiio_inspect(const std::string& path, amrg::TextureInfo* info, std::string* error) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) {
    *error = OIIO::geterror();
    return false;
  }
  const OIIO::ImageSpec& spec = in->spec();
  info->width = spec.width;
  info->height = spec.height;
  info->channels = spec.nchannels;
  info->format = in->format_name();
  in->close();
  return true;
}

// The image at `path` re-encoded as JPEG at `quality` (1..100), alpha
// dropped. false with `error` set when it cannot be read or written.
bool amrg_oiio_transcode_jpeg(const std::string& path, int quality, std::string* jpeg, std::string* error) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) {
    *error = "not a readable image (" + OIIO::geterror() + ")";
    return false;
  }
  const OIIO::ImageSpec& src = in->spec();
  const int channels = std::min(src.nchannels, 3);
  std::vector<unsigned char> pixels(static_cast<size_t>(src.width) * src.height * src.nchannels);
  if (!in->read_image(0, 0, 0, src.nchannels, OIIO::TypeDesc::UINT8, pixels.data())) {
    *error = "cannot decode (" + in->geterror() + ")";
    return false;
  }
  in->close();
  const std::string tmp = (std::filesystem::temp_directory_path() /
                           ("amrg_texture_" + std::to_string(::getpid()) + ".jpg")).string();
  auto out = OIIO::ImageOutput::create("jpeg");
  if (!out) {
    *error = "OpenImageIO has no JPEG writer";
    return false;
  }
  OIIO::ImageSpec spec(src.width, src.height, channels, OIIO::TypeDesc::UINT8);
  spec.attribute("CompressionQuality", quality);
  spec.attribute("Compression", "jpeg:" + std::to_string(quality));
  if (!out->open(tmp, spec)) {
    *error = "cannot write " + tmp + ": " + out->geterror();
    return false;
  }
  const OIIO::stride_t xstride = src.nchannels;  // drop alpha: read only the first 3 channels
  const bool ok = out->write_image(OIIO::TypeDesc::UINT8, pixels.data(), xstride);
  out->close();
  if (ok) {
    std::ifstream file(tmp, std::ios::binary);
    jpeg->assign(std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>());
  }
  std::remove(tmp.c_str());
  if (!ok || jpeg->empty()) {
    *error = "cannot encode JPEG: " + out->geterror();
    return false;
  }
  return true;
}

}  // extern "C"

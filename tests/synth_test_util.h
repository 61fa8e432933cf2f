// Generated sequences written as OBJ frames, for the tests that encode a
// directory.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "amrg/io.h"
#include "amrg/status.h"
#include "amrg/synth.h"

namespace amrg::test {

// The generated figure (seed 1), tessellated anew in every frame, about
// `triangles` triangles: frame_0000.obj … in `dir` (created); the frames
// as written.
inline StatusOr<std::vector<Frame>> WriteRemeshedFigure(int frames, uint32_t triangles, const std::string& dir) {
  SynthOptions options;
  options.frames = frames;
  options.triangles = triangles;
  options.remesh = true;
  AMRG_ASSIGN_OR_RETURN(std::vector<Frame> seq, MakeFigureSequence(options));
  std::filesystem::create_directories(dir);
  for (size_t t = 0; t < seq.size(); ++t) {
    char name[64];
    std::snprintf(name, sizeof name, "/frame_%04zu.obj", t);
    AMRG_RETURN_IF_ERROR(WriteFrame(seq[t], dir + name, WriteOptions{}));
  }
  return seq;
}

}  // namespace amrg::test

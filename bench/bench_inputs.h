// The frames the benchmarks run on: a generated 20k-triangle star figure
// ("star_20k") or frame 0 of a sequence under ../shared/data (by name).
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "amrg/io.h"
#include "amrg/shapes.h"

namespace amrg::bench {

// Empty when the shared sequence is not there or does not read.
inline std::optional<Frame> LoadBenchFrame(const std::string& name) {
  if (name == "star_20k") return MakeStarFigure(5);
  const std::string path = std::string(AMRG_SHARED_DATA_DIR) + "/" + name + "/frame_0000.obj.gz";
  if (!std::filesystem::exists(path)) return std::nullopt;
  auto read = ReadFrame(path);
  if (!read.ok()) return std::nullopt;
  return std::move(read).value();
}

}  // namespace amrg::bench

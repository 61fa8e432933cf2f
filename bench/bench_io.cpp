// Frame reading (issue 12: a 20k-triangle plain OBJ parsed in <= 8 ms, as
// fast as Draco's reader): parsing from memory, reading a plain file, and
// the cleaning pass that follows every read, on frame 0 of the shared samba
// sequence (decompressed once into a temporary file) and on a generated
// 20k-triangle figure. Run:
//   build/bench_io --benchmark_out=io.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <string>

#include "amrg/clean.h"
#include "amrg/io.h"
#include "amrg/shapes.h"
#include "bench_inputs.h"
#include "frame_topology.h"

namespace {

using namespace amrg;

// The plain OBJ text of each input, and a file holding it.
struct Input {
  std::string text;
  std::string path;
};

const Input* Load(const std::string& name) {
  static std::map<std::string, Input> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return &it->second;
  std::optional<Frame> loaded = bench::LoadBenchFrame(name);
  if (!loaded) return nullptr;
  Frame& frame = *loaded;
  const std::string dir = (std::filesystem::temp_directory_path() / "amrg_bench_io").string();
  std::filesystem::create_directories(dir);
  const std::string file = dir + "/" + name + ".obj";
  std::filesystem::remove(file);
  // Written by our writer: the same vertices and faces, without the source
  // file's texture (a missing map_Kd would only add a warning per read).
  frame.texture_path.clear();
  frame.materials.clear();
  frame.triangle_materials.clear();
  if (!WriteFrame(frame, file, WriteOptions{}).ok()) return nullptr;
  auto text = ReadFileMaybeGzip(file);
  if (!text.ok()) return nullptr;
  return &cache.emplace(name, Input{std::move(text).value(), file}).first->second;
}

void BM_ParseObj(benchmark::State& state, const std::string& name) {
  const Input* in = Load(name);
  if (!in) return state.SkipWithError("input not available");
  size_t triangles = 0;
  for (auto _ : state) {
    auto frame = ParseFrame(in->text, in->path);
    if (!frame.ok()) return state.SkipWithError(frame.status().message().c_str());
    triangles = frame->triangles.size();
    benchmark::DoNotOptimize(frame);
  }
  state.counters["triangles"] = static_cast<double>(triangles);
  state.counters["bytes"] = static_cast<double>(in->text.size());
}

void BM_ReadObjFile(benchmark::State& state, const std::string& name) {
  const Input* in = Load(name);
  if (!in) return state.SkipWithError("input not available");
  for (auto _ : state) benchmark::DoNotOptimize(ReadFrame(in->path));
}

void BM_ReadAndClean(benchmark::State& state, const std::string& name) {
  const Input* in = Load(name);
  if (!in) return state.SkipWithError("input not available");
  for (auto _ : state) {
    auto frame = ReadFrame(in->path);
    if (!frame.ok()) return state.SkipWithError(frame.status().message().c_str());
    benchmark::DoNotOptimize(CleanFrame(*frame));
  }
}

// The topology stage alone (src/frame_topology.h): the oriented-manifold
// shortcut against OpenMesh's importer, which every read ran before.
void BM_Topology(benchmark::State& state, const std::string& name) {
  const Input* in = Load(name);
  if (!in) return state.SkipWithError("input not available");
  auto frame = ParseFrame(in->text, in->path);
  if (!frame.ok()) return state.SkipWithError(frame.status().message().c_str());
  const bool shortcut = state.range(0) == 1;
  for (auto _ : state) {
    std::vector<Triangle> triangles = frame->triangles;
    auto split = shortcut ? SplitNonManifoldFaces(frame->positions.size(), triangles, name)
                          : SplitFacesThroughOpenMesh(frame->positions.size(), triangles, name);
    benchmark::DoNotOptimize(split);
  }
  state.SetLabel(shortcut ? "shortcut" : "openmesh");
}

int RegisterAll() {
  for (const char* name : {"samba", "star_20k"}) {
    benchmark::RegisterBenchmark((std::string("ParseObj/") + name).c_str(), BM_ParseObj, std::string(name))
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((std::string("ReadObjFile/") + name).c_str(), BM_ReadObjFile, std::string(name))
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((std::string("ReadAndClean/") + name).c_str(), BM_ReadAndClean, std::string(name))
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((std::string("Topology/") + name).c_str(), BM_Topology, std::string(name))
        ->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
  }
  return 0;
}
const int kRegistered = RegisterAll();

}  // namespace

BENCHMARK_MAIN();

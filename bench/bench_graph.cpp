// μ and Reeb graph construction (issue 2's speed target: μ + graph <= 100 ms
// for 20k triangles on one core). Run:
//   build/bench_graph --benchmark_out=graph.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <string>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/reeb_graph.h"
#include "amrg/shapes.h"
#include "bench_inputs.h"

namespace {

using namespace amrg;

// Inputs: a generated 20k-triangle figure and frame 0 of each shared sequence.
const CleanMesh* Input(const std::string& name) {
  static std::map<std::string, CleanMesh> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return &it->second;
  const std::optional<Frame> frame = bench::LoadBenchFrame(name);
  if (!frame) return nullptr;
  auto clean = CleanFrame(*frame);
  if (!clean.ok()) return nullptr;
  return &cache.emplace(name, std::move(clean).value()).first->second;
}

void BM_Mu(benchmark::State& state, const std::string& name) {
  const CleanMesh* mesh = Input(name);
  if (!mesh) return state.SkipWithError("input not available");
  MuOptions options;
  options.threads = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(ComputeMu(*mesh, options));
  state.counters["triangles"] = static_cast<double>(mesh->triangles.size());
  state.counters["K"] = options.base_points;
}

void BM_MuAndGraph(benchmark::State& state, const std::string& name) {
  const CleanMesh* mesh = Input(name);
  if (!mesh) return state.SkipWithError("input not available");
  MuOptions options;
  options.threads = static_cast<int>(state.range(0));
  ReebOptions reeb;
  reeb.levels = 4;
  for (auto _ : state) {
    auto mu = ComputeMu(*mesh, options);
    benchmark::DoNotOptimize(BuildReebGraph(*mesh, *mu, reeb));
  }
  state.counters["triangles"] = static_cast<double>(mesh->triangles.size());
  state.counters["K"] = options.base_points;
  state.counters["R"] = reeb.levels;
}

void BM_Graph(benchmark::State& state, const std::string& name) {
  const CleanMesh* mesh = Input(name);
  if (!mesh) return state.SkipWithError("input not available");
  const auto mu = ComputeMu(*mesh, {});
  ReebOptions reeb;
  reeb.levels = 4;
  for (auto _ : state) benchmark::DoNotOptimize(BuildReebGraph(*mesh, *mu, reeb));
}

// Stage 1b alone: the frame as read, welded and cleaned (CleanFrame; every
// frame of an encode and every binding a decoder derives).
void BM_Clean(benchmark::State& state, const std::string& name) {
  static std::map<std::string, Frame> frames;
  if (!frames.count(name)) {
    const std::optional<Frame> frame = bench::LoadBenchFrame(name);
    if (!frame) return state.SkipWithError("input not available");
    frames.emplace(name, *frame);
  }
  const Frame& frame = frames.at(name);
  for (auto _ : state) benchmark::DoNotOptimize(CleanFrame(frame));
  state.counters["triangles"] = static_cast<double>(frame.triangles.size());
}

const char* const kInputs[] = {"star_20k", "samba", "samba_tvm", "cesiumman_walk", "cesiumman_walk_tvm"};

int RegisterAll() {
  for (const char* name : kInputs) {
    benchmark::RegisterBenchmark((std::string("Mu/") + name).c_str(), BM_Mu, std::string(name))
        ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((std::string("MuAndGraph/") + name).c_str(), BM_MuAndGraph, std::string(name))
        ->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((std::string("Graph/") + name).c_str(), BM_Graph, std::string(name))
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark((std::string("Clean/") + name).c_str(), BM_Clean, std::string(name))
        ->Unit(benchmark::kMillisecond);
  }
  return 0;
}
const int kRegistered = RegisterAll();

}  // namespace

BENCHMARK_MAIN();

// Matching + tracking per frame at R = 4 (issue 3's speed target: <= 5 ms per
// frame on top of μ and graph construction, which are built beforehand and
// not timed). Run:
//   build/bench_tracking --benchmark_out=tracking.json --benchmark_out_format=json
// Counters: ms_per_frame (wall), match_ms and refine_ms per frame (the
// tracker's own split), nodes, vertices.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "amrg/clean.h"
#include "amrg/geodesic.h"
#include "amrg/io.h"
#include "amrg/matching.h"
#include "amrg/reeb_graph.h"
#include "amrg/synth.h"
#include "amrg/tracking.h"

namespace {

using namespace amrg;

constexpr int kFrames = 20;

struct PreparedFrame {
  CleanMesh mesh;
  MuField mu;
  ReebGraph graph;
};

// The first kFrames frames of a shared sequence (or the generated figure),
// cleaned, with μ and the R = 4 graph. nullptr when not available.
const std::vector<PreparedFrame>* Input(const std::string& name) {
  static std::map<std::string, std::unique_ptr<std::vector<PreparedFrame>>> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second.get();
  auto frames = std::make_unique<std::vector<PreparedFrame>>();
  std::vector<Frame> raw;
  if (name == "figure_remesh") {
    SynthOptions options;
    options.frames = kFrames;
    options.triangles = 10000;
    options.remesh = true;
    auto seq = MakeFigureSequence(options);
    if (!seq.ok()) return nullptr;
    raw = std::move(seq).value();
  } else {
    const std::string dir = std::string(AMRG_SHARED_DATA_DIR) + "/" + name;
    if (!std::filesystem::is_directory(dir)) return nullptr;
    auto list = ListFrames(dir);
    if (!list.ok()) return nullptr;
    for (int t = 0; t < kFrames && t < static_cast<int>(list->size()); ++t) {
      auto frame = ReadFrame((*list)[t]);
      if (!frame.ok()) return nullptr;
      raw.push_back(std::move(frame).value());
    }
  }
  for (const Frame& frame : raw) {
    PreparedFrame p;
    auto mesh = CleanFrame(frame);
    if (!mesh.ok()) return nullptr;
    p.mesh = std::move(mesh).value();
    auto mu = ComputeMu(p.mesh);
    if (!mu.ok()) return nullptr;
    p.mu = std::move(mu).value();
    auto graph = BuildReebGraph(p.mesh, p.mu, {});
    if (!graph.ok()) return nullptr;
    p.graph = std::move(graph).value();
    frames->push_back(std::move(p));
  }
  return cache.emplace(name, std::move(frames)).first->second.get();
}

void BM_Track(benchmark::State& state, const std::string& name, bool refine) {
  const auto* frames = Input(name);
  if (!frames) return state.SkipWithError("input not available");
  TrackerOptions options;
  options.refine = refine;
  double match_ms = 0, refine_ms = 0;
  size_t pushed = 0;
  for (auto _ : state) {
    Tracker tracker(options);
    for (size_t t = 0; t < frames->size(); ++t) {
      const PreparedFrame& f = (*frames)[t];
      if (!tracker.Push(static_cast<int>(t), f.mesh, f.mu, f.graph).ok()) return state.SkipWithError("push failed");
    }
    match_ms += tracker.stats().match_ms;
    refine_ms += tracker.stats().refine_ms;
    pushed += frames->size() - 1;  // the base frame is not matched
    benchmark::DoNotOptimize(tracker.Finish());
  }
  state.counters["ms_per_frame"] =
      benchmark::Counter(static_cast<double>(frames->size()) * 1e-3, benchmark::Counter::kIsIterationInvariantRate |
                                                                         benchmark::Counter::kInvert);
  state.counters["match_ms"] = pushed ? match_ms / pushed : 0.0;
  state.counters["refine_ms"] = pushed ? refine_ms / pushed : 0.0;
  state.counters["nodes"] = static_cast<double>(frames->front().graph.finest().nodes.size());
  state.counters["vertices"] = static_cast<double>(frames->front().mesh.positions.size());
}

void BM_Match(benchmark::State& state, const std::string& name) {
  const auto* frames = Input(name);
  if (!frames || frames->size() < 2) return state.SkipWithError("input not available");
  for (auto _ : state) benchmark::DoNotOptimize(MatchGraphs((*frames)[0].graph, (*frames)[1].graph));
}

const char* const kInputs[] = {"samba", "samba_tvm", "cesiumman_walk", "cesiumman_walk_tvm", "figure_remesh"};

int RegisterAll() {
  for (const char* name : kInputs) {
    benchmark::RegisterBenchmark((std::string("Track/") + name).c_str(), BM_Track, std::string(name), true)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((std::string("TrackNoRefine/") + name).c_str(), BM_Track, std::string(name), false)
        ->Unit(benchmark::kMillisecond)->UseRealTime();
    benchmark::RegisterBenchmark((std::string("Match/") + name).c_str(), BM_Match, std::string(name))
        ->Unit(benchmark::kMicrosecond)->UseRealTime();
  }
  return 0;
}
const int kRegistered = RegisterAll();

}  // namespace

BENCHMARK_MAIN();

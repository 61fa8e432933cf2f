// Container-layer benchmarks: base mesh encode/decode on samba frame 0 (or a
// generated sphere when the shared data is absent), Draco edgebreaker (arg 0)
// and the own exact layout (arg 1, consistent segments' base mesh), track
// coder throughput, whole-container write/read.
//
//   ./bench_codec --benchmark_out=codec.json --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>

#include "amrg/container.h"
#include "amrg/io.h"
#include "amrg/shapes.h"

namespace {

using namespace amrg;

const Frame& BaseFrame() {
  static const Frame frame = [] {
    const std::string path = std::string(AMRG_SHARED_DATA_DIR) + "/samba/frame_0000.obj.gz";
    if (std::filesystem::exists(path)) {
      auto f = ReadFrame(path);
      if (f.ok()) return std::move(f).value();
    }
    return MakeIcosphere(5);  // 20480 triangles
  }();
  return frame;
}

NodeTracks SmoothTracks(uint32_t nodes, uint32_t frames) {
  NodeTracks t;
  t.node_count = nodes;
  t.frame_count = frames;
  t.step = DefaultTrackStep(2.0);
  for (uint32_t f = 0; f < frames; ++f) {
    for (uint32_t n = 0; n < nodes; ++n) {
      const double ph = 0.37 * n, time = f / 30.0;
      t.positions.emplace_back(0.4 * time + 0.2 * std::cos(ph) + 0.1 * std::sin(6.28 * time + ph),
                               1.0 + 0.5 * std::sin(ph) + 0.05 * std::sin(6.28 * time + 2 * ph),
                               0.1 * std::cos(3 * ph) + 0.08 * std::cos(6.28 * time + ph));
      t.rotations.push_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.5 * std::sin(6.28 * time + ph),
                                                                 Vec3(std::cos(ph), std::sin(ph), 0.3).normalized())));
      t.status.push_back(TrackStatus::kMatched);
    }
  }
  return t;
}

BaseMeshOptions BaseMeshBenchOptions(int64_t exact_layout) {
  BaseMeshOptions o;
  o.exact_layout = exact_layout != 0;
  o.keep_uvs = !o.exact_layout;  // an exact layout's UVs go to CUVS
  return o;
}

void BM_BaseMeshEncode(benchmark::State& state) {
  const Frame& frame = BaseFrame();
  const BaseMeshOptions options = BaseMeshBenchOptions(state.range(0));
  size_t bytes = 0;
  for (auto _ : state) {
    auto e = EncodeBaseMesh(frame, options);
    if (!e.ok()) state.SkipWithError(e.status().message().c_str());
    bytes = e->size();
    benchmark::DoNotOptimize(bytes);
  }
  state.counters["triangles"] = static_cast<double>(frame.triangles.size());
  state.counters["bytes"] = static_cast<double>(bytes);
  state.counters["tri/s"] = benchmark::Counter(static_cast<double>(frame.triangles.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BaseMeshEncode)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_BaseMeshDecode(benchmark::State& state) {
  const Frame& frame = BaseFrame();
  auto bytes = EncodeBaseMesh(frame, BaseMeshBenchOptions(state.range(0)));
  if (!bytes.ok()) {
    state.SkipWithError(bytes.status().message().c_str());
    return;
  }
  for (auto _ : state) {
    auto d = DecodeBaseMesh(*bytes);
    benchmark::DoNotOptimize(d);
  }
  state.counters["tri/s"] = benchmark::Counter(static_cast<double>(frame.triangles.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_BaseMeshDecode)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_TrackEncode(benchmark::State& state) {
  NodeTracks t = SmoothTracks(static_cast<uint32_t>(state.range(0)), 60);
  if (!state.range(1)) t.rotations.clear();
  size_t bytes = 0;
  for (auto _ : state) {
    auto e = EncodeTracks(t);
    bytes = e->size();
    benchmark::DoNotOptimize(bytes);
  }
  const double node_frames = static_cast<double>(t.node_count) * t.frame_count;
  state.counters["node-frames/s"] = benchmark::Counter(node_frames, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["bits/coord"] = 8.0 * bytes / (3.0 * node_frames);
}
BENCHMARK(BM_TrackEncode)->Args({200, 0})->Args({200, 1})->Args({2000, 1})->Unit(benchmark::kMillisecond);

void BM_TrackDecode(benchmark::State& state) {
  NodeTracks t = SmoothTracks(static_cast<uint32_t>(state.range(0)), 60);
  if (!state.range(1)) t.rotations.clear();
  const std::string bytes = *EncodeTracks(t);
  for (auto _ : state) {
    auto d = DecodeTracks(bytes);
    benchmark::DoNotOptimize(d);
  }
  const double node_frames = static_cast<double>(t.node_count) * t.frame_count;
  state.counters["node-frames/s"] = benchmark::Counter(node_frames, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_TrackDecode)->Args({200, 0})->Args({200, 1})->Args({2000, 1})->Unit(benchmark::kMillisecond);

void BM_ContainerReadWrite(benchmark::State& state) {
  EncodedSequence s;
  s.frame_count = 60;
  EncodedSegment g;
  g.frame_count = 60;
  g.base_mesh = *EncodeBaseMeshCanonical(BaseFrame());
  g.graph.nodes.resize(200);
  g.tracks = *QuantizeTracks(SmoothTracks(200, 60));
  s.segments.push_back(std::move(g));
  const std::string bytes = *WriteContainer(s);
  for (auto _ : state) {
    if (state.range(0)) {
      auto w = WriteContainer(s);
      benchmark::DoNotOptimize(w);
    } else {
      auto r = ReadContainer(bytes);
      benchmark::DoNotOptimize(r);
    }
  }
  state.counters["bytes"] = static_cast<double>(bytes.size());
  state.SetLabel(state.range(0) ? "write" : "read");
}
BENCHMARK(BM_ContainerReadWrite)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

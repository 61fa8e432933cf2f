// End to end: encode ms per frame, decode-to-memory frames per second (a
// frame of a bound sequence, and whole files), and the glTF export (whole
// sequence) on a generated 20k-triangle sequence (issues 4 and 11's speed
// targets). Run:
//   build/bench_pipeline --benchmark_out=pipeline.json --benchmark_out_format=json
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <filesystem>
#include <map>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "amrg/gltf.h"
#include "amrg/io.h"
#include "amrg/synth.h"

namespace {

using namespace amrg;
constexpr int kFrames = 10;

// The generated sequence, written once to a temporary directory.
const std::string& FramesDir() {
  static const std::string dir = [] {
    const std::string d = (std::filesystem::temp_directory_path() / "amrg_bench_pipeline").string();
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    SynthOptions options;
    options.frames = kFrames;
    options.triangles = 20000;
    auto seq = MakeFigureSequence(options);
    for (size_t t = 0; seq.ok() && t < seq->size(); ++t) {
      char name[64];
      std::snprintf(name, sizeof name, "/frame_%04zu.obj", t);
      (void)WriteFrame((*seq)[t], d + name, WriteOptions{});
    }
    return d;
  }();
  return dir;
}

// The sequence encoded once and bound, as a decoder holds it.
const EncodedSequence& BoundSequence() {
  static const EncodedSequence seq = [] {
    auto s = EncodeFrames(FramesDir(), EncoderOptions{});
    (void)BindSegments(*s);
    return std::move(s).value();
  }();
  return seq;
}

void BM_EncodePerFrame(benchmark::State& state) {
  EncoderOptions options;
  options.mu.threads = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(EncodeToBytes(FramesDir(), options));
  state.counters["frames"] = kFrames;  // time per frame = reported time / frames
}
BENCHMARK(BM_EncodePerFrame)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_DecodeToMemory(benchmark::State& state) {
  const EncodedSequence& seq = BoundSequence();
  const auto method = state.range(0) ? ReconstructMethod::kPaper : ReconstructMethod::kSkin;
  uint32_t t = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(DecodeFrame(seq, t, method));
    t = (t + 1) % seq.frame_count;
  }
  state.counters["frames_per_s"] = benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DecodeToMemory)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// A whole file decoded to memory, as amrg-decode does before it writes:
// ReadContainer, BindSegments (the derived bindings), every frame with its
// corrections. Inputs encoded once at the default settings: the generated
// sequence above, and samba / samba_tvm from ../shared/data when there
// (consistent and remeshed, 60 frames of 20k and 10k triangles); "+stored":
// encoded with --store-binding.
const std::string* EncodedFile(const std::string& name) {
  static std::map<std::string, std::string> files;
  auto it = files.find(name);
  if (it != files.end()) return &it->second;
  // "+stored": the same, with the bindings stored (EncoderOptions::store_binding).
  const std::string plus = "+stored";
  const bool stored = name.size() > plus.size() && name.compare(name.size() - plus.size(), plus.size(), plus) == 0;
  const std::string input = stored ? name.substr(0, name.size() - plus.size()) : name;
  const std::string dir = input == "synth_20k" ? FramesDir() : std::string(AMRG_SHARED_DATA_DIR) + "/" + input;
  if (!std::filesystem::exists(dir)) return nullptr;
  EncoderOptions options;
  options.store_binding = stored;
  auto bytes = EncodeToBytes(dir, options);
  if (!bytes.ok()) return nullptr;
  return &files.emplace(name, std::move(bytes).value()).first->second;
}

void BM_DecodeFile(benchmark::State& state, const std::string& name) {
  const std::string* bytes = EncodedFile(name);
  if (!bytes) return state.SkipWithError("input not available");
  uint32_t frames = 0;
  for (auto _ : state) {
    auto seq = ReadContainer(*bytes);
    if (!seq.ok() || !BindSegments(*seq).ok()) return state.SkipWithError("decode failed");
    frames = seq->frame_count;
    for (uint32_t t = 0; t < frames; ++t) benchmark::DoNotOptimize(DecodeFrame(*seq, t, ReconstructMethod::kSkin));
  }
  state.counters["frames"] = frames;
  state.counters["bytes"] = static_cast<double>(bytes->size());
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsIterationInvariantRate);
}

const int kDecodeFileRegistered = [] {
  for (const char* name : {"synth_20k", "synth_20k+stored", "samba", "samba+stored", "samba_tvm"})
    benchmark::RegisterBenchmark((std::string("BM_DecodeFile/") + name).c_str(), BM_DecodeFile, std::string(name))
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  return 0;
}();

// What a decoder does first with a segment that stores no skin binding (the
// encoder's default): derive it from the base mesh and the graph
// (ComputeSkinBinding's diffusion), one thread.
void BM_DeriveSkinBinding(benchmark::State& state) {
  EncodedSequence unbound = BoundSequence();
  for (EncodedSegment& s : unbound.segments) s.binding = SkinBinding{};
  tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  for (auto _ : state) {
    EncodedSequence seq = unbound;
    benchmark::DoNotOptimize(BindSegments(seq));
  }
  state.counters["segments"] = static_cast<double>(unbound.segments.size());
}
BENCHMARK(BM_DeriveSkinBinding)->Unit(benchmark::kMillisecond);

// The whole sequence as one .glb (ExportGltf, to memory).
void BM_ExportGltf(benchmark::State& state) {
  const EncodedSequence& seq = BoundSequence();
  size_t bytes = 0;
  for (auto _ : state) {
    auto glb = ExportGltf(seq);
    bytes = glb.ok() ? glb->size() : 0;
    benchmark::DoNotOptimize(glb);
  }
  state.counters["frames"] = seq.frame_count;
  state.counters["glb_bytes"] = static_cast<double>(bytes);
}
BENCHMARK(BM_ExportGltf)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

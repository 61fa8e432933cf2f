// Evaluation cost of one 20k-triangle frame pair (the synthetic figure,
// consistent vs remeshed tessellation of the same pose), whole and by part.
// Run: bench_metrics --benchmark_out=FILE --benchmark_out_format=json
#include <benchmark/benchmark.h>

#include "amrg/metrics.h"
#include "amrg/synth.h"

namespace {

struct Pair {
  amrg::Frame original, decoded;
};

const Pair& FramePair() {
  static const Pair pair = [] {
    amrg::SynthOptions o;
    o.frames = 20;
    o.triangles = 20000;
    Pair p;
    p.original = amrg::MakeFigureFrame(o, 10)->frame;
    o.remesh = true;
    p.decoded = amrg::MakeFigureFrame(o, 10)->frame;
    return p;
  }();
  return pair;
}

void BM_CompareFrames(benchmark::State& state) {
  const Pair& p = FramePair();
  amrg::EvalOptions opt;
  opt.samples = static_cast<size_t>(state.range(0));
  for (auto _ : state) {
    auto fe = amrg::CompareFrames(p.original, p.decoded, opt);
    benchmark::DoNotOptimize(fe);
  }
  state.counters["triangles"] = static_cast<double>(p.original.triangle_count());
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                  benchmark::Counter::kIsRate);
}
BENCHMARK(BM_CompareFrames)->Arg(20000)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_EvaluateOneFrameOneThread(benchmark::State& state) {
  const Pair& p = FramePair();
  amrg::EvalOptions opt;
  opt.samples = static_cast<size_t>(state.range(0));
  for (auto _ : state) {
    auto src_a = amrg::MakeVectorFrameSource({p.original});
    auto src_b = amrg::MakeVectorFrameSource({p.decoded});
    opt.threads = 1;
    auto r = amrg::EvaluateSequence(*src_a, *src_b, opt);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_EvaluateOneFrameOneThread)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SampleSurface(benchmark::State& state) {
  const Pair& p = FramePair();
  for (auto _ : state) {
    auto s = amrg::SampleSurface(p.original.positions, p.original.triangles, 100000, 1);
    benchmark::DoNotOptimize(s);
  }
}
BENCHMARK(BM_SampleSurface)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_BuildAabbTree(benchmark::State& state) {
  const Pair& p = FramePair();
  for (auto _ : state) {
    auto t = amrg::SurfaceDistance::Build(p.original.positions, p.original.triangles);
    benchmark::DoNotOptimize(t);
  }
}
BENCHMARK(BM_BuildAabbTree)->Unit(benchmark::kMillisecond)->UseRealTime();

// Closest-point queries: 10 000 samples of the remeshed tessellation against
// the tree of the other, unhinted (range 0) or each starting from the answer
// before it (range 1), as the encoder's measure and corrections ask them
// (samples of one triangle, then of its neighbours in the mesh's order).
void BM_ClosestPointQueries(benchmark::State& state) {
  const Pair& p = FramePair();
  auto tree = amrg::SurfaceDistance::Build(p.original.positions, p.original.triangles);
  const auto samples = amrg::SampleSurface(p.decoded.positions, p.decoded.triangles, 10000, 2);
  const bool hinted = state.range(0) == 1;
  for (auto _ : state) {
    double s = 0;
    amrg::SurfaceDistance::Closest c = tree->Query(samples[0].position);
    for (const amrg::SurfaceSample& q : samples) {
      c = hinted ? tree->Query(q.position, c) : tree->Query(q.position);
      s += c.squared_distance;
    }
    benchmark::DoNotOptimize(s);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(samples.size()));
}
BENCHMARK(BM_ClosestPointQueries)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();

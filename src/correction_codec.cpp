// Vertex corrections: the CORR (1.2) and CORA (1.5) chunk payloads
// (docs/FORMAT.md §CORR, §CORA).
//
// One range-coded stream per frame (after the frame's two steps), so that a
// report can say what each frame cost and a reader can stop after any frame.
// CORR starts every frame's models afresh; CORA carries them from frame to
// frame (a frame of few changes no longer pays to learn its statistics) and
// codes a value's sign in the context of its neighbours' summed change (or,
// without one, its own last change): the pose layer's misfit is smooth, so a
// change tends to share their sign.
// Within a frame, vertices in index order, components t1, t2, n. A value is
// predicted from the same vertex's value in the previous frame, rescaled to
// this frame's steps (what rides rigidly on its node does not change there), optionally plus the rounded mean change of the vertex's
// already-coded neighbours in this frame (what the pose fit gets wrong is
// smooth over the surface); the encoder's quantiser tries both per frame and
// keeps the smaller stream. Contexts: the component (tangent or normal), the size of
// the vertex's own last change, and the mean size of its coded neighbours'
// changes in this frame.
#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "amrg/container.h"
#include "bitstream.h"
#include "entropy.h"

namespace amrg {
namespace {

using internal::BitModel;
using internal::ByteReader;
using internal::ByteWriter;
using internal::IntModel;
using internal::RangeDecoder;
using internal::RangeEncoder;

constexpr double kMinStep = 1e-30, kMaxStep = 1e30;

enum PredictionMode : int { kTemporal = 0, kTemporalPlusNeighbours = 1 };

// For each vertex, its neighbours with a smaller index (coded before it in
// a frame), sorted, without repeats: vertex v's are index[offset[v] ..
// offset[v + 1]).
struct LowerNeighbours {
  std::vector<uint32_t> offset, index;
  uint32_t vertex_count() const { return static_cast<uint32_t>(offset.size() - 1); }
};

LowerNeighbours FindLowerNeighbours(const std::vector<Triangle>& triangles, uint32_t vertex_count) {
  // Counting sort of the (higher, lower) corner pairs by the higher vertex,
  // then each vertex's run sorted and made unique in place.
  LowerNeighbours lower;
  lower.offset.assign(size_t{vertex_count} + 1, 0);
  for (const Triangle& t : triangles)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (t[a] > t[b] && t[a] < vertex_count) ++lower.offset[t[a] + 1];
  for (uint32_t v = 0; v < vertex_count; ++v) lower.offset[v + 1] += lower.offset[v];
  std::vector<uint32_t> fill(lower.offset.begin(), lower.offset.end() - 1);
  lower.index.resize(lower.offset.back());
  for (const Triangle& t : triangles)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        if (t[a] > t[b] && t[a] < vertex_count) lower.index[fill[t[a]]++] = t[b];
  uint32_t kept = 0;
  for (uint32_t v = 0; v < vertex_count; ++v) {
    const auto begin = lower.index.begin() + lower.offset[v], end = lower.index.begin() + lower.offset[v + 1];
    std::sort(begin, end);
    const auto last = std::unique(begin, end);
    lower.offset[v] = kept;
    for (auto it = begin; it != last; ++it) lower.index[kept++] = *it;
  }
  lower.offset[vertex_count] = kept;
  lower.index.resize(kept);
  return lower;
}

// FindLowerNeighbours of the mesh the caller passed last on this thread,
// recomputed only where the mesh differs: the encoder quantises a
// segment's frames one by one on one mesh (AppendQuantizedFrame once per
// frame), so it would otherwise sort the same neighbours 60 times for 60
// frames (samba at E 0.1: 46 ms of a 1.08 s encode). The comparison is a
// copy of the triangles, not their address, so a mesh changed in place is
// seen. The reference it returns stays valid while the caller runs no other
// call of it on this thread (nothing in this file starts parallel work that
// could run one in between).
const LowerNeighbours& CachedLowerNeighbours(const std::vector<Triangle>& triangles, uint32_t vertex_count) {
  struct Entry {
    std::vector<Triangle> triangles;
    uint32_t vertex_count = 0;
    LowerNeighbours lower;
    bool valid = false;
  };
  thread_local Entry entry;
  if (!entry.valid || entry.vertex_count != vertex_count || entry.triangles != triangles) {
    entry.lower = FindLowerNeighbours(triangles, vertex_count);
    entry.triangles = triangles;
    entry.vertex_count = vertex_count;
    entry.valid = true;
  }
  return entry.lower;
}

int TemporalClass(int64_t last_change, bool first_frame) {
  if (first_frame) return 0;
  const int64_t m = last_change < 0 ? -last_change : last_change;
  return m == 0 ? 1 : (m == 1 ? 2 : 3);
}

int SpatialClass(int64_t sum_abs, size_t count) {
  if (count == 0) return 0;
  // mean ≤ 0, ≤ 1, ≤ 3, more; integer arithmetic for determinism
  const uint64_t s = static_cast<uint64_t>(sum_abs), n = count;
  return s == 0 ? 1 : (s <= n ? 2 : (s <= 3 * n ? 3 : 4));
}

struct Models {
  BitModel mode;
  IntModel value[2][4][5];  // CORR: [normal?][temporal class][spatial class]
  // CORA, same contexts: value == prediction, then the sign, then |value − prediction| − 1.
  BitModel zero[2][4][5];
  BitModel sign[2][3][4][5];  // [..][sign context: none, +, −][..][..]
  IntModel magnitude[2][4][5];
};

// Where a value is coded: its models, and for CORA its sign's context.
struct ValueContext {
  IntModel* value;
  BitModel* zero;
  BitModel* sign;
  IntModel* magnitude;
};

int SignClass(int64_t x) { return x > 0 ? 1 : (x < 0 ? 2 : 0); }

void EncodeValue(RangeEncoder* enc, const ValueContext& ctx, CorrectionCoding coding, int64_t residual) {
  if (coding == CorrectionCoding::kPerFrame) return internal::EncodeSigned(enc, ctx.value, residual);
  enc->EncodeBit(ctx.zero, residual == 0);
  if (residual == 0) return;
  enc->EncodeBit(ctx.sign, residual < 0);
  internal::EncodeUnsigned(enc, ctx.magnitude, static_cast<uint64_t>(residual < 0 ? -residual : residual) - 1);
}

int64_t DecodeValue(RangeDecoder* dec, const ValueContext& ctx, CorrectionCoding coding) {
  if (coding == CorrectionCoding::kPerFrame) return internal::DecodeSigned(dec, ctx.value);
  if (dec->DecodeBit(ctx.zero)) return 0;
  const bool negative = dec->DecodeBit(ctx.sign);
  const int64_t magnitude = static_cast<int64_t>(internal::DecodeUnsigned(dec, ctx.magnitude)) + 1;
  return negative ? -magnitude : magnitude;
}

// The frame loop shared by encoder and decoder. `code(v, models,
// predictions, values)` fills the three values of vertex v (the encoder
// chooses them and codes value − prediction, component by component; the
// decoder decodes them and adds the predictions) or returns an error. A
// vertex's predictions depend only on earlier vertices, so the encoder sees
// all three before it chooses any.
template <typename Code>
Status CodeFrame(const LowerNeighbours& lower, const std::array<int32_t, 3>* previous,
                 std::array<int32_t, 3>* current, std::vector<std::array<int32_t, 3>>& last_change, int mode,
                 Models& models, Code&& code) {
  const bool first = previous == nullptr;
  const uint32_t n = lower.vertex_count();
  for (uint32_t v = 0; v < n; ++v) {
    // The coded neighbours' changes in this frame (int64: a change spans
    // up to 2^31), all three components in one pass.
    std::array<int64_t, 3> sum_abs{}, sum_change{};
    const uint32_t* begin = lower.index.data() + lower.offset[v];
    const uint32_t* end = lower.index.data() + lower.offset[v + 1];
    for (const uint32_t* u = begin; u != end; ++u)
      for (int c = 0; c < 3; ++c) {
        const int64_t change = int64_t{current[*u][c]} - (first ? 0 : previous[*u][c]);
        sum_change[c] += change;
        sum_abs[c] += change < 0 ? -change : change;
      }
    const size_t count = static_cast<size_t>(end - begin);
    std::array<ValueContext, 3> context{};
    std::array<int64_t, 3> prediction{};
    for (int c = 0; c < 3; ++c) {
      prediction[c] = first ? 0 : previous[v][c];
      if (mode == kTemporalPlusNeighbours && count > 0) {
        const int64_t k = static_cast<int64_t>(count);
        // round(sum / count), halves away from zero, in integers
        const int64_t mean = sum_change[c] >= 0 ? (2 * sum_change[c] + k) / (2 * k)
                                                : -((-2 * sum_change[c] + k) / (2 * k));
        prediction[c] += mean;
      }
      const int normal = c == 2, temporal = TemporalClass(last_change[v][c], first),
                spatial = SpatialClass(sum_abs[c], count);
      // The neighbours' change says which way this one goes, unless the
      // prediction has used it already (mode 1); then the vertex's own.
      int sign = mode == kTemporal ? SignClass(sum_change[c]) : 0;
      if (sign == 0 && !first) sign = SignClass(last_change[v][c]);
      context[c] = {&models.value[normal][temporal][spatial], &models.zero[normal][temporal][spatial],
                    &models.sign[normal][sign][temporal][spatial], &models.magnitude[normal][temporal][spatial]};
    }
    std::array<int64_t, 3> value{};
    AMRG_RETURN_IF_ERROR(code(v, context, prediction, &value));
    for (int c = 0; c < 3; ++c) {
      current[v][c] = static_cast<int32_t>(value[c]);
      last_change[v][c] = static_cast<int32_t>(value[c] - (first ? 0 : previous[v][c]));
    }
  }
  return Status::Ok();
}

// One frame's stream: the mode bit, then every value coded against its
// prediction. `choose(v, predictions, values)` gives vertex v's values (the
// stored ones, or the quantiser's choice), written to current[v].
// `models`: fresh for CORR, the previous frame's for CORA.
template <typename Choose>
Status EncodeFrame(const LowerNeighbours& lower, const std::array<int32_t, 3>* previous, int mode,
                   std::vector<std::array<int32_t, 3>>& last_change, std::array<int32_t, 3>* current,
                   CorrectionCoding coding, Models& models, Choose&& choose, std::string* stream) {
  RangeEncoder enc;
  enc.EncodeBit(&models.mode, mode);
  auto code = [&](uint32_t v, const std::array<ValueContext, 3>& context, const std::array<int64_t, 3>& prediction,
                  std::array<int64_t, 3>* value) {
    choose(v, prediction, value);
    for (int c = 0; c < 3; ++c) EncodeValue(&enc, context[c], coding, (*value)[c] - prediction[c]);
    return Status::Ok();
  };
  AMRG_RETURN_IF_ERROR(CodeFrame(lower, previous, current, last_change, mode, models, code));
  *stream = enc.Finish();
  return Status::Ok();
}

bool ValidSteps(const CorrectionSteps& s) {
  return s.normal >= kMinStep && s.normal <= kMaxStep && s.tangent >= kMinStep && s.tangent <= kMaxStep;
}

// The previous frame's values in this frame's steps: round(q · s_prev / s),
// clamped; unchanged when the steps are the same.
void RescalePrevious(const std::array<int32_t, 3>* previous, const CorrectionSteps& from, const CorrectionSteps& to,
                     std::vector<std::array<int32_t, 3>>& out) {
  const double ratio[3] = {from.tangent / to.tangent, from.tangent / to.tangent, from.normal / to.normal};
  constexpr double kMax = VertexCorrections::kMaxValue;
  // clamp(round(x)) as round(clamp(x)) (the bounds are integers), the
  // rounding (halves away from zero, as std::round) by truncation: the
  // fraction x - trunc(x) is exact below 2^52.
  auto round_clamped = [&](double x) {
    const double c = std::clamp(x, -kMax, kMax);
    int64_t t = static_cast<int64_t>(c);
    const double fraction = c - static_cast<double>(t);
    t += fraction >= 0.5 ? 1 : (fraction <= -0.5 ? -1 : 0);
    return static_cast<int32_t>(t);
  };
  for (size_t v = 0; v < out.size(); ++v)
    for (int c = 0; c < 3; ++c)
      out[v][c] = ratio[c] == 1.0 ? previous[v][c] : round_clamped(previous[v][c] * ratio[c]);
}

StatusOr<std::string> EncodeUncached(const VertexCorrections& corrections, const std::vector<Triangle>& triangles,
                                     std::vector<size_t>* frame_bytes) {
  const VertexCorrections& k = corrections;
  if (k.steps.size() != k.frame_count) return InvalidArgument("corrections: steps for " + std::to_string(k.steps.size()) + " of " + std::to_string(k.frame_count) + " frames");
  for (const CorrectionSteps& st : k.steps)
    if (!ValidSteps(st)) return InvalidArgument("corrections: steps must be in [1e-30, 1e30]");
  if (k.modes.size() != k.frame_count || std::any_of(k.modes.begin(), k.modes.end(), [](uint8_t m) { return m > 1; }))
    return InvalidArgument("corrections: one prediction mode (0 or 1) per frame expected");
  if (k.vertex_count == 0 || k.frame_count == 0 ||
      uint64_t{k.vertex_count} * k.frame_count > ContainerLimits::kMaxCorrectionVertexFrames ||
      k.values.size() != uint64_t{k.vertex_count} * k.frame_count)
    return InvalidArgument("corrections: " + std::to_string(k.values.size()) + " values for " +
                           std::to_string(k.vertex_count) + " vertices x " + std::to_string(k.frame_count) +
                           " frames (at most " + std::to_string(ContainerLimits::kMaxCorrectionVertexFrames) + ")");
  for (const auto& v : k.values)
    for (int32_t c : v)
      if (c > VertexCorrections::kMaxValue || c < -VertexCorrections::kMaxValue)
        return InvalidArgument("corrections: a value exceeds 2^30 steps");
  for (const Triangle& t : triangles)
    if (t[0] >= k.vertex_count || t[1] >= k.vertex_count || t[2] >= k.vertex_count)
      return InvalidArgument("corrections: a triangle names a vertex past the vertex count");

  std::string out;
  ByteWriter w(&out);
  w.PutVarint(k.vertex_count);
  w.PutVarint(k.frame_count);
  if (frame_bytes) frame_bytes->assign(k.frame_count, 0);
  const LowerNeighbours& lower = CachedLowerNeighbours(triangles, k.vertex_count);
  std::vector<std::array<int32_t, 3>> last_change(k.vertex_count, {0, 0, 0});
  std::vector<std::array<int32_t, 3>> scratch(k.vertex_count), rescaled(k.vertex_count);
  auto models = std::make_unique<Models>();  // CORA: carried over the frames
  for (uint32_t t = 0; t < k.frame_count; ++t) {
    if (k.coding == CorrectionCoding::kPerFrame) *models = Models();
    const std::array<int32_t, 3>* previous = nullptr;
    if (t) {
      RescalePrevious(&k.values[size_t{t - 1} * k.vertex_count], k.steps[t - 1], k.steps[t], rescaled);
      previous = rescaled.data();
    }
    const std::array<int32_t, 3>* values = &k.values[size_t{t} * k.vertex_count];
    std::string stream;
    AMRG_RETURN_IF_ERROR(EncodeFrame(lower, previous, k.modes[t], last_change, scratch.data(), k.coding, *models,
                                     [&](uint32_t v, const std::array<int64_t, 3>&, std::array<int64_t, 3>* chosen) {
                                       for (int c = 0; c < 3; ++c) (*chosen)[c] = values[v][c];
                                     },
                                     &stream));
    const size_t before = out.size();
    w.PutF64(k.steps[t].normal);
    w.PutF64(k.steps[t].tangent);
    w.PutVarint(stream.size());
    w.PutBytes(stream);
    if (frame_bytes) (*frame_bytes)[t] = out.size() - before;
  }
  return out;
}

bool SameCorrections(const VertexCorrections& a, const VertexCorrections& b) {
  if (a.vertex_count != b.vertex_count || a.frame_count != b.frame_count || a.coding != b.coding ||
      a.modes != b.modes || a.values != b.values || a.steps.size() != b.steps.size())
    return false;
  for (size_t t = 0; t < a.steps.size(); ++t)
    if (a.steps[t].normal != b.steps[t].normal || a.steps[t].tangent != b.steps[t].tangent) return false;
  return true;
}

// Segments of at most this many values are remembered (below): 24 MB.
constexpr size_t kRememberedValues = size_t{1} << 21;

}  // namespace

// The encoder codes a segment's corrections twice: for the report's bytes
// per frame when it packs the segment (ConsistentSegment::Pack,
// FinishTrackedSegment) and when it writes it (samba at E 0.1: ~80 ms of a
// 0.7 s encode each). So the last payload coded on this thread is kept
// with a copy of what it codes (at most kRememberedValues values: samba
// +11 MB of peak memory, 31.7 -> 40-43 MB), and given once again for the
// same corrections on the same mesh (compared by content, not address).
// Deterministic: the same input gives the same bytes whether remembered or
// coded.
StatusOr<std::string> EncodeVertexCorrections(const VertexCorrections& corrections,
                                              const std::vector<Triangle>& triangles,
                                              std::vector<size_t>* frame_bytes) {
  struct Remembered {
    VertexCorrections corrections;
    std::vector<Triangle> triangles;
    std::string payload;
    std::vector<size_t> frame_bytes;
    bool valid = false;
  };
  thread_local Remembered last;
  if (last.valid && last.triangles == triangles && SameCorrections(last.corrections, corrections)) {
    if (frame_bytes) *frame_bytes = last.frame_bytes;
    std::string payload = std::move(last.payload);
    last = Remembered();  // used once (pack, then write): the copy is freed
    return payload;
  }
  std::vector<size_t> bytes;
  AMRG_ASSIGN_OR_RETURN(std::string payload, EncodeUncached(corrections, triangles, &bytes));
  if (frame_bytes) *frame_bytes = bytes;
  last.valid = false;
  if (corrections.values.size() <= kRememberedValues) {
    last.corrections = corrections;
    last.triangles = triangles;
    last.payload = payload;
    last.frame_bytes = std::move(bytes);
    last.valid = true;
  } else {
    last = Remembered();  // nothing large kept
  }
  return payload;
}

StatusOr<VertexCorrections> DecodeVertexCorrections(std::string_view bytes, const std::vector<Triangle>& triangles,
                                                    CorrectionCoding coding) {
  ByteReader r(bytes);
  VertexCorrections k;
  k.coding = coding;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxVertices, "vertex count", &k.vertex_count));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxFrames, "frame count", &k.frame_count));
  if (k.vertex_count == 0 || k.frame_count == 0) return InvalidData("corrections: no vertex or no frame");
  const uint64_t items = uint64_t{k.vertex_count} * k.frame_count;
  if (items > ContainerLimits::kMaxCorrectionVertexFrames)
    return InvalidData("corrections: " + std::to_string(items) + " vertex-frames exceed the limit " +
                       std::to_string(ContainerLimits::kMaxCorrectionVertexFrames));
  AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(3 * items, r.remaining(), "corrections"));
  for (const Triangle& t : triangles)
    if (t[0] >= k.vertex_count || t[1] >= k.vertex_count || t[2] >= k.vertex_count)
      return InvalidData("corrections: " + std::to_string(k.vertex_count) +
                         " vertices for a base mesh whose triangles name more");
  k.values.resize(items);
  k.steps.resize(k.frame_count);
  std::vector<std::array<int32_t, 3>> rescaled(k.vertex_count);
  const LowerNeighbours lower = FindLowerNeighbours(triangles, k.vertex_count);
  std::vector<std::array<int32_t, 3>> last_change(k.vertex_count, {0, 0, 0});
  auto models = std::make_unique<Models>();
  for (uint32_t t = 0; t < k.frame_count; ++t) {
    if (coding == CorrectionCoding::kPerFrame) *models = Models();
    AMRG_RETURN_IF_ERROR(r.ReadF64(&k.steps[t].normal));
    AMRG_RETURN_IF_ERROR(r.ReadF64(&k.steps[t].tangent));
    if (!ValidSteps(k.steps[t])) return r.Invalid("corrections: frame " + std::to_string(t) + ": steps out of [1e-30, 1e30]");
    uint64_t length = 0;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax(r.remaining(), "frame stream length", &length));
    std::string_view stream;
    AMRG_RETURN_IF_ERROR(r.ReadBytes(length, &stream));
    AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(3ull * k.vertex_count, stream.size(), "corrections frame"));
    RangeDecoder dec(stream);
    const int mode = dec.DecodeBit(&models->mode);
    k.modes.push_back(static_cast<uint8_t>(mode));
    const std::array<int32_t, 3>* previous = nullptr;
    if (t) {
      RescalePrevious(&k.values[size_t{t - 1} * k.vertex_count], k.steps[t - 1], k.steps[t], rescaled);
      previous = rescaled.data();
    }
    auto code = [&](uint32_t, const std::array<ValueContext, 3>& context, const std::array<int64_t, 3>& prediction,
                    std::array<int64_t, 3>* value) -> Status {
      for (int c = 0; c < 3; ++c) {
        (*value)[c] = prediction[c] + DecodeValue(&dec, context[c], coding);
        if ((*value)[c] > VertexCorrections::kMaxValue || (*value)[c] < -VertexCorrections::kMaxValue || dec.overrun())
          return InvalidData("corrections: frame " + std::to_string(t) + ": a value out of range or the stream ends early");
      }
      return Status::Ok();
    };
    AMRG_RETURN_IF_ERROR(
        CodeFrame(lower, previous, &k.values[size_t{t} * k.vertex_count], last_change, mode, *models, code));
    const Status done = dec.Finish("corrections frame");
    if (!done.ok()) return InvalidData("corrections: frame " + std::to_string(t) + ": " + done.message());
  }
  if (!r.at_end()) return r.Invalid(std::to_string(r.remaining()) + " trailing byte(s) after the corrections");
  return k;
}

Status AppendQuantizedFrame(VertexCorrections* corrections, const std::vector<Triangle>& triangles,
                            const CorrectionSteps& steps, const std::vector<std::array<double, 3>>& target,
                            double slack, QuantiserSlack shape) {
  VertexCorrections& k = *corrections;
  if (target.size() != k.vertex_count || k.steps.size() != k.frame_count || k.modes.size() != k.frame_count ||
      k.values.size() != size_t{k.vertex_count} * k.frame_count || !ValidSteps(steps))
    return InvalidArgument("corrections: the frame does not fit the corrections it is appended to");
  const LowerNeighbours& lower = CachedLowerNeighbours(triangles, k.vertex_count);
  // The coder's state at frame t: the rescaled previous frame and each
  // vertex's last change (frame t-1 against t-2), as the decoder will have them.
  const uint32_t t = k.frame_count;
  std::vector<std::array<int32_t, 3>> rescaled(k.vertex_count), older(k.vertex_count);
  std::vector<std::array<int32_t, 3>> last_change(k.vertex_count, {0, 0, 0});
  const std::array<int32_t, 3>* previous = nullptr;
  if (t >= 1) {
    const std::array<int32_t, 3>* p1 = &k.values[size_t{t - 1} * k.vertex_count];
    RescalePrevious(p1, k.steps[t - 1], steps, rescaled);
    previous = rescaled.data();
    if (t >= 2) RescalePrevious(&k.values[size_t{t - 2} * k.vertex_count], k.steps[t - 2], k.steps[t - 1], older);
    for (uint32_t v = 0; v < k.vertex_count; ++v)
      for (int c = 0; c < 3; ++c) last_change[v][c] = t >= 2 ? p1[v][c] - older[v][c] : p1[v][c];
  }
  constexpr double kMax = VertexCorrections::kMaxValue;
  const double weight[3] = {steps.tangent, steps.tangent, steps.normal};
  auto representable = [](int64_t q) {
    return q >= -VertexCorrections::kMaxValue && q <= VertexCorrections::kMaxValue;
  };
  auto keeps = [&](int64_t prediction, double x) {
    return representable(prediction) && (!std::isfinite(x) || std::fabs(x - static_cast<double>(prediction)) <= slack);
  };
  auto rounded = [&](double x) -> int64_t {
    return std::isfinite(x) ? static_cast<int64_t>(std::clamp(std::round(x), -kMax, kMax)) : 0;
  };
  // kPerVertex: the vertex keeps its predictions while its whole error is
  // within the radius of the per-component box's corner; otherwise its
  // components farthest from their targets are rounded, one at a time, until
  // it is (all three rounded: within the box).
  const double half = std::max(slack, 0.5);
  const double radius2 =
      half * half * (weight[0] * weight[0] + weight[1] * weight[1] + weight[2] * weight[2]) * (1.0 - 1e-12);
  auto share = [&](const std::array<double, 3>& x, const std::array<int64_t, 3>& prediction,
                   std::array<int64_t, 3>* value) {
    std::array<double, 3> error2{};
    double sum = 0;
    auto set = [&](int c, int64_t q) {
      (*value)[c] = q;
      const double e = (static_cast<double>(q) - x[c]) * weight[c];
      sum += e * e - error2[c];
      error2[c] = e * e;
    };
    for (int c = 0; c < 3; ++c) set(c, representable(prediction[c]) ? prediction[c] : rounded(x[c]));
    std::array<bool, 3> rounded_already{false, false, false};
    for (int round = 0; round < 3 && sum > radius2; ++round) {
      int worst = -1;
      for (int c = 0; c < 3; ++c)
        if (!rounded_already[c] && (worst < 0 || error2[c] > error2[worst])) worst = c;
      rounded_already[worst] = true;
      set(worst, rounded(x[worst]));
    }
  };
  auto choose = [&](uint32_t v, const std::array<int64_t, 3>& prediction, std::array<int64_t, 3>* value) {
    const std::array<double, 3>& x = target[v];
    const bool finite = std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]);
    if (finite && shape == QuantiserSlack::kPerVertex) return share(x, prediction, value);
    for (int c = 0; c < 3; ++c) (*value)[c] = keeps(prediction[c], x[c]) ? prediction[c] : rounded(x[c]);
  };
  std::vector<std::array<int32_t, 3>> best_values, values(k.vertex_count);
  int best_mode = 0;
  size_t best_size = 0;
  for (int mode : {kTemporal, kTemporalPlusNeighbours}) {
    std::vector<std::array<int32_t, 3>> change = last_change;
    std::string stream;
    // The mode whose frame alone codes smaller (fresh models: an estimate for
    // CORA, whose models carry the frames before; the values do not depend on it).
    Models fresh;
    AMRG_RETURN_IF_ERROR(
        EncodeFrame(lower, previous, mode, change, values.data(), CorrectionCoding::kPerFrame, fresh, choose, &stream));
    if (best_values.empty() || stream.size() < best_size) best_values = values, best_mode = mode, best_size = stream.size();
  }
  k.steps.push_back(steps);
  k.modes.push_back(static_cast<uint8_t>(best_mode));
  k.values.insert(k.values.end(), best_values.begin(), best_values.end());
  k.frame_count += 1;
  return Status::Ok();
}

}  // namespace amrg

// Track coder: the TRCK chunk payload (docs/FORMAT.md §TRCK).
//
// Positions are quantised to integers q = round(p / step). Each node's
// trajectory is coded in time order with one of four predictors chosen per
// node by the encoder (estimated cost), all computed on the decoded integers
// so that encoder and decoder stay in lockstep:
//   0 temporal linear     2 q[t-1] - q[t-2]
//   1 reference velocity  q[t-1] + (r[t] - r[t-1])          r = an earlier node
//   2 reference linear    r[t] + 2 (q[t-1] - r[t-1]) - (q[t-2] - r[t-2])
//   3 temporal constant   q[t-1]
// Residuals go to the adaptive range coder (entropy.h), with contexts per
// predictor class, axis and the magnitude of the node's previous residual.
// Rotations are smallest-three quaternions, predicted from the node's
// previous frames in the integer domain.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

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
using internal::SymbolModel;

// TRCK flag bits. On-disk values: must not change.
constexpr uint8_t kTracksHaveRotations = 1u << 0;
constexpr uint8_t kTracksKnownFlags = kTracksHaveRotations;

// Prediction modes. On-disk values: must not change.
enum Mode : uint32_t {
  kTemporalLinear = 0,
  kReferenceVelocity = 1,
  kReferenceLinear = 2,
  kTemporalConstant = 3,
};

constexpr int kMinRotationBits = 8;
constexpr int kMaxRotationBits = 24;
constexpr double kMinStep = 1e-30;
constexpr double kMaxStep = 1e30;
constexpr int kReferenceCandidates = 8;
constexpr uint32_t kReferenceWindow = 1024;
constexpr double kSqrt2 = 1.41421356237309504880;

bool IsReferenceMode(uint32_t mode) { return mode == kReferenceVelocity || mode == kReferenceLinear; }

// Context of a residual: magnitude bucket of the previous residual on the
// same node and axis.
int Bucket(int64_t previous_residual) {
  const int64_t m = previous_residual < 0 ? -previous_residual : previous_residual;
  return m < 2 ? 0 : (m < 16 ? 1 : 2);
}

struct TrackModels {
  SymbolModel<2> mode;
  IntModel reference;
  BitModel status[3];              // [previous status, or 2 at t = 0]
  IntModel position[6][3][3];      // [class][bucket][axis]
  SymbolModel<2> largest[5];       // [previous largest component, or 4 at t = 0]
  IntModel rotation[4][3][3];      // [class][bucket][component]
};

// Quantised positions, node-major: q[(n * T + t) * 3 + axis].
struct Grid {
  uint32_t frames = 0;
  std::vector<int64_t> q;
  int64_t at(uint32_t n, uint32_t t, int a) const { return q[(static_cast<size_t>(n) * frames + t) * 3 + a]; }
  int64_t& at(uint32_t n, uint32_t t, int a) { return q[(static_cast<size_t>(n) * frames + t) * 3 + a]; }
};

int64_t PredictPosition(const Grid& g, uint32_t mode, uint32_t n, uint32_t r, uint32_t t, int a) {
  if (t == 0) {
    if (IsReferenceMode(mode)) return g.at(r, 0, a);
    return n > 0 ? g.at(n - 1, 0, a) : 0;
  }
  if (t == 1) {
    if (IsReferenceMode(mode)) return g.at(n, 0, a) + g.at(r, 1, a) - g.at(r, 0, a);
    return g.at(n, 0, a);
  }
  switch (mode) {
    case kTemporalLinear: return 2 * g.at(n, t - 1, a) - g.at(n, t - 2, a);
    case kReferenceVelocity: return g.at(n, t - 1, a) + g.at(r, t, a) - g.at(r, t - 1, a);
    case kReferenceLinear:
      return g.at(r, t, a) + 2 * (g.at(n, t - 1, a) - g.at(r, t - 1, a)) - (g.at(n, t - 2, a) - g.at(r, t - 2, a));
    default: return g.at(n, t - 1, a);
  }
}

int PositionClass(uint32_t mode, uint32_t t) { return t == 0 ? 0 : (t == 1 ? 1 : 2 + static_cast<int>(mode)); }

// ---- rotations: smallest three, components in (w, x, y, z) order ----

struct SmallestThree {
  uint32_t largest = 0;           // index of the implied component
  std::array<int64_t, 3> a{};     // the others, increasing index order
};

int64_t RotationMax(int bits) { return (int64_t{1} << (bits - 1)) - 1; }

// c: unit quaternion (w, x, y, z).
SmallestThree QuantizeRotation(const std::array<double, 4>& c, uint32_t largest, int bits) {
  const int64_t max = RotationMax(bits);
  const double sign = c[largest] < 0 ? -1.0 : 1.0;
  SmallestThree s;
  s.largest = largest;
  int j = 0;
  for (uint32_t i = 0; i < 4; ++i) {
    if (i == largest) continue;
    int64_t v = std::llround(sign * c[i] * kSqrt2 * static_cast<double>(max));
    s.a[j++] = std::clamp<int64_t>(v, -max, max);
  }
  return s;
}

std::array<double, 4> DequantizeRotation(const SmallestThree& s, int bits) {
  const double scale = 1.0 / (kSqrt2 * static_cast<double>(RotationMax(bits)));
  std::array<double, 4> c{};
  double sum = 0;
  int j = 0;
  for (uint32_t i = 0; i < 4; ++i) {
    if (i == s.largest) continue;
    c[i] = static_cast<double>(s.a[j++]) * scale;
    sum += c[i] * c[i];
  }
  c[s.largest] = sum < 1.0 ? std::sqrt(1.0 - sum) : 0.0;
  const double norm = std::sqrt(sum + c[s.largest] * c[s.largest]);
  for (double& v : c) v /= norm;
  return c;
}

uint32_t LargestComponent(const std::array<double, 4>& c) {
  uint32_t k = 0;
  for (uint32_t i = 1; i < 4; ++i) {
    if (std::fabs(c[i]) > std::fabs(c[k])) k = i;
  }
  return k;
}

bool SameSmallestThree(const SmallestThree& a, const SmallestThree& b) {
  return a.largest == b.largest && a.a == b.a;
}

// The encoder's quantisation of a unit quaternion: smallest three around the
// largest component, made canonical, i.e. a fixed point of
// quantise(dequantise(s)) with the largest component picked again from the
// dequantised value. Without this step, components that tie within a step
// can dequantise with the implied one smaller than another (0.5, 0.5, 0.5,
// 0.5 at 14 bits becomes 0.50001, 0.50001, 0.50001, 0.49998), and re-encoding
// the decoded tracks would drop a different component (found by
// fuzz_roundtrip). The fix shrinks the largest stored component by one step
// at a time, which raises the implied one; it ends at the latest when all
// three are zero (the identity around `largest`, always a fixed point) and
// costs at most a few steps, only at ties.
SmallestThree QuantizeRotationCanonical(const std::array<double, 4>& c, int bits) {
  SmallestThree s = QuantizeRotation(c, LargestComponent(c), bits);
  for (;;) {
    const std::array<double, 4> d = DequantizeRotation(s, bits);
    if (SameSmallestThree(QuantizeRotation(d, LargestComponent(d), bits), s)) return s;
    int big = 0;
    for (int j = 1; j < 3; ++j)
      if (std::llabs(s.a[j]) > std::llabs(s.a[big])) big = j;
    s.a[big] -= s.a[big] > 0 ? 1 : -1;
  }
}

struct RotationGrid {
  uint32_t frames = 0;
  std::vector<SmallestThree> s;  // node-major
  const SmallestThree& at(uint32_t n, uint32_t t) const { return s[static_cast<size_t>(n) * frames + t]; }
  SmallestThree& at(uint32_t n, uint32_t t) { return s[static_cast<size_t>(n) * frames + t]; }
};

// Prediction of node n's rotation at frame t with largest component k.
// Returns the class (context set) and writes the predicted components.
int PredictRotation(const RotationGrid& g, uint32_t n, uint32_t t, uint32_t k, int bits,
                    std::array<int64_t, 3>* pred) {
  if (t == 0) {
    *pred = {0, 0, 0};
    return 0;
  }
  const SmallestThree& p1 = g.at(n, t - 1);
  if (p1.largest != k) {
    // Re-express the previous rotation around the new implied component.
    *pred = QuantizeRotation(DequantizeRotation(p1, bits), k, bits).a;
    return 3;
  }
  if (t >= 2 && g.at(n, t - 2).largest == k) {
    const int64_t max = RotationMax(bits);
    const SmallestThree& p2 = g.at(n, t - 2);
    for (int j = 0; j < 3; ++j) (*pred)[j] = std::clamp<int64_t>(2 * p1.a[j] - p2.a[j], -max, max);
    return 2;
  }
  *pred = p1.a;
  return 1;
}

// ---- validation ----

Status ValidateTracks(const NodeTracks& tracks) {
  const uint64_t nf = static_cast<uint64_t>(tracks.node_count) * tracks.frame_count;
  if (tracks.node_count > ContainerLimits::kMaxNodes) {
    return InvalidArgument("tracks: node_count " + std::to_string(tracks.node_count) + " exceeds the limit " +
                           std::to_string(ContainerLimits::kMaxNodes));
  }
  if (tracks.frame_count > ContainerLimits::kMaxFrames) {
    return InvalidArgument("tracks: frame_count " + std::to_string(tracks.frame_count) + " exceeds the limit");
  }
  if (nf > ContainerLimits::kMaxNodeFrames) {
    return InvalidArgument("tracks: " + std::to_string(nf) + " node-frames exceed the limit " +
                           std::to_string(ContainerLimits::kMaxNodeFrames) + " (cut the segment)");
  }
  if (!(tracks.step >= kMinStep && tracks.step <= kMaxStep)) {
    return InvalidArgument("tracks: step must be in [1e-30, 1e30], got " + std::to_string(tracks.step));
  }
  if (tracks.positions.size() != nf || tracks.status.size() != nf) {
    return InvalidArgument("tracks: " + std::to_string(tracks.positions.size()) + " positions and " +
                           std::to_string(tracks.status.size()) + " statuses for " + std::to_string(nf) +
                           " node-frames");
  }
  if (!tracks.rotations.empty()) {
    if (tracks.rotations.size() != nf) {
      return InvalidArgument("tracks: " + std::to_string(tracks.rotations.size()) + " rotations for " +
                             std::to_string(nf) + " node-frames");
    }
    if (tracks.rotation_bits < kMinRotationBits || tracks.rotation_bits > kMaxRotationBits) {
      return InvalidArgument("tracks: rotation_bits must be in 8..24, got " + std::to_string(tracks.rotation_bits));
    }
  }
  for (size_t i = 0; i < nf; ++i) {
    if (static_cast<uint8_t>(tracks.status[i]) > static_cast<uint8_t>(TrackStatus::kPredicted)) {
      return InvalidArgument("tracks: unknown status value at node-frame " + std::to_string(i));
    }
    for (int a = 0; a < 3; ++a) {
      const double v = tracks.positions[i][a] / tracks.step;
      if (!std::isfinite(v) || std::fabs(v) > ContainerLimits::kMaxQuantizedCoordinate) {
        return InvalidArgument("tracks: position of node " + std::to_string(i % std::max(1u, tracks.node_count)) +
                               " frame " + std::to_string(i / std::max(1u, tracks.node_count)) +
                               " is not finite or too large for the step (|p/step| > 2^30)");
      }
    }
    if (!tracks.rotations.empty()) {
      const Eigen::Quaterniond& q = tracks.rotations[i];
      const double n2 = q.squaredNorm();
      if (!std::isfinite(n2) || n2 < 1e-12) {
        return InvalidArgument("tracks: rotation at node-frame " + std::to_string(i) + " is not a finite non-zero quaternion");
      }
    }
  }
  return Status::Ok();
}

// Reference candidates of node n: up to kReferenceCandidates earlier nodes
// nearest at frame 0 (ties: lower index).
std::vector<uint32_t> ReferenceCandidates(const Grid& g, uint32_t n) {
  std::vector<std::pair<double, uint32_t>> d;
  const uint32_t begin = n > kReferenceWindow ? n - kReferenceWindow : 0;
  for (uint32_t m = begin; m < n; ++m) {
    double s = 0;
    for (int a = 0; a < 3; ++a) {
      const double diff = static_cast<double>(g.at(n, 0, a) - g.at(m, 0, a));
      s += diff * diff;
    }
    d.emplace_back(s, m);
  }
  const size_t k = std::min<size_t>(kReferenceCandidates, d.size());
  std::partial_sort(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(k), d.end());
  std::vector<uint32_t> out;
  for (size_t i = 0; i < k; ++i) out.push_back(d[i].second);
  return out;
}

// The first and second differences in time of every node's quantised
// positions, node-major like Grid (entries at t = 0, and the second at
// t = 1, are 0). From t = 2 on, every mode's residual is one of them or the
// node's minus the reference's: the linear predictor leaves the second
// difference, the constant one the first, reference velocity the
// difference of first differences, reference linear that of second ones.
// (|q| <= 2^30, ContainerLimits, so none of this can overflow.)
struct Differences {
  std::vector<int64_t> first, second;
};

Differences TimeDifferences(const Grid& g, uint32_t nodes) {
  Differences d;
  d.first.assign(g.q.size(), 0);
  d.second.assign(g.q.size(), 0);
  for (uint32_t n = 0; n < nodes; ++n)
    for (uint32_t t = 1; t < g.frames; ++t)
      for (int a = 0; a < 3; ++a) {
        const size_t i = (static_cast<size_t>(n) * g.frames + t) * 3 + a;
        d.first[i] = g.q[i] - g.q[i - 3];
        if (t >= 2) d.second[i] = d.first[i] - d.first[i - 3];
      }
  return d;
}

// The estimated bits of node n's residuals under `mode` (reference r):
// PredictPosition's residuals, frames 0 and 1 through it, the rest from the
// differences (the same integers; the encoder checks nothing else). Every
// term is a non-negative whole number of bits, so once the sum reaches
// `bound` (the best cost so far, which only a smaller one replaces) the rest
// cannot change the choice: the search stops there and returns the partial
// sum.
double EstimateNodeCost(const Grid& g, const Differences& d, uint32_t mode, uint32_t n, uint32_t r,
                        double bound = std::numeric_limits<double>::infinity()) {
  double bits = IsReferenceMode(mode) ? internal::EstimateSignedBits(static_cast<int64_t>(n - 1 - r)) : 0.0;
  const uint32_t head = std::min<uint32_t>(g.frames, 2);
  for (uint32_t t = 0; t < head; ++t)
    for (int a = 0; a < 3; ++a) bits += internal::EstimateSignedBits(g.at(n, t, a) - PredictPosition(g, mode, n, r, t, a));
  if (g.frames <= 2) return bits;
  const size_t begin = (static_cast<size_t>(n) * g.frames + 2) * 3, end = (static_cast<size_t>(n) + 1) * g.frames * 3;
  const size_t ref = (static_cast<size_t>(r) * g.frames + 2) * 3;
  // The residuals: one of the differences, or the node's minus the
  // reference's (see Differences).
  const std::vector<int64_t>& diff = mode == kTemporalLinear || mode == kReferenceLinear ? d.second : d.first;
  const int64_t* own = diff.data() + begin;
  const int64_t* other = IsReferenceMode(mode) ? diff.data() + ref : nullptr;
  const size_t count = end - begin;
  constexpr size_t kChunk = 24;  // 8 frames between looks at the bound
  for (size_t i = 0; i < count && bits < bound;) {
    const size_t stop = std::min(count, i + kChunk);
    if (other != nullptr)
      for (; i < stop; ++i) bits += internal::EstimateSignedBits(own[i] - other[i]);
    else
      for (; i < stop; ++i) bits += internal::EstimateSignedBits(own[i]);
  }
  return bits;
}

std::array<double, 4> UnitWxyz(const Eigen::Quaterniond& q) {
  const double norm = std::sqrt(q.squaredNorm());
  return {q.w() / norm, q.x() / norm, q.y() / norm, q.z() / norm};
}

}  // namespace

double DefaultTrackStep(double bbox_diagonal) {
  if (!(bbox_diagonal > 0) || !std::isfinite(bbox_diagonal)) return 1e-6;
  return 1e-4 * bbox_diagonal;
}

StatusOr<std::string> EncodeTracks(const NodeTracks& tracks) {
  AMRG_RETURN_IF_ERROR(ValidateTracks(tracks));
  const uint32_t N = tracks.node_count;
  const uint32_t T = tracks.frame_count;
  const bool has_rotations = !tracks.rotations.empty();
  const int bits = tracks.rotation_bits;

  Grid g;
  g.frames = T;
  g.q.resize(static_cast<size_t>(N) * T * 3);
  for (uint32_t n = 0; n < N; ++n) {
    for (uint32_t t = 0; t < T; ++t) {
      const Vec3& p = tracks.position(t, n);
      for (int a = 0; a < 3; ++a) g.at(n, t, a) = std::llround(p[a] / tracks.step);
    }
  }
  RotationGrid rg;
  rg.frames = T;
  if (has_rotations) {
    rg.s.resize(static_cast<size_t>(N) * T);
    for (uint32_t n = 0; n < N; ++n) {
      for (uint32_t t = 0; t < T; ++t) {
        const std::array<double, 4> c = UnitWxyz(tracks.rotations[tracks.index(t, n)]);
        rg.at(n, t) = QuantizeRotationCanonical(c, bits);
      }
    }
  }

  std::string out;
  ByteWriter w(&out);
  w.PutVarint(N);
  w.PutVarint(T);
  w.PutU8(has_rotations ? kTracksHaveRotations : 0);
  w.PutF64(tracks.step);
  w.PutU8(static_cast<uint8_t>(has_rotations ? bits : 0));

  auto models = std::make_unique<TrackModels>();
  RangeEncoder enc;
  const Differences differences = TimeDifferences(g, N);
  for (uint32_t n = 0; n < N; ++n) {
    // Choose the predictor: lowest estimated cost, ties to the lower mode
    // and then to the nearer candidate.
    uint32_t best_mode = kTemporalLinear, best_ref = 0;
    double best = EstimateNodeCost(g, differences, kTemporalLinear, n, 0);
    const double constant = EstimateNodeCost(g, differences, kTemporalConstant, n, 0, best);
    if (constant < best) best = constant, best_mode = kTemporalConstant;
    if (T > 0) {
      for (uint32_t r : ReferenceCandidates(g, n)) {
        for (uint32_t mode : {kReferenceVelocity, kReferenceLinear}) {
          const double c = EstimateNodeCost(g, differences, mode, n, r, best);
          if (c < best) best = c, best_mode = mode, best_ref = r;
        }
      }
    }
    internal::EncodeSymbol(&enc, &models->mode, best_mode);
    if (IsReferenceMode(best_mode)) internal::EncodeUnsigned(&enc, &models->reference, n - 1 - best_ref);

    std::array<int64_t, 3> prev_res{}, prev_rot_res{};
    for (uint32_t t = 0; t < T; ++t) {
      const size_t i = tracks.index(t, n);
      const int status_ctx = t == 0 ? 2 : static_cast<int>(tracks.status[tracks.index(t - 1, n)]);
      enc.EncodeBit(&models->status[status_ctx], static_cast<int>(tracks.status[i]));
      const int cls = PositionClass(best_mode, t);
      for (int a = 0; a < 3; ++a) {
        const int64_t res = g.at(n, t, a) - PredictPosition(g, best_mode, n, best_ref, t, a);
        internal::EncodeSigned(&enc, &models->position[cls][Bucket(prev_res[a])][a], res);
        prev_res[a] = res;
      }
      if (has_rotations) {
        const SmallestThree& s = rg.at(n, t);
        const uint32_t k_ctx = t == 0 ? 4 : rg.at(n, t - 1).largest;
        internal::EncodeSymbol(&enc, &models->largest[k_ctx], s.largest);
        std::array<int64_t, 3> pred;
        const int rcls = PredictRotation(rg, n, t, s.largest, bits, &pred);
        for (int j = 0; j < 3; ++j) {
          const int64_t res = s.a[j] - pred[j];
          internal::EncodeSigned(&enc, &models->rotation[rcls][Bucket(prev_rot_res[j])][j], res);
          prev_rot_res[j] = res;
        }
      }
    }
  }
  out += enc.Finish();
  return out;
}

StatusOr<NodeTracks> DecodeTracks(std::string_view bytes) {
  ByteReader r(bytes);
  NodeTracks tracks;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxNodes, "tracks: node count", &tracks.node_count));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxFrames, "tracks: frame count", &tracks.frame_count));
  const uint32_t N = tracks.node_count;
  const uint32_t T = tracks.frame_count;
  const uint64_t nf = static_cast<uint64_t>(N) * T;
  if (nf > ContainerLimits::kMaxNodeFrames) {
    return r.Invalid("tracks: " + std::to_string(nf) + " node-frames exceed the limit " +
                     std::to_string(ContainerLimits::kMaxNodeFrames));
  }
  uint8_t flags, bits8;
  AMRG_RETURN_IF_ERROR(r.ReadU8(&flags));
  if (flags & ~kTracksKnownFlags) return r.Invalid("tracks: unknown flag bits " + std::to_string(flags));
  AMRG_RETURN_IF_ERROR(r.ReadF64(&tracks.step));
  if (!(tracks.step >= kMinStep && tracks.step <= kMaxStep)) return r.Invalid("tracks: step out of [1e-30, 1e30]");
  AMRG_RETURN_IF_ERROR(r.ReadU8(&bits8));
  const bool has_rotations = (flags & kTracksHaveRotations) != 0;
  if (has_rotations ? (bits8 < kMinRotationBits || bits8 > kMaxRotationBits) : bits8 != 0) {
    return r.Invalid("tracks: rotation_bits " + std::to_string(bits8) + " inconsistent with the rotation flag");
  }
  const int bits = has_rotations ? bits8 : tracks.rotation_bits;
  tracks.rotation_bits = bits;
  const std::string_view stream = r.rest();
  AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(nf, stream.size(), "tracks"));

  Grid g;
  g.frames = T;
  g.q.resize(static_cast<size_t>(nf) * 3);
  RotationGrid rg;
  rg.frames = T;
  if (has_rotations) rg.s.resize(static_cast<size_t>(nf));
  tracks.status.resize(static_cast<size_t>(nf));
  const int64_t rot_max = RotationMax(bits);

  auto models = std::make_unique<TrackModels>();
  RangeDecoder dec(stream);
  for (uint32_t n = 0; n < N; ++n) {
    const uint32_t mode = internal::DecodeSymbol(&dec, &models->mode);
    uint32_t ref = 0;
    if (IsReferenceMode(mode)) {
      const uint64_t d = internal::DecodeUnsigned(&dec, &models->reference);
      if (d >= n) {
        return InvalidData("tracks: node " + std::to_string(n) + " references node -" + std::to_string(d + 1));
      }
      ref = n - 1 - static_cast<uint32_t>(d);
    }
    std::array<int64_t, 3> prev_res{}, prev_rot_res{};
    for (uint32_t t = 0; t < T; ++t) {
      const size_t i = tracks.index(t, n);
      const int status_ctx = t == 0 ? 2 : static_cast<int>(tracks.status[tracks.index(t - 1, n)]);
      tracks.status[i] = static_cast<TrackStatus>(dec.DecodeBit(&models->status[status_ctx]));
      const int cls = PositionClass(mode, t);
      for (int a = 0; a < 3; ++a) {
        const int64_t res = internal::DecodeSigned(&dec, &models->position[cls][Bucket(prev_res[a])][a]);
        const int64_t v = PredictPosition(g, mode, n, ref, t, a) + res;
        if (v < -ContainerLimits::kMaxQuantizedCoordinate || v > ContainerLimits::kMaxQuantizedCoordinate) {
          return InvalidData("tracks: node " + std::to_string(n) + " frame " + std::to_string(t) +
                             ": quantised coordinate out of range");
        }
        g.at(n, t, a) = v;
        prev_res[a] = res;
      }
      if (has_rotations) {
        const uint32_t k_ctx = t == 0 ? 4 : rg.at(n, t - 1).largest;
        SmallestThree& s = rg.at(n, t);
        s.largest = internal::DecodeSymbol(&dec, &models->largest[k_ctx]);
        std::array<int64_t, 3> pred;
        const int rcls = PredictRotation(rg, n, t, s.largest, bits, &pred);
        for (int j = 0; j < 3; ++j) {
          const int64_t res = internal::DecodeSigned(&dec, &models->rotation[rcls][Bucket(prev_rot_res[j])][j]);
          const int64_t v = pred[j] + res;
          if (v < -rot_max || v > rot_max) {
            return InvalidData("tracks: node " + std::to_string(n) + " frame " + std::to_string(t) +
                               ": rotation component out of range");
          }
          s.a[j] = v;
          prev_rot_res[j] = res;
        }
      }
    }
    if (dec.consumed() > stream.size() + 8) break;  // garbage: stop early, Finish() reports it
  }
  AMRG_RETURN_IF_ERROR(dec.Finish("tracks"));

  tracks.positions.resize(static_cast<size_t>(nf));
  if (has_rotations) tracks.rotations.resize(static_cast<size_t>(nf));
  for (uint32_t n = 0; n < N; ++n) {
    for (uint32_t t = 0; t < T; ++t) {
      const size_t i = tracks.index(t, n);
      tracks.positions[i] = Vec3(static_cast<double>(g.at(n, t, 0)) * tracks.step,
                                 static_cast<double>(g.at(n, t, 1)) * tracks.step,
                                 static_cast<double>(g.at(n, t, 2)) * tracks.step);
      if (has_rotations) {
        const std::array<double, 4> c = DequantizeRotation(rg.at(n, t), bits);
        tracks.rotations[i] = Eigen::Quaterniond(c[0], c[1], c[2], c[3]);
      }
    }
  }
  return tracks;
}

StatusOr<NodeTracks> QuantizeTracks(const NodeTracks& tracks) {
  AMRG_ASSIGN_OR_RETURN(std::string bytes, EncodeTracks(tracks));
  return DecodeTracks(bytes);
}

}  // namespace amrg

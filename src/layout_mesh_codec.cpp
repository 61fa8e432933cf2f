// A base mesh in its own layout, without Draco: the BMSH own-layout stream
// (docs/FORMAT.md §"Own layout"). Consistent-connectivity segments must give
// back the input's vertex order and face list exactly; Draco keeps both only
// in its sequential mode, whose indices cost 27 bits per triangle on samba
// (edgebreaker: under 2) and whose positions are predicted from the previous
// vertex only. Here the faces are coded in their order against what came
// before them:
// - a face that shares an edge with an earlier face names that edge's rank
//   among the open half-edges (newest first: in a strip or grid order the
//   shared edge is recent), which of its corners starts, and its third
//   vertex: one of the vertices that an open half-edge joins to the shared
//   edge's ends (a fan closing), a recently used vertex, or an index delta;
// - the position of a vertex new in that face is predicted by the
//   parallelogram over the shared edge, any other new vertex by the previous
//   new one.
// The 1.5 coding (LayoutCoding::k15) first asks whether a vertex is the
// smallest one no face has used yet (meshes numbered in face order, as many
// exporters write them, then cost one decision per new vertex), and codes
// the rank and rotation in the context of the previous face's rank, big
// ranks as an offset or as the change from the previous big one (rows).
// Every choice is one adaptive decision of the range coder (entropy.h). The
// encoder and the decoder run the same state updates (LayoutState), so the
// decoder reproduces the encoder's choices; every index, rank and value it
// reads is range-checked, and its work is linear in the triangles (at most
// kMaxCandidates candidates and kCacheSize cache entries per face).
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include "amrg/container.h"
#include "bitstream.h"
#include "codecs.h"
#include "entropy.h"

namespace amrg::internal {
namespace {

constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
constexpr int kCacheBits = 5;
constexpr size_t kCacheSize = size_t{1} << kCacheBits;  // recently used vertices
constexpr size_t kMaxCandidates = 8;                   // per end of the shared edge
constexpr int64_t kMaxQuantized = int64_t{1} << 30;    // |q| per coordinate
constexpr double kMaxFloat = static_cast<double>(std::numeric_limits<float>::max());

struct LayoutModels {
  BitModel attached[2];  // [the previous face was attached]
  IntModel rank;
  SymbolModel<2> rotation[4];  // [previous rotation; 3: none]
  BitModel candidate_hit[2];   // [more than one candidate]
  IntModel candidate_index;
  BitModel cached[2];  // [0: third vertex of an attached face, 1: corner of a detached one]
  SymbolModel<kCacheBits> cache_slot[2];
  IntModel index_delta[2];
  IntModel residual[2][3];  // [0: parallelogram, 1: previous new vertex][axis]
  IntModel color[3];
  // Since 1.5 (LayoutCoding::k15):
  BitModel next_unused[2][2];     // [0: attached third vertex, 1: detached corner][the previous one was a hit]
  BitModel big_rank[4];           // [class of the previous attached face's rank]
  IntModel small_rank[4];         // [same]
  IntModel big_rank_value;        // rank − 16, or the change from the previous big rank
  SymbolModel<2> ranked_rotation[4][4];  // [previous rotation; 3: none][class of this face's rank]
};

// Ranks since 1.5: 0, 1..3, 4..15, 16 and more ("big": a face that attaches
// far back in the open edges, typically the first face of a new row).
constexpr uint32_t kBigRank = 16;
int RankClass(uint64_t rank) { return rank == 0 ? 0 : rank < 4 ? 1 : rank < kBigRank ? 2 : 3; }
enum BigRankMode : uint8_t { kBigRankOffset = 0, kBigRankDelta = 1 };

// The open half-edges (a→b whose twin b→a no face has had yet), by stamp
// (the order they were opened in), with a Fenwick tree over the stamps for
// ranks and per-vertex lists of the open half-edges into and out of each
// vertex, newest first.
class LayoutState {
 public:
  LayoutState(size_t vertices, size_t triangles)
      : fenwick_(3 * triangles + 1, 0),
        from_(3 * triangles),
        to_(3 * triangles),
        opposite_(3 * triangles),
        in_next_(3 * triangles, kNone),
        in_prev_(3 * triangles, kNone),
        out_next_(3 * triangles, kNone),
        out_prev_(3 * triangles, kNone),
        in_head_(vertices, kNone),
        out_head_(vertices, kNone) {
    open_.reserve(64);
  }

  uint32_t Find(uint32_t a, uint32_t b) const {
    const auto it = open_.find(Key(a, b));
    return it == open_.end() ? kNone : it->second;
  }
  uint32_t open_count() const { return open_count_; }
  // Open half-edges newer than `stamp`.
  uint32_t Rank(uint32_t stamp) const { return open_count_ - Prefix(stamp + 1); }
  // The stamp of the open half-edge of rank `rank` (< open_count()).
  uint32_t AtRank(uint32_t rank) const {
    uint32_t k = open_count_ - rank;  // its 1-based position in stamp order
    size_t pos = 0;
    size_t step = 1;
    while (step * 2 < fenwick_.size()) step *= 2;
    for (; step > 0; step /= 2)
      if (pos + step < fenwick_.size() && fenwick_[pos + step] < k) {
        pos += step;
        k -= fenwick_[pos];
      }
    return static_cast<uint32_t>(pos);  // 0-based stamp
  }
  uint32_t from(uint32_t s) const { return from_[s]; }
  uint32_t to(uint32_t s) const { return to_[s]; }
  uint32_t opposite(uint32_t s) const { return opposite_[s]; }

  // Vertices that an open half-edge joins to `u` (x→u) or from `v` (v→y),
  // newest first, at most kMaxCandidates of each, without repeats.
  void Candidates(uint32_t u, uint32_t v, std::vector<uint32_t>* out) const {
    out->clear();
    size_t n = 0;
    for (uint32_t s = in_head_[u]; s != kNone && n < kMaxCandidates; s = in_next_[s], ++n) Add(from_[s], out);
    n = 0;
    for (uint32_t s = out_head_[v]; s != kNone && n < kMaxCandidates; s = out_next_[s], ++n) Add(to_[s], out);
  }

  // After face (a, b, c): each of its half-edges closes its open twin, or
  // opens (replacing an open half-edge of the same direction: a non-manifold
  // or flipped neighbour).
  void AddFace(const Triangle& f) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = f[k], b = f[(k + 1) % 3], c = f[(k + 2) % 3];
      const uint32_t twin = Find(b, a);
      if (twin != kNone) {
        Close(twin);
        continue;
      }
      const uint32_t same = Find(a, b);
      if (same != kNone) Close(same);
      Open(a, b, c);
    }
  }

 private:
  static uint64_t Key(uint32_t a, uint32_t b) { return (uint64_t{a} << 32) | b; }
  static void Add(uint32_t x, std::vector<uint32_t>* out) {
    if (std::find(out->begin(), out->end(), x) == out->end()) out->push_back(x);
  }
  uint32_t Prefix(size_t n) const {  // open stamps < n
    uint32_t sum = 0;
    for (size_t i = n; i > 0; i -= i & (~i + 1)) sum += fenwick_[i];
    return sum;
  }
  void Bump(uint32_t stamp, int delta) {
    for (size_t i = size_t{stamp} + 1; i < fenwick_.size(); i += i & (~i + 1))
      fenwick_[i] = static_cast<uint32_t>(static_cast<int64_t>(fenwick_[i]) + delta);
  }
  void Open(uint32_t a, uint32_t b, uint32_t c) {
    const uint32_t s = next_stamp_++;
    from_[s] = a, to_[s] = b, opposite_[s] = c;
    open_.emplace(Key(a, b), s);
    Bump(s, +1);
    ++open_count_;
    in_next_[s] = in_head_[b];
    if (in_head_[b] != kNone) in_prev_[in_head_[b]] = s;
    in_head_[b] = s;
    out_next_[s] = out_head_[a];
    if (out_head_[a] != kNone) out_prev_[out_head_[a]] = s;
    out_head_[a] = s;
  }
  void Close(uint32_t s) {
    open_.erase(Key(from_[s], to_[s]));
    Bump(s, -1);
    --open_count_;
    Unlink(s, in_next_, in_prev_, in_head_[to_[s]]);
    Unlink(s, out_next_, out_prev_, out_head_[from_[s]]);
  }
  static void Unlink(uint32_t s, std::vector<uint32_t>& next, std::vector<uint32_t>& prev, uint32_t& head) {
    if (prev[s] != kNone) next[prev[s]] = next[s];
    else head = next[s];
    if (next[s] != kNone) prev[next[s]] = prev[s];
    next[s] = prev[s] = kNone;
  }

  std::unordered_map<uint64_t, uint32_t> open_;  // half-edge → stamp
  std::vector<uint32_t> fenwick_;
  std::vector<uint32_t> from_, to_, opposite_;
  std::vector<uint32_t> in_next_, in_prev_, out_next_, out_prev_;
  std::vector<uint32_t> in_head_, out_head_;
  uint32_t next_stamp_ = 0;
  uint32_t open_count_ = 0;
};

// Recently used vertices, most recent first.
class VertexCache {
 public:
  int Find(uint32_t v) const {
    for (size_t i = 0; i < size_; ++i)
      if (slot_[i] == v) return static_cast<int>(i);
    return -1;
  }
  uint32_t at(size_t i) const { return slot_[i]; }
  size_t size() const { return size_; }
  void Use(uint32_t v) {
    int i = Find(v);
    if (i < 0) i = static_cast<int>(std::min(size_, kCacheSize - 1)), size_ = std::min(size_ + 1, kCacheSize);
    for (; i > 0; --i) slot_[i] = slot_[i - 1];
    slot_[0] = v;
  }

 private:
  std::array<uint32_t, kCacheSize> slot_{};
  size_t size_ = 0;
};

using Quantized = std::array<int64_t, 3>;

// The predictions of a new vertex: the parallelogram over the shared edge
// (v, u) of the face that opened it (opposite vertex d), or the previous new
// vertex (the origin before the first).
Quantized Parallelogram(const std::vector<Quantized>& q, uint32_t v, uint32_t u, uint32_t d) {
  return {q[v][0] + q[u][0] - q[d][0], q[v][1] + q[u][1] - q[d][1], q[v][2] + q[u][2] - q[d][2]};
}
Quantized PreviousNew(const std::vector<Quantized>& q, uint32_t last_new) {
  return last_new == kNone ? Quantized{0, 0, 0} : q[last_new];
}

// One encoding of the validated mesh; `big_rank_mode` only for k15.
std::string EncodeLayoutStream(const Frame& mesh, int position_bits, bool with_colors, LayoutCoding coding,
                               BigRankMode big_rank_mode) {
  const size_t V = mesh.positions.size(), F = mesh.triangles.size();
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Vec3& p : mesh.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const double side = (hi - lo).maxCoeff();
  const double step = side > 0 ? side / static_cast<double>((int64_t{1} << position_bits) - 1) : 1.0;
  std::vector<Quantized> q(V);
  for (size_t v = 0; v < V; ++v)
    for (int a = 0; a < 3; ++a) q[v][a] = std::llround((mesh.positions[v][a] - lo[a]) / step);

  std::string out;
  ByteWriter w(&out);
  for (int a = 0; a < 3; ++a) w.PutF64(lo[a]);
  w.PutF64(step);
  const bool k15 = coding == LayoutCoding::k15;
  if (k15) w.PutU8(big_rank_mode);
  RangeEncoder enc;
  LayoutModels m;
  LayoutState state(V, F);
  VertexCache cache;
  std::vector<uint8_t> coded(V, 0);
  std::vector<uint32_t> candidates;
  uint32_t last_new = kNone, ref = 0;
  int previous_rotation = 3;
  int previous_attached = 0;
  uint32_t next_unused = 0;  // the smallest vertex no face has used yet
  int previous_next_hit = 0, previous_rank_class = 0;
  int64_t last_big_rank = 0;
  auto code_vertex = [&](uint32_t x, uint32_t reference, int ctx) {
    if (k15) {
      while (next_unused < V && coded[next_unused]) ++next_unused;
      const bool hit = x == next_unused;
      enc.EncodeBit(&m.next_unused[ctx][previous_next_hit], hit);
      previous_next_hit = hit;
      if (hit) return;
    }
    const int slot = cache.Find(x);
    enc.EncodeBit(&m.cached[ctx], slot >= 0);
    if (slot >= 0) EncodeSymbol(&enc, &m.cache_slot[ctx], static_cast<uint32_t>(slot));
    else EncodeSigned(&enc, &m.index_delta[ctx], int64_t{x} - int64_t{reference});
  };
  auto code_position = [&](uint32_t x, const Quantized& prediction, int ctx) {
    for (int a = 0; a < 3; ++a) EncodeSigned(&enc, &m.residual[ctx][a], q[x][a] - prediction[a]);
    coded[x] = 1;
    last_new = x;
  };
  for (const Triangle& f : mesh.triangles) {
    uint32_t shared = kNone;
    int rotation = 0;
    for (int k = 0; k < 3; ++k) {
      const uint32_t s = state.Find(f[(k + 1) % 3], f[k]);  // open u→v, the face has v→u
      if (s != kNone && (shared == kNone || s > shared)) shared = s, rotation = k;
    }
    enc.EncodeBit(&m.attached[previous_attached], shared != kNone);
    if (shared != kNone) {
      const uint32_t rank = state.Rank(shared);
      if (!k15) {
        EncodeUnsigned(&enc, &m.rank, rank);
        EncodeSymbol(&enc, &m.rotation[previous_rotation], static_cast<uint32_t>(rotation));
      } else {
        const bool big = rank >= kBigRank;
        enc.EncodeBit(&m.big_rank[previous_rank_class], big);
        if (!big) EncodeUnsigned(&enc, &m.small_rank[previous_rank_class], rank);
        else if (big_rank_mode == kBigRankOffset) EncodeUnsigned(&enc, &m.big_rank_value, rank - kBigRank);
        else EncodeSigned(&enc, &m.big_rank_value, int64_t{rank} - last_big_rank);
        if (big) last_big_rank = rank;
        previous_rank_class = RankClass(rank);
        EncodeSymbol(&enc, &m.ranked_rotation[previous_rotation][previous_rank_class], static_cast<uint32_t>(rotation));
      }
      const uint32_t v = f[rotation], u = f[(rotation + 1) % 3], third = f[(rotation + 2) % 3];
      state.Candidates(u, v, &candidates);
      const auto hit = std::find(candidates.begin(), candidates.end(), third);
      if (!candidates.empty()) enc.EncodeBit(&m.candidate_hit[candidates.size() > 1], hit != candidates.end());
      if (hit != candidates.end()) EncodeUnsigned(&enc, &m.candidate_index, static_cast<uint64_t>(hit - candidates.begin()));
      else code_vertex(third, v, 0);
      if (!coded[third]) {
        code_position(third, Parallelogram(q, v, u, state.opposite(shared)), 0);
      }
    } else {
      for (int c = 0; c < 3; ++c) {
        code_vertex(f[c], ref, 1);
        ref = f[c];
        if (!coded[f[c]]) code_position(f[c], PreviousNew(q, last_new), 1);
      }
    }
    previous_attached = shared != kNone;
    previous_rotation = shared != kNone ? rotation : 3;
    ref = f[2];
    for (int c = 0; c < 3; ++c) cache.Use(f[c]);
    state.AddFace(f);
  }
  for (uint32_t x = 0; x < V; ++x)  // vertices no face uses, in index order
    if (!coded[x]) code_position(x, PreviousNew(q, last_new), 1);
  if (with_colors) {
    std::array<int64_t, 3> previous{0, 0, 0};
    for (const Rgb8& c : mesh.colors) {
      const std::array<int64_t, 3> value{c.r, c.g, c.b};
      for (int a = 0; a < 3; ++a) EncodeSigned(&enc, &m.color[a], value[a] - previous[a]);
      previous = value;
    }
  }
  out += enc.Finish();
  return out;
}

}  // namespace

StatusOr<std::string> EncodeLayoutMesh(const Frame& mesh, int position_bits, bool with_colors, LayoutCoding coding) {
  const size_t V = mesh.positions.size(), F = mesh.triangles.size();
  if (position_bits < 1 || position_bits > 30) return InvalidArgument("own-layout mesh: position_bits must be in 1..30");
  if (F == 0 || V == 0) return InvalidArgument("own-layout mesh: no triangle");
  if (with_colors && mesh.colors.size() != V) return InvalidArgument("own-layout mesh: one colour per vertex expected");
  for (const Vec3& p : mesh.positions)
    if (!p.allFinite() || p.cwiseAbs().maxCoeff() > kMaxFloat)
      return InvalidArgument("own-layout mesh: a position is not finite or beyond the float range");
  for (const Triangle& t : mesh.triangles)
    if (t[0] >= V || t[1] >= V || t[2] >= V) return InvalidArgument("own-layout mesh: a triangle names a vertex out of range");
  if (coding == LayoutCoding::k14) return EncodeLayoutStream(mesh, position_bits, with_colors, coding, kBigRankOffset);
  // Both ways of coding the big ranks; the smaller stream is kept.
  std::string offset = EncodeLayoutStream(mesh, position_bits, with_colors, coding, kBigRankOffset);
  std::string delta = EncodeLayoutStream(mesh, position_bits, with_colors, coding, kBigRankDelta);
  return delta.size() < offset.size() ? delta : offset;
}

uint64_t EstimateLayoutMeshDecodeBytes(uint64_t vertices, uint64_t triangles) {
  // The Frame (positions, colours, triangles) and the quantised positions,
  // then per half-edge its hash entry, Fenwick cell, ends, opposite vertex
  // and list links (every half-edge open at once, at worst).
  constexpr uint64_t kPerVertex = 24 + 24 + 24 + 8 + 1, kPerTriangle = 12 + 3 * (64 + 4 + 12 + 16);
  return kPerVertex * vertices + kPerTriangle * triangles;
}

StatusOr<Frame> DecodeLayoutMesh(std::string_view bytes, uint32_t vertex_count, uint32_t triangle_count,
                                 bool with_colors, LayoutCoding coding) {
  ByteReader r(bytes);
  Vec3 origin;
  double step = 0;
  for (int a = 0; a < 3; ++a) AMRG_RETURN_IF_ERROR(r.ReadF64(&origin[a]));
  AMRG_RETURN_IF_ERROR(r.ReadF64(&step));
  if (!origin.allFinite() || origin.cwiseAbs().maxCoeff() > kMaxFloat)
    return InvalidData("own-layout mesh: origin is not finite or beyond the float range");
  if (!std::isfinite(step) || step <= 0 || step > kMaxFloat)
    return InvalidData("own-layout mesh: step is not finite, > 0 and within the float range");
  const bool k15 = coding == LayoutCoding::k15;
  uint8_t big_rank_mode = kBigRankOffset;
  if (k15) {
    AMRG_RETURN_IF_ERROR(r.ReadU8(&big_rank_mode));
    if (big_rank_mode > kBigRankDelta) return InvalidData("own-layout mesh: big-rank mode " + std::to_string(big_rank_mode));
  }
  if (vertex_count == 0 || triangle_count == 0) return InvalidData("own-layout mesh: no vertex or no triangle");
  const std::string_view stream = r.rest();
  AMRG_RETURN_IF_ERROR(CheckItemDensity(uint64_t{vertex_count} + 3ull * triangle_count, stream.size(), "own-layout mesh"));
  const size_t V = vertex_count, F = triangle_count;
  RangeDecoder dec(stream);
  LayoutModels m;
  LayoutState state(V, F);
  VertexCache cache;
  std::vector<Quantized> q(V);
  std::vector<uint8_t> decoded(V, 0);
  std::vector<uint32_t> candidates;
  Frame frame;
  frame.triangles.resize(F);
  uint32_t last_new = kNone, ref = 0;
  int previous_rotation = 3;
  int previous_attached = 0;
  uint32_t next_unused = 0;
  int previous_next_hit = 0, previous_rank_class = 0;
  int64_t last_big_rank = 0;
  auto bad = [](size_t f, const std::string& what) {
    return InvalidData("own-layout mesh: triangle " + std::to_string(f) + ": " + what);
  };
  // A vertex index: a cache slot or a delta from `reference`.
  auto read_vertex = [&](uint32_t reference, int ctx, size_t f, uint32_t* x) -> Status {
    if (k15) {
      while (next_unused < V && decoded[next_unused]) ++next_unused;
      previous_next_hit = dec.DecodeBit(&m.next_unused[ctx][previous_next_hit]);
      if (previous_next_hit) {
        if (next_unused >= V) return bad(f, "the next unused vertex, but every vertex is used");
        *x = next_unused;
        return Status::Ok();
      }
    }
    if (dec.DecodeBit(&m.cached[ctx])) {
      const uint32_t slot = DecodeSymbol(&dec, &m.cache_slot[ctx]);
      if (slot >= cache.size()) return bad(f, "cache slot " + std::to_string(slot) + " is empty");
      *x = cache.at(slot);
      return Status::Ok();
    }
    const int64_t value = int64_t{reference} + DecodeSigned(&dec, &m.index_delta[ctx]);
    if (value < 0 || value >= static_cast<int64_t>(V))
      return bad(f, "vertex " + std::to_string(value) + " of " + std::to_string(V));
    *x = static_cast<uint32_t>(value);
    return Status::Ok();
  };
  auto read_position = [&](uint32_t x, const Quantized& prediction, int ctx, size_t f) -> Status {
    for (int a = 0; a < 3; ++a) {
      q[x][a] = prediction[a] + DecodeSigned(&dec, &m.residual[ctx][a]);
      if (q[x][a] < -kMaxQuantized || q[x][a] > kMaxQuantized) return bad(f, "a position is out of range");
    }
    decoded[x] = 1;
    last_new = x;
    return Status::Ok();
  };
  for (size_t f = 0; f < F; ++f) {
    Triangle& t = frame.triangles[f];
    const bool attached = dec.DecodeBit(&m.attached[previous_attached]);
    int rotation = 3;
    if (attached) {
      int64_t rank = 0;
      if (!k15) {
        rank = static_cast<int64_t>(DecodeUnsigned(&dec, &m.rank));
      } else if (!dec.DecodeBit(&m.big_rank[previous_rank_class])) {
        rank = static_cast<int64_t>(DecodeUnsigned(&dec, &m.small_rank[previous_rank_class]));
        if (rank >= kBigRank) return bad(f, "a small edge rank of " + std::to_string(rank));
      } else {
        rank = big_rank_mode == kBigRankOffset ? kBigRank + static_cast<int64_t>(DecodeUnsigned(&dec, &m.big_rank_value))
                                               : last_big_rank + DecodeSigned(&dec, &m.big_rank_value);
        if (rank < kBigRank) return bad(f, "a big edge rank of " + std::to_string(rank));
        last_big_rank = rank;
      }
      if (rank >= state.open_count())
        return bad(f, "edge rank " + std::to_string(rank) + " of " + std::to_string(state.open_count()) + " open edges");
      const uint32_t shared = state.AtRank(static_cast<uint32_t>(rank));
      if (!k15) {
        rotation = static_cast<int>(DecodeSymbol(&dec, &m.rotation[previous_rotation]));
      } else {
        previous_rank_class = RankClass(static_cast<uint64_t>(rank));
        rotation = static_cast<int>(DecodeSymbol(&dec, &m.ranked_rotation[previous_rotation][previous_rank_class]));
      }
      if (rotation > 2) return bad(f, "rotation 3");
      const uint32_t u = state.from(shared), v = state.to(shared);
      state.Candidates(u, v, &candidates);
      uint32_t third = kNone;
      if (!candidates.empty() && dec.DecodeBit(&m.candidate_hit[candidates.size() > 1])) {
        const uint64_t index = DecodeUnsigned(&dec, &m.candidate_index);
        if (index >= candidates.size())
          return bad(f, "candidate " + std::to_string(index) + " of " + std::to_string(candidates.size()));
        third = candidates[index];
      } else {
        AMRG_RETURN_IF_ERROR(read_vertex(v, 0, f, &third));
      }
      t[rotation] = v, t[(rotation + 1) % 3] = u, t[(rotation + 2) % 3] = third;
      if (!decoded[third]) {
        AMRG_RETURN_IF_ERROR(read_position(third, Parallelogram(q, v, u, state.opposite(shared)), 0, f));
      }
    } else {
      for (int c = 0; c < 3; ++c) {
        AMRG_RETURN_IF_ERROR(read_vertex(ref, 1, f, &t[c]));
        ref = t[c];
        if (!decoded[t[c]]) AMRG_RETURN_IF_ERROR(read_position(t[c], PreviousNew(q, last_new), 1, f));
      }
    }
    previous_attached = attached;
    previous_rotation = rotation;
    ref = t[2];
    for (int c = 0; c < 3; ++c) cache.Use(t[c]);
    state.AddFace(t);
    if (dec.overrun()) return InvalidData("own-layout mesh: the stream ends early (triangle " + std::to_string(f) + ")");
  }
  for (uint32_t x = 0; x < V; ++x)
    if (!decoded[x]) AMRG_RETURN_IF_ERROR(read_position(x, PreviousNew(q, last_new), 1, F));
  frame.positions.resize(V);
  for (size_t x = 0; x < V; ++x) {
    for (int a = 0; a < 3; ++a) frame.positions[x][a] = origin[a] + static_cast<double>(q[x][a]) * step;
    if (!frame.positions[x].allFinite() || frame.positions[x].cwiseAbs().maxCoeff() > kMaxFloat)
      return InvalidData("own-layout mesh: vertex " + std::to_string(x) + " is not finite");
  }
  if (with_colors) {
    frame.colors.resize(V);
    std::array<int64_t, 3> value{0, 0, 0};
    for (size_t x = 0; x < V; ++x) {
      for (int a = 0; a < 3; ++a) {
        value[a] += DecodeSigned(&dec, &m.color[a]);
        if (value[a] < 0 || value[a] > 255)
          return InvalidData("own-layout mesh: colour of vertex " + std::to_string(x) + " out of 0..255");
      }
      frame.colors[x] = Rgb8{static_cast<uint8_t>(value[0]), static_cast<uint8_t>(value[1]), static_cast<uint8_t>(value[2])};
    }
  }
  AMRG_RETURN_IF_ERROR(dec.Finish("own-layout mesh"));
  return frame;
}

}  // namespace amrg::internal

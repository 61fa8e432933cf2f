// Fuzz target: round trips (the meshoptimizer codecfuzz model).
//
// The bytes drive a generator of synthetic node tracks (counts, step,
// rotation bits, positions as jumps of any size, rotations, statuses) and of
// a graph description and skin binding over a small fixed base mesh. Then:
//  1. EncodeTracks → DecodeTracks: every position within step/2 of the
//     input, rotations within the quantisation error, statuses equal; and
//     the decode is canonical (encoding it again decodes to it bit-exactly).
//  2. A one- or two-segment EncodedSequence with those tracks, over a base
//     mesh in Draco's coding or the own exact layout (one input bit), goes
//     through WriteContainer: whatever the writer accepts, ReadContainer must
//     read back Equal, and every frame must decode (skin and paper). Equal
//     compares the tracks bit for bit, so an accepted file proves the decode
//     canonical too; only where the writer refuses is it re-encoded alone.
// Input the writers refuse (a position beyond the quantiser's range, a graph
// the format cannot hold) must be refused with an error, never a crash.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "amrg/codec.h"
#include "amrg/container.h"
#include "fuzz_util.h"

namespace {
using namespace amrg;

// Reads little pieces of the input; zeros once it is used up.
class ByteSource {
 public:
  ByteSource(const uint8_t* data, size_t size) : p_(data), end_(data + size) {}
  uint8_t U8() { return p_ < end_ ? *p_++ : 0; }
  uint16_t U16() { return static_cast<uint16_t>(U8() | (U8() << 8)); }
  int16_t I16() { return static_cast<int16_t>(U16()); }
  uint32_t U32() { return static_cast<uint32_t>(U16()) | (static_cast<uint32_t>(U16()) << 16); }
  bool empty() const { return p_ >= end_; }

 private:
  const uint8_t* p_;
  const uint8_t* end_;
};

// An octahedron with a UV per corner: small, closed, encodes in microseconds.
// exact_layout: the own layout's coding (consistent segments) instead of
// Draco's (tracked ones).
const EncodedBaseMesh& BaseMesh(bool exact_layout) {
  static const auto make = [](bool exact) {
    Frame f;
    f.positions = {Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(0, 1, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(0, 0, -1)};
    f.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
    for (size_t i = 0; i < f.triangles.size(); ++i) {
      for (int c = 0; c < 3; ++c) f.uvs.emplace_back(0.1 * i + 0.03 * c, 0.5 + 0.1 * c);
      f.uv_triangles.push_back({uint32_t(3 * i), uint32_t(3 * i + 1), uint32_t(3 * i + 2)});
    }
    BaseMeshOptions options;
    options.exact_layout = exact;
    StatusOr<EncodedBaseMesh> m = EncodeBaseMeshCanonical(f, options);
    AMRG_FUZZ_CHECK(m.ok());
    return std::move(m).value();
  };
  static const EncodedBaseMesh draco = make(false), layout = make(true);
  return exact_layout ? layout : draco;
}

NodeTracks MakeTracks(ByteSource& in) {
  NodeTracks tr;
  tr.node_count = 1 + in.U8() % 24;
  tr.frame_count = 1 + in.U8() % 24;
  const uint8_t step_byte = in.U8();
  tr.step = std::pow(10.0, -static_cast<int>(step_byte % 9)) * (1.0 + (step_byte >> 4) / 16.0);
  tr.rotation_bits = 8 + in.U8() % 17;
  const bool rotations = in.U8() & 1;
  // Jumps between frames: a few steps, many, or up to the quantiser's range.
  const double scale = tr.step * std::pow(16.0, in.U8() % 8);
  const size_t n = static_cast<size_t>(tr.node_count) * tr.frame_count;
  tr.positions.resize(n);
  tr.status.resize(n);
  if (rotations) tr.rotations.resize(n);
  for (uint32_t t = 0; t < tr.frame_count; ++t) {
    for (uint32_t k = 0; k < tr.node_count; ++k) {
      const size_t i = tr.index(t, k);
      const Vec3 previous = t == 0 ? Vec3::Zero() : tr.positions[tr.index(t - 1, k)];
      // A sub-step offset as well, so that rounding is exercised.
      tr.positions[i] = previous + Vec3(in.I16(), in.I16(), in.I16()) * scale / 256.0 +
                        Vec3(in.U8(), in.U8(), in.U8()) * (tr.step / 255.0);
      const uint8_t s = in.U8();
      tr.status[i] = (s & 3) == 3 ? TrackStatus::kPredicted : TrackStatus::kMatched;
      if (rotations) {
        tr.rotations[i] = Eigen::Quaterniond(in.I16(), in.I16(), in.I16(), in.I16());
        if (tr.rotations[i].squaredNorm() == 0) tr.rotations[i] = Eigen::Quaterniond::Identity();
      }
    }
  }
  return tr;
}

void CheckTrackRoundTrip(const NodeTracks& in, const NodeTracks& out) {
  AMRG_FUZZ_CHECK(out.node_count == in.node_count && out.frame_count == in.frame_count);
  AMRG_FUZZ_CHECK(out.step == in.step);
  // rotation_bits is stored only with rotations.
  AMRG_FUZZ_CHECK(in.rotations.empty() || out.rotation_bits == in.rotation_bits);
  AMRG_FUZZ_CHECK(out.status == in.status);
  AMRG_FUZZ_CHECK(out.positions.size() == in.positions.size());
  for (size_t i = 0; i < in.positions.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      const double x = in.positions[i][a], y = out.positions[i][a];
      // step/2, plus the rounding of x/step and q*step in doubles.
      AMRG_FUZZ_CHECK(std::fabs(x - y) <= 0.5 * in.step * (1 + 1e-9) + 4e-16 * std::fabs(x));
    }
  }
  AMRG_FUZZ_CHECK(out.rotations.size() == in.rotations.size());
  // Smallest three: each stored component within half a quantisation step of
  // (1/sqrt 2) / (2^(bits-1) - 1); the angle between the two rotations stays
  // below a few such steps.
  const double q = (1.0 / std::sqrt(2.0)) / ((1 << (in.rotation_bits - 1)) - 1);
  for (size_t i = 0; i < in.rotations.size(); ++i) {
    const double dot = std::fabs(in.rotations[i].normalized().dot(out.rotations[i]));
    AMRG_FUZZ_CHECK(std::fabs(out.rotations[i].norm() - 1.0) < 1e-9);
    AMRG_FUZZ_CHECK(1.0 - dot <= 8.0 * q * q + 1e-12);
  }
}

// Encoding decoded tracks again decodes to them bit for bit (rotation ties
// included: QuantizeRotationCanonical).
void CheckCanonical(const NodeTracks& decoded) {
  StatusOr<std::string> again = EncodeTracks(decoded);
  AMRG_FUZZ_CHECK_OK(again);
  StatusOr<NodeTracks> redecoded = DecodeTracks(*again);
  AMRG_FUZZ_CHECK_OK(redecoded);
  AMRG_FUZZ_CHECK(redecoded->positions == decoded.positions);
  AMRG_FUZZ_CHECK(redecoded->status == decoded.status);
  for (size_t i = 0; i < decoded.rotations.size(); ++i) {
    const Eigen::Vector4d a = decoded.rotations[i].coeffs(), b = redecoded->rotations[i].coeffs();
    if (a == b) continue;
    std::fprintf(stderr, "rotation %zu (bits %d): decoded (%.17g %.17g %.17g %.17g), re-decoded (%.17g %.17g %.17g %.17g)\n",
                 i, decoded.rotation_bits, a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]);
    std::abort();
  }
}

GraphDescription MakeGraph(ByteSource& in, uint32_t nodes, size_t vertices) {
  GraphDescription g;
  g.nodes.resize(nodes);
  for (uint32_t k = 0; k < nodes; ++k) {
    GraphNode& node = g.nodes[k];
    node.level = static_cast<uint8_t>(in.U8() % 5);
    node.interval = in.U8() % (1u << node.level);
    // Mostly valid; 254 names a node out of range (the writer must refuse it).
    const uint8_t parent = in.U8();
    node.parent = parent == 255 ? kInvalidIndex : parent == 254 ? nodes : parent % nodes;
    if (node.parent == k) node.parent = kInvalidIndex;
    const int lower = in.U8() % 4;
    for (int j = 0; j < lower; ++j) {
      const uint8_t m = in.U8();
      node.lower_neighbors.push_back(m == 254 ? nodes : m % nodes);
    }
  }
  if (in.U8() & 1) {
    g.vertex_node.resize(vertices);
    for (uint32_t& v : g.vertex_node) {
      const uint8_t b = in.U8();
      v = b == 255 ? kInvalidIndex : b % nodes;
    }
  }
  return g;
}

SkinBinding MakeBinding(ByteSource& in, uint32_t nodes, size_t vertices) {
  SkinBinding b;
  if (!(in.U8() & 1)) return b;  // none stored: BindSegments derives it
  b.weight_one = static_cast<uint16_t>(1 + in.U16() % 65535);
  b.vertices.resize(vertices);
  for (auto& v : b.vertices) {
    const int used = in.U8() % (SkinBinding::kMaxInfluences + 1);
    uint32_t left = b.weight_one;
    for (int i = 0; i < used && left > 0; ++i) {
      const uint32_t w = i + 1 == used ? left : 1 + in.U16() % left;
      v[i] = {in.U8() % nodes, static_cast<uint16_t>(w)};
      left -= w;
    }
  }
  return b;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ByteSource in(data, size);
  const NodeTracks tracks = MakeTracks(in);
  StatusOr<std::string> encoded = EncodeTracks(tracks);
  if (!encoded.ok()) {
    AMRG_FUZZ_CHECK(encoded.status().code() == StatusCode::kInvalidArgument);
    return 0;
  }
  StatusOr<NodeTracks> decoded = DecodeTracks(*encoded);
  AMRG_FUZZ_CHECK_OK(decoded);
  CheckTrackRoundTrip(tracks, *decoded);

  // A sequence of one or two segments around the decoded (canonical) tracks.
  EncodedSequence seq;
  seq.fps = in.U8();
  seq.encoder = "fuzz";
  const uint8_t shape = in.U8();
  const int segments = 1 + (shape & 1);
  const EncodedBaseMesh& base = BaseMesh(shape & 2);
  const size_t vertices = base.mesh.positions.size();
  for (int k = 0; k < segments; ++k) {
    EncodedSegment s;
    s.first_frame = seq.frame_count;
    s.frame_count = decoded->frame_count;
    s.base_mesh = base;
    s.tracks = *decoded;
    s.graph = MakeGraph(in, s.tracks.node_count, vertices);
    s.binding = MakeBinding(in, s.tracks.node_count, vertices);
    seq.frame_count += s.frame_count;
    seq.segments.push_back(std::move(s));
  }
  if (in.U8() & 1) {
    for (uint32_t t = 0; t < seq.frame_count; ++t) seq.frame_names.push_back("f" + std::to_string(t) + ".obj");
  }
  StatusOr<std::string> file = WriteContainer(seq);
  if (!file.ok()) {
    AMRG_FUZZ_CHECK(file.status().code() == StatusCode::kInvalidArgument);
    CheckCanonical(*decoded);
    return 0;
  }
  StatusOr<EncodedSequence> read = ReadContainer(*file);
  AMRG_FUZZ_CHECK_OK(read);
  std::string difference;
  if (!Equal(seq, *read, &difference)) {
    std::fprintf(stderr, "read back differs at %s\n", difference.c_str());
    std::abort();
  }
  // Whatever the writer accepts can be bound (it refuses a segment with no
  // binding and no vertex with a node).
  const Status bound = BindSegments(*read);
  if (!bound.ok()) {
    std::fprintf(stderr, "BindSegments: %s\n", bound.message().c_str());
    std::abort();
  }
  for (uint32_t t = 0; t < read->frame_count; ++t) {
    for (ReconstructMethod method : {ReconstructMethod::kSkin, ReconstructMethod::kPaper}) {
      StatusOr<Frame> frame = DecodeFrame(*read, t, method);
      // The paper's method moves each node's submesh: it needs vertex_node.
      const EncodedSegment& segment = read->segments[t < read->segments[0].frame_count ? 0 : 1];
      if (method == ReconstructMethod::kPaper && segment.graph.vertex_node.empty() && !frame.ok()) continue;
      AMRG_FUZZ_CHECK_OK(frame);
      AMRG_FUZZ_CHECK(frame->positions.size() == vertices);
      fuzz::CheckFrameInvariants(*frame);
    }
  }
  return 0;
}

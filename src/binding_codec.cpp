// Graph description (GRPH) and skin binding (SKIN) payloads
// (docs/FORMAT.md §GRPH, §SKIN).
//
// Both per-vertex lists follow the canonical base mesh's vertex order, which
// is Draco's traversal order: consecutive vertices are mostly neighbours on
// the surface, so each vertex is predicted from the previous one (its node
// label, its influences and their weights).
#include <algorithm>
#include <memory>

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

// GRPH flag bits. On-disk values: must not change.
constexpr uint8_t kGraphHasVertexNodes = 1u << 0;
constexpr uint8_t kGraphKnownFlags = kGraphHasVertexNodes;

// Vertex-node label symbols: 0..3 = the label at that position of the
// move-to-front list of recent labels, 4 = a new label follows.
constexpr uint32_t kLabelRecent = 4;
constexpr uint32_t kLabelEscape = 4;

struct LabelModels {
  SymbolModel<3> symbol[2];  // [previous symbol was 0]
  IntModel label;            // label + 1 (0 = kInvalidIndex)
};

class RecentLabels {
 public:
  RecentLabels() { labels_.fill(kInvalidIndex); }
  // Position of `label` in the list, or kLabelEscape.
  uint32_t Find(uint32_t label) const {
    for (uint32_t i = 0; i < kLabelRecent; ++i) {
      if (labels_[i] == label) return i;
    }
    return kLabelEscape;
  }
  uint32_t at(uint32_t i) const { return labels_[i]; }
  void MoveToFront(uint32_t label) {
    uint32_t i = Find(label);
    if (i == kLabelEscape) i = kLabelRecent - 1;
    for (; i > 0; --i) labels_[i] = labels_[i - 1];
    labels_[0] = label;
  }

 private:
  std::array<uint32_t, kLabelRecent> labels_;
};

// Skin influence symbols: 0..3 = same node as the previous vertex's
// influence of that slot, 4 = a new node follows.
constexpr uint32_t kInfluenceNew = 4;

struct SkinModels {
  SymbolModel<3> count[SkinBinding::kMaxInfluences + 1];  // [previous vertex's count]
  SymbolModel<3> source[SkinBinding::kMaxInfluences];     // [slot]
  IntModel node;                                           // new node index
  IntModel weight_delta[SkinBinding::kMaxInfluences];      // [slot], vs the same node's previous weight
  IntModel weight_new[SkinBinding::kMaxInfluences];        // [slot]
};

int InfluenceCount(const std::array<SkinInfluence, SkinBinding::kMaxInfluences>& v) {
  int c = 0;
  while (c < SkinBinding::kMaxInfluences && v[c].weight > 0) ++c;
  return c;
}

}  // namespace

// ---------------------------------------------------------------------------
// GRPH
// ---------------------------------------------------------------------------

StatusOr<std::string> EncodeGraph(const GraphDescription& graph) {
  const size_t n = graph.nodes.size();
  if (n > ContainerLimits::kMaxNodes) {
    return InvalidArgument("graph: " + std::to_string(n) + " nodes exceed the limit " +
                           std::to_string(ContainerLimits::kMaxNodes));
  }
  if (graph.vertex_node.size() > ContainerLimits::kMaxVertices) {
    return InvalidArgument("graph: vertex_node has more entries than the vertex limit");
  }
  std::string out;
  ByteWriter w(&out);
  w.PutVarint(n);
  for (size_t i = 0; i < n; ++i) {
    const GraphNode& node = graph.nodes[i];
    const std::string where = "graph: node " + std::to_string(i) + ": ";
    if (node.level > ContainerLimits::kMaxLevel) return InvalidArgument(where + "level above 30");
    if (node.interval >= (uint64_t{1} << node.level)) {
      return InvalidArgument(where + "interval " + std::to_string(node.interval) + " not below 2^level");
    }
    if (node.parent != kInvalidIndex && (node.parent >= n || node.parent == i)) {
      return InvalidArgument(where + "invalid parent " + std::to_string(node.parent));
    }
    if (node.lower_neighbors.size() > ContainerLimits::kMaxLowerNeighbors) {
      return InvalidArgument(where + "more than 1024 lower neighbours");
    }
    w.PutU8(node.level);
    w.PutVarint(node.interval);
    w.PutVarint(node.parent == kInvalidIndex ? 0 : uint64_t{node.parent} + 1);
    w.PutVarint(node.lower_neighbors.size());
    for (uint32_t m : node.lower_neighbors) {
      if (m >= n) return InvalidArgument(where + "lower neighbour " + std::to_string(m) + " out of range");
      // Signed difference to the node itself: neighbours are usually numbered nearby.
      w.PutSignedVarint(static_cast<int64_t>(m) - static_cast<int64_t>(i));
    }
  }
  w.PutU8(graph.vertex_node.empty() ? 0 : kGraphHasVertexNodes);
  if (!graph.vertex_node.empty()) {
    w.PutVarint(graph.vertex_node.size());
    auto models = std::make_unique<LabelModels>();
    RangeEncoder enc;
    RecentLabels recent;
    int prev_zero = 0;
    for (size_t v = 0; v < graph.vertex_node.size(); ++v) {
      const uint32_t label = graph.vertex_node[v];
      if (label != kInvalidIndex && label >= n) {
        return InvalidArgument("graph: vertex_node[" + std::to_string(v) + "] = " + std::to_string(label) +
                               " is not a node");
      }
      const uint32_t s = recent.Find(label);
      internal::EncodeSymbol(&enc, &models->symbol[prev_zero], s);
      if (s == kLabelEscape) {
        internal::EncodeUnsigned(&enc, &models->label, label == kInvalidIndex ? 0 : uint64_t{label} + 1);
      }
      recent.MoveToFront(label);
      prev_zero = s == 0 ? 1 : 0;
    }
    out += enc.Finish();
  }
  return out;
}

StatusOr<GraphDescription> DecodeGraph(std::string_view bytes) {
  ByteReader r(bytes);
  GraphDescription graph;
  uint32_t n;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxNodes, "graph: node count", &n));
  // Each node takes at least 4 bytes: no allocation beyond what the payload holds.
  if (uint64_t{n} * 4 > r.remaining()) return r.Truncated("graph: nodes", uint64_t{n} * 4);
  graph.nodes.resize(n);
  for (uint32_t i = 0; i < n; ++i) {
    GraphNode& node = graph.nodes[i];
    const std::string where = "graph: node " + std::to_string(i);
    AMRG_RETURN_IF_ERROR(r.ReadU8(&node.level));
    if (node.level > ContainerLimits::kMaxLevel) return r.Invalid(where + ": level above 30");
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax32((1u << node.level) - 1, "graph: interval", &node.interval));
    uint32_t parent;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(n, "graph: parent", &parent));
    if (parent == i + 1) return r.Invalid(where + ": is its own parent");
    node.parent = parent == 0 ? kInvalidIndex : parent - 1;
    uint32_t count;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxLowerNeighbors, "graph: neighbour count", &count));
    if (count > r.remaining()) return r.Truncated("graph: neighbours", count);
    node.lower_neighbors.resize(count);
    for (uint32_t k = 0; k < count; ++k) {
      int64_t d;
      AMRG_RETURN_IF_ERROR(r.ReadSignedVarint(&d));
      const int64_t m = static_cast<int64_t>(i) + d;
      if (d < -static_cast<int64_t>(n) || d > static_cast<int64_t>(n) || m < 0 || m >= n) {
        return r.Invalid(where + ": lower neighbour out of range");
      }
      node.lower_neighbors[k] = static_cast<uint32_t>(m);
    }
  }
  uint8_t flags;
  AMRG_RETURN_IF_ERROR(r.ReadU8(&flags));
  if (flags & ~kGraphKnownFlags) return r.Invalid("graph: unknown flag bits " + std::to_string(flags));
  if (flags & kGraphHasVertexNodes) {
    uint32_t count;
    AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxVertices, "graph: vertex count", &count));
    if (count == 0) return r.Invalid("graph: vertex_node flag with zero vertices");
    const std::string_view stream = r.rest();
    AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(count, stream.size(), "graph: vertex_node"));
    graph.vertex_node.resize(count);
    auto models = std::make_unique<LabelModels>();
    RangeDecoder dec(stream);
    RecentLabels recent;
    int prev_zero = 0;
    for (uint32_t v = 0; v < count; ++v) {
      const uint32_t s = internal::DecodeSymbol(&dec, &models->symbol[prev_zero]);
      uint32_t label;
      if (s < kLabelRecent) {
        label = recent.at(s);
      } else if (s == kLabelEscape) {
        const uint64_t coded = internal::DecodeUnsigned(&dec, &models->label);
        if (coded > n) return InvalidData("graph: vertex_node[" + std::to_string(v) + "] is not a node");
        label = coded == 0 ? kInvalidIndex : static_cast<uint32_t>(coded - 1);
      } else {
        return InvalidData("graph: vertex_node[" + std::to_string(v) + "]: invalid symbol");
      }
      graph.vertex_node[v] = label;
      recent.MoveToFront(label);
      prev_zero = s == 0 ? 1 : 0;
      if (dec.consumed() > stream.size() + 8) break;
    }
    AMRG_RETURN_IF_ERROR(dec.Finish("graph: vertex_node"));
  } else if (!r.at_end()) {
    return r.Invalid("graph: " + std::to_string(r.remaining()) + " trailing byte(s)");
  }
  return graph;
}

// ---------------------------------------------------------------------------
// SKIN
// ---------------------------------------------------------------------------

StatusOr<std::string> EncodeSkinBinding(const SkinBinding& binding, uint32_t node_count) {
  const size_t nv = binding.vertices.size();
  if (nv > ContainerLimits::kMaxVertices) return InvalidArgument("skin: more vertices than the limit");
  if (binding.weight_one == 0) return InvalidArgument("skin: weight_one must be at least 1");
  for (size_t v = 0; v < nv; ++v) {
    const auto& inf = binding.vertices[v];
    const int c = InfluenceCount(inf);
    uint32_t sum = 0;
    const std::string where = "skin: vertex " + std::to_string(v) + ": ";
    for (int i = 0; i < SkinBinding::kMaxInfluences; ++i) {
      if (i < c) {
        if (inf[i].node >= node_count) {
          return InvalidArgument(where + "node " + std::to_string(inf[i].node) + " of " + std::to_string(node_count));
        }
        sum += inf[i].weight;
      } else if (inf[i].weight != 0 || inf[i].node != 0) {
        return InvalidArgument(where + "unused influences must be {0, 0} and follow the used ones");
      }
    }
    if (c > 0 && sum != binding.weight_one) {
      return InvalidArgument(where + "weights sum to " + std::to_string(sum) + ", not weight_one = " +
                             std::to_string(binding.weight_one));
    }
  }

  std::string out;
  ByteWriter w(&out);
  w.PutVarint(nv);
  w.PutU16(binding.weight_one);
  if (nv == 0) return out;
  auto models = std::make_unique<SkinModels>();
  RangeEncoder enc;
  std::array<SkinInfluence, SkinBinding::kMaxInfluences> prev{};
  int prev_count = 0;
  for (size_t v = 0; v < nv; ++v) {
    const auto& inf = binding.vertices[v];
    const int c = InfluenceCount(inf);
    internal::EncodeSymbol(&enc, &models->count[prev_count], static_cast<uint32_t>(c));
    for (int i = 0; i < c; ++i) {
      uint32_t source = kInfluenceNew;
      for (int k = 0; k < prev_count; ++k) {
        if (prev[k].node == inf[i].node) {
          source = static_cast<uint32_t>(k);
          break;
        }
      }
      internal::EncodeSymbol(&enc, &models->source[i], source);
      if (source == kInfluenceNew) internal::EncodeUnsigned(&enc, &models->node, inf[i].node);
      if (i == c - 1) break;  // the last weight is implied by the sum
      if (source == kInfluenceNew) {
        internal::EncodeUnsigned(&enc, &models->weight_new[i], inf[i].weight);
      } else {
        internal::EncodeSigned(&enc, &models->weight_delta[i],
                               static_cast<int64_t>(inf[i].weight) - prev[source].weight);
      }
    }
    prev = inf;
    prev_count = c;
  }
  out += enc.Finish();
  return out;
}

StatusOr<SkinBinding> DecodeSkinBinding(std::string_view bytes, uint32_t node_count) {
  ByteReader r(bytes);
  SkinBinding binding;
  uint32_t nv;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(ContainerLimits::kMaxVertices, "skin: vertex count", &nv));
  AMRG_RETURN_IF_ERROR(r.ReadU16(&binding.weight_one));
  if (binding.weight_one == 0) return r.Invalid("skin: weight_one is 0");
  if (nv == 0) {
    if (!r.at_end()) return r.Invalid("skin: trailing bytes after an empty binding");
    return binding;
  }
  const std::string_view stream = r.rest();
  AMRG_RETURN_IF_ERROR(internal::CheckItemDensity(nv, stream.size(), "skin"));
  binding.vertices.resize(nv);
  auto models = std::make_unique<SkinModels>();
  RangeDecoder dec(stream);
  std::array<SkinInfluence, SkinBinding::kMaxInfluences> prev{};
  int prev_count = 0;
  for (uint32_t v = 0; v < nv; ++v) {
    auto& inf = binding.vertices[v];
    const std::string where = "skin: vertex " + std::to_string(v) + ": ";
    const uint32_t c = internal::DecodeSymbol(&dec, &models->count[prev_count]);
    if (c > SkinBinding::kMaxInfluences) return InvalidData(where + "more than 4 influences");
    uint32_t sum = 0;
    for (uint32_t i = 0; i < c; ++i) {
      const uint32_t source = internal::DecodeSymbol(&dec, &models->source[i]);
      if (source == kInfluenceNew) {
        const uint64_t node = internal::DecodeUnsigned(&dec, &models->node);
        if (node >= node_count) return InvalidData(where + "node index out of range");
        inf[i].node = static_cast<uint32_t>(node);
      } else if (source < static_cast<uint32_t>(prev_count)) {
        inf[i].node = prev[source].node;
      } else {
        return InvalidData(where + "invalid influence source");
      }
      int64_t weight;
      if (i == c - 1) {
        weight = static_cast<int64_t>(binding.weight_one) - sum;
      } else if (source == kInfluenceNew) {
        const uint64_t u = internal::DecodeUnsigned(&dec, &models->weight_new[i]);
        weight = u > binding.weight_one ? -1 : static_cast<int64_t>(u);
      } else {
        weight = prev[source].weight + internal::DecodeSigned(&dec, &models->weight_delta[i]);
      }
      if (weight < 1 || sum + weight > binding.weight_one) {
        return InvalidData(where + "weights do not sum to weight_one with each weight >= 1");
      }
      inf[i].weight = static_cast<uint16_t>(weight);
      sum += static_cast<uint32_t>(weight);
    }
    prev = inf;
    prev_count = static_cast<int>(c);
    if (dec.consumed() > stream.size() + 8) break;
  }
  AMRG_RETURN_IF_ERROR(dec.Finish("skin"));
  return binding;
}

}  // namespace amrg

namespace amrg {

StatusOr<std::string> EncodeSkinParameters(const SkinParameters& p) {
  if (p.spread_milli < 1 || p.spread_milli > SkinParameters::kMaxSpreadMilli)
    return InvalidArgument("skin parameters: spread_milli " + std::to_string(p.spread_milli) + " outside 1.." +
                           std::to_string(SkinParameters::kMaxSpreadMilli));
  if (p.max_steps < 1 || p.max_steps > SkinParameters::kMaxSteps)
    return InvalidArgument("skin parameters: max_steps " + std::to_string(p.max_steps) + " outside 1.." +
                           std::to_string(SkinParameters::kMaxSteps));
  std::string out;
  internal::ByteWriter w(&out);
  w.PutVarint(p.spread_milli);
  w.PutVarint(p.max_steps);
  return out;
}

StatusOr<SkinParameters> DecodeSkinParameters(std::string_view bytes) {
  internal::ByteReader r(bytes);
  SkinParameters p;
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(SkinParameters::kMaxSpreadMilli, "spread_milli", &p.spread_milli));
  AMRG_RETURN_IF_ERROR(r.ReadVarintMax32(SkinParameters::kMaxSteps, "max_steps", &p.max_steps));
  if (p.spread_milli == 0) return InvalidData("skin parameters: spread_milli is 0");
  if (p.max_steps == 0) return InvalidData("skin parameters: max_steps is 0");
  if (r.remaining() != 0) return InvalidData("skin parameters: " + std::to_string(r.remaining()) + " trailing byte(s)");
  return p;
}

}  // namespace amrg

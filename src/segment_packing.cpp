// The encoder's segments as stored: see segment_packing.h.
#include "segment_packing.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "amrg/materials.h"
#include "amrg/metrics.h"
#include "amrg/point_grid.h"

namespace amrg::internal {

bool CoarseBound(const EncoderOptions& options) { return options.max_error_pct >= kCoarseBoundPct; }

std::vector<uint32_t> CanonicalVertexNodes(const Frame& canonical, const BaseFrame& base,
                                           const std::unordered_map<uint32_t, uint32_t>& node_to_track) {
  const auto& src = base.frame.positions;
  const double diag = std::max(BoundingBoxDiagonal(src), 1e-12);
  PointGrid grid(diag / 256.0);
  for (uint32_t v = 0; v < src.size(); ++v)
    if (base.frame_to_welded[v] != kInvalidIndex) grid.Insert(v, src[v]);
  std::vector<uint32_t> out(canonical.positions.size(), kInvalidIndex);
  for (size_t c = 0; c < canonical.positions.size(); ++c) {
    const Vec3& p = canonical.positions[c];
    const PointGrid::Cell k = grid.CellOf(p);
    uint32_t best = kInvalidIndex;
    double best_d = 1e300;
    for (int64_t dx = -1; dx <= 1; ++dx)
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dz = -1; dz <= 1; ++dz) {
          for (uint32_t v : grid.Points({k[0] + dx, k[1] + dy, k[2] + dz})) {
            const double d = (src[v] - p).squaredNorm();
            if (d < best_d || (d == best_d && v < best)) best_d = d, best = v;
          }
        }
    if (best == kInvalidIndex) continue;
    const uint32_t node = base.welded_node[base.frame_to_welded[best]];
    auto it = node_to_track.find(node);
    if (it != node_to_track.end()) out[c] = it->second;
  }
  return out;
}

std::vector<uint32_t> ExactVertexNodes(const BaseFrame& base, const std::unordered_map<uint32_t, uint32_t>& node_to_track) {
  std::vector<uint32_t> out(base.frame.positions.size(), kInvalidIndex);
  for (size_t v = 0; v < out.size(); ++v) {
    const uint32_t w = base.frame_to_welded[v];
    if (w == kInvalidIndex || w >= base.welded_node.size()) continue;
    auto it = node_to_track.find(base.welded_node[w]);
    if (it != node_to_track.end()) out[v] = it->second;
  }
  return out;
}

std::unordered_map<uint32_t, uint32_t> NodeToTrack(const TrackSegment& track) {
  std::unordered_map<uint32_t, uint32_t> node_to_track;
  for (uint32_t i = 0; i < track.nodes.size(); ++i) node_to_track[track.nodes[i].id] = i;
  return node_to_track;
}

std::vector<GraphNode> StoredGraphNodes(const TrackSegment& track) {
  const uint32_t n = static_cast<uint32_t>(track.nodes.size());
  const auto node_to_track = NodeToTrack(track);
  std::vector<GraphNode> nodes(n);
  for (uint32_t i = 0; i < n; ++i) {
    const NodeTrack& node = track.nodes[i];
    GraphNode& g = nodes[i];
    g.level = static_cast<uint8_t>(track.levels);
    g.interval = static_cast<uint32_t>(node.interval);
    for (uint32_t id : node.neighbors) {
      auto it = node_to_track.find(id);
      if (it != node_to_track.end() && track.nodes[it->second].interval < node.interval)
        g.lower_neighbors.push_back(it->second);
    }
    std::sort(g.lower_neighbors.begin(), g.lower_neighbors.end());
  }
  return nodes;
}

PoseQuantisation PoseQuantisationFor(const EncoderOptions& options) {
  PoseQuantisation q;
  const double bound_share = options.pose_only ? 0.0 : options.max_error_pct / 100.0;
  const double follows_bound = std::max(kDefaultTrackStepShare, kTrackStepShareOfBound * bound_share);
  q.step_share = options.track_step_share > 0 ? options.track_step_share : follows_bound;
  // A rotation's angle error is at most about √3 times the component step
  // (half a step on each of three components, twice that in angle); at a
  // reach of a tenth of the diagonal, within half the step.
  const double reach = 0.1;
  for (int bits = 10; bits < q.rotation_bits; ++bits) {
    const double component_step = 1.0 / (std::sqrt(2.0) * static_cast<double>((1 << (bits - 1)) - 1));
    if (std::sqrt(3.0) * component_step * reach <= 0.5 * follows_bound) {
      q.rotation_bits = bits;
      break;
    }
  }
  return q;
}

StatusOr<NodeTracks> StoredTracks(const TrackSegment& track, const std::vector<uint32_t>& frames, double diagonal,
                                  bool store_rotations, const EncoderOptions& options) {
  NodeTracks tracks;
  tracks.node_count = static_cast<uint32_t>(track.nodes.size());
  tracks.frame_count = static_cast<uint32_t>(frames.size());
  const PoseQuantisation quantisation = PoseQuantisationFor(options);
  tracks.step = quantisation.step_share * std::max(diagonal, 1e-9);
  tracks.rotation_bits = quantisation.rotation_bits;
  for (uint32_t t : frames)
    for (const NodeTrack& node : track.nodes) {
      const NodePose& pose = node.poses[t];
      tracks.positions.push_back(pose.position);
      if (store_rotations) tracks.rotations.push_back(pose.rotation.normalized());
      tracks.status.push_back(pose.status);
    }
  return QuantizeTracks(tracks);
}

StatusOr<EncodedSegment> PackSegment(const TrackSegment& track, EncodedBaseMesh base_mesh,
                                     std::vector<uint32_t> vertex_node, double diagonal, bool store_rotations,
                                     const EncoderOptions& options) {
  EncodedSegment seg;
  seg.first_frame = static_cast<uint32_t>(track.first_frame);
  seg.frame_count = static_cast<uint32_t>(track.frame_count());
  seg.base_mesh = std::move(base_mesh);
  seg.graph.nodes = StoredGraphNodes(track);
  seg.graph.vertex_node = std::move(vertex_node);
  std::vector<uint32_t> frames(seg.frame_count);
  for (uint32_t t = 0; t < seg.frame_count; ++t) frames[t] = t;
  AMRG_ASSIGN_OR_RETURN(seg.tracks, StoredTracks(track, frames, diagonal, store_rotations, options));
  // The skin binding is not stored: the decoder derives it from the canonical
  // base mesh and vertex_node, deterministically (BindSegment). Storing it
  // cost more than the base mesh itself (28 KB vs 15 KB at 10k triangles).
  return seg;
}

StatusOr<SkinBinding> BindAcrossPieces(const Frame& canonical, const std::vector<uint32_t>& vertex_node,
                                       uint32_t node_count, SkinOptions skin) {
  AMRG_ASSIGN_OR_RETURN(bool bridged, HasGapBridges(canonical, kDefaultBridgeGap));
  if (!bridged) return SkinBinding();
  skin.bridge_gap = kDefaultBridgeGap;
  return ComputeSkinBinding(canonical, vertex_node, node_count, skin);
}

double Stickiness(const EncoderOptions& options, CorrectionKind kind) {
  if (options.correction_stickiness > 0) return options.correction_stickiness;
  return kind == CorrectionKind::kVertex && CoarseBound(options) ? 2.0 : 1.0;
}

double TangentStepRatio(const EncoderOptions& options, CorrectionKind kind) {
  if (kind == CorrectionKind::kSurface) return kSurfaceTangentStepRatio;
  if (options.tangent_step_ratio > 0) return options.tangent_step_ratio;
  return CoarseBound(options) ? 3.0 : 2.0;
}

CorrectionSteps BoundSteps(double bound, const EncoderOptions& options, CorrectionKind kind) {
  return StepsForBound(std::max(bound, 1e-12), TangentStepRatio(options, kind));
}

CorrectionSteps QuantisationSteps(double bound, const EncoderOptions& options, CorrectionKind kind) {
  CorrectionSteps steps = BoundSteps(bound, options, kind);
  const double lambda = Stickiness(options, kind);
  steps.normal /= lambda;
  steps.tangent /= lambda;
  return steps;
}

double PredictionSlack(const EncoderOptions& options, CorrectionKind kind) {
  return (kind == CorrectionKind::kSurface ? kSurfaceKeepSteps : 0.5) * Stickiness(options, kind);
}

int BasePositionBitsFor(const Frame& frame, double normal_step, int max_bits) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Vec3& p : frame.positions)
    if (p.allFinite()) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const double side = (hi - lo).maxCoeff();
  if (!(side > 0) || !(normal_step > 0)) return max_bits;
  const int bits = static_cast<int>(std::ceil(std::log2(side / normal_step + 1.0)));
  return std::clamp(bits, std::min(8, max_bits), max_bits);
}

StatusOr<EncodedBaseMesh> EncodeTrackedBaseMesh(const Frame& frame, const EncoderOptions& options) {
  BaseMeshOptions quantisation = options.base_mesh;
  if (!options.pose_only) {
    // As for a consistent segment: corrections follow, and frame 0's put the
    // base vertices back on the base frame's surface.
    const double bound = options.max_error_pct / 100.0 * BoundingBoxDiagonal(frame.positions);
    quantisation.position_bits =
        BasePositionBitsFor(frame, BoundSteps(bound, options, CorrectionKind::kSurface).normal, quantisation.position_bits);
  }
  AMRG_ASSIGN_OR_RETURN(EncodedBaseMesh base_mesh, EncodeBaseMeshCanonical(frame, quantisation));
  AMRG_RETURN_IF_ERROR(AttachFaceMaterials(frame, /*exact_layout=*/false,
                                           static_cast<uint32_t>(frame.materials.size()), &base_mesh));
  return base_mesh;
}

StatusOr<EncodedSegment> PackTrackedSegment(const TrackSegment& track, const BaseFrame& base,
                                            const EncoderOptions& options) {
  AMRG_ASSIGN_OR_RETURN(EncodedBaseMesh base_mesh, EncodeTrackedBaseMesh(base.frame, options));
  std::vector<uint32_t> vertex_node = CanonicalVertexNodes(base_mesh.mesh, base, NodeToTrack(track));
  return PackSegment(track, std::move(base_mesh), std::move(vertex_node), BoundingBoxDiagonal(base.frame.positions),
                     options.store_rotations, options);
}

StatusOr<EncodedSegment> PackStillSegment(int frame_index, const Frame& frame, EncodedBaseMesh base_mesh,
                                          const EncoderOptions& options) {
  TrackSegment track;
  track.first_frame = track.last_frame = track.base_frame = frame_index;
  track.levels = 0;
  NodeTrack node;
  Vec3 sum = Vec3::Zero();
  for (const Vec3& p : base_mesh.mesh.positions) sum += p;
  if (!base_mesh.mesh.positions.empty()) node.base_position = sum / static_cast<double>(base_mesh.mesh.positions.size());
  NodePose rest;
  rest.position = node.base_position;
  rest.rotation_confidence = 1.0f;
  node.poses = {rest};
  track.nodes = {std::move(node)};
  std::vector<uint32_t> vertex_node(base_mesh.mesh.positions.size(), 0);
  return PackSegment(track, std::move(base_mesh), std::move(vertex_node), BoundingBoxDiagonal(frame.positions),
                     options.store_rotations, options);
}

uint64_t HashPositions(const std::vector<Vec3>& positions) {
  uint64_t h = 1469598103934665603ull;
  for (const Vec3& p : positions)
    for (int a = 0; a < 3; ++a) {
      uint64_t bits;
      const double x = p[a];
      std::memcpy(&bits, &x, 8);
      h = (h ^ bits) * 1099511628211ull;
    }
  return h;
}

Status CheckClosedLoop(const EncodedSegment& bound, const CorrectionFrames& frames,
                       const std::vector<uint64_t>& hashes) {
  std::vector<Vec3> decoded;
  for (uint32_t t = 0; t < bound.frame_count; ++t) {
    AMRG_RETURN_IF_ERROR(ReconstructCorrected(bound, frames, t, decoded));
    if (t >= hashes.size() || HashPositions(decoded) != hashes[t])
      return Internal("encoder: segment frame " + std::to_string(t) +
                      " decodes differently from what its corrections were quantised against");
  }
  return Status::Ok();
}

StatusOr<std::optional<BoundedKeyframe>> PackBoundedKeyframe(int frame_index, const Frame& frame,
                                                              const EncoderOptions& options) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Vec3& p : frame.positions) {
    if (!p.allFinite()) return std::optional<BoundedKeyframe>();
    lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  }
  const double bound = options.max_error_pct / 100.0 * BoundingBoxDiagonal(frame.positions);
  const double side = (hi - lo).maxCoeff();
  if (!(side > 0) || !(bound > 0)) return std::optional<BoundedKeyframe>();
  constexpr int kMaxBits = 30;  // Draco's
  int bits = std::max(1, static_cast<int>(std::ceil(std::log2(side * std::sqrt(3.0) / (2.0 * bound) + 1.0))));
  for (int tries = 0; tries < 4 && bits <= kMaxBits; ++tries, ++bits) {
    BaseMeshOptions quantisation = options.base_mesh;
    quantisation.position_bits = bits;
    AMRG_ASSIGN_OR_RETURN(EncodedBaseMesh base_mesh, EncodeBaseMeshCanonical(frame, quantisation));
    const std::optional<double> distance = MatchedVertexBound(frame, base_mesh.mesh, 2 * bound);
    if (!distance || *distance > bound) continue;
    AMRG_RETURN_IF_ERROR(AttachFaceMaterials(frame, /*exact_layout=*/false,
                                             static_cast<uint32_t>(frame.materials.size()), &base_mesh));
    AMRG_ASSIGN_OR_RETURN(EncodedSegment segment, PackStillSegment(frame_index, frame, std::move(base_mesh), options));
    return std::optional<BoundedKeyframe>(BoundedKeyframe{std::move(segment), *distance});
  }
  return std::optional<BoundedKeyframe>();
}

}  // namespace amrg::internal

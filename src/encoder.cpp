// The encoder: read → (consistent connectivity? fit node motion to the
// vertices : clean → μ → graph → track), streaming, one frame at a time →
// per segment: canonical base mesh, graph description, quantised tracks.
// See include/amrg/codec.h.
#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <unordered_map>

#include <tbb/task_group.h>

#include "amrg/clean.h"
#include "amrg/codec.h"
#include "amrg/corrections.h"
#include "amrg/io.h"
#include "amrg/join.h"
#include "amrg/materials.h"
#include "amrg/metrics.h"
#include "amrg/point_grid.h"
#include "amrg/subdivision.h"
#include "amrg/surface_corrections.h"
#include "amrg/texture.h"
#include "amrg/version.h"
#include "amrg/vertex_fit.h"

namespace amrg {

namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// "dir/frame_0003.obj.gz" → "frame_0003".
std::string FrameStem(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".gz", ".obj", ".ply", ".OBJ", ".PLY"})
    if (name.size() > std::strlen(ext) && name.compare(name.size() - std::strlen(ext), std::string::npos, ext) == 0)
      name.resize(name.size() - std::strlen(ext));
  return name;
}

std::string MediaType(const std::string& file_name) {
  std::string ext = std::filesystem::path(file_name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".png") return "image/png";
  return "";
}

// What the encoder keeps of a segment's base frame while the rest streams by.
struct BaseFrame {
  Frame frame;
  std::vector<uint32_t> frame_to_welded;
  std::vector<uint32_t> welded_node;  // VertexNodesWithHosts: small pieces follow their host
};

// Node of each canonical (Draco-decoded) vertex: the node of the nearest
// original vertex. Draco only quantises and reorders, so the nearest original
// vertex is the vertex itself (or a seam twin at the same position).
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

// Node of each vertex of an exact-layout canonical mesh: vertex v is the base
// frame's vertex v.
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

// The graph nodes as stored: the tracks' nodes with their lower-μ neighbours.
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

// The tracks of `frames` (segment frame indices) as stored, quantised.
StatusOr<NodeTracks> StoredTracks(const TrackSegment& track, const std::vector<uint32_t>& frames, double diagonal,
                                  bool store_rotations, const EncoderOptions& options) {
  NodeTracks tracks;
  tracks.node_count = static_cast<uint32_t>(track.nodes.size());
  tracks.frame_count = static_cast<uint32_t>(frames.size());
  tracks.step = options.track_step_share * std::max(diagonal, 1e-9);
  for (uint32_t t : frames)
    for (const NodeTrack& node : track.nodes) {
      const NodePose& pose = node.poses[t];
      tracks.positions.push_back(pose.position);
      if (store_rotations) tracks.rotations.push_back(pose.rotation.normalized());
      tracks.status.push_back(pose.status);
    }
  return QuantizeTracks(tracks);
}

// The segment as stored, from its tracks and its canonical base mesh.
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

// A base mesh in pieces that gap bridges join: its binding diffuses across
// the bridges (no crack at a seam between two pieces) and is stored, since
// the decoder derives bindings within pieces only (reconstruct.h). An
// empty binding when the base mesh has no bridges. Used for consistent
// segments, whose fit targets the blend: on the 40-frame --pieces figure
// vertex max 1.37 -> 0.80 %, Hausdorff 0.86 -> 0.62 % for +64 KB. Tracked
// segments keep the derived binding: there it changed nothing measurable
// (surface RMS 0.125 %, Hausdorff 1.55 -> 1.50 %) for +62 KB (docs/PIECES.md).
StatusOr<SkinBinding> BindAcrossPieces(const Frame& canonical, const std::vector<uint32_t>& vertex_node,
                                       uint32_t node_count, SkinOptions skin) {
  AMRG_ASSIGN_OR_RETURN(bool bridged, HasGapBridges(canonical, kDefaultBridgeGap));
  if (!bridged) return SkinBinding();
  skin.bridge_gap = kDefaultBridgeGap;
  return ComputeSkinBinding(canonical, vertex_node, node_count, skin);
}

// Remeshed (tracked) segments: their corrections are normal offsets, with
// tangents only where the normal line misses the surface, and their base
// mesh's position bits follow the normal step; a finer normal step would
// cost every keyframe bits, so they keep tangents twice the normal step.
constexpr double kSurfaceTangentStepRatio = 2.0;

enum class CorrectionKind { kVertex, kSurface };

// Consistent segments at a coarse bound (E ≥ 0.25 %) and at a fine one are
// quantised differently by default (docs/RECONSTRUCTION.md):
// - λ = --stickiness: 2 at a coarse bound, 1 at a fine one. Coarse: values
//   change rarely, and landing on a finer grid when they do buys RMS for
//   about a bit per change; fine: the changes are many and the bit is not
//   worth it.
// - tangent / normal step: 3 at a coarse bound, where the surface distance
//   is what shows; 2 at a fine one (near-lossless), where the vertex-to-
//   vertex error counts as much (samba at 7.66 bpvf: KG 0.062 % against
//   0.070 % with 3).
// Remeshed segments keep λ = 1 and the ratio kSurfaceTangentStepRatio.
constexpr double kCoarseBoundPct = 0.25;

bool CoarseBound(const EncoderOptions& options) { return options.max_error_pct >= kCoarseBoundPct; }

double Stickiness(const EncoderOptions& options, CorrectionKind kind) {
  if (options.correction_stickiness > 0) return options.correction_stickiness;
  return kind == CorrectionKind::kVertex && CoarseBound(options) ? 2.0 : 1.0;
}

double TangentStepRatio(const EncoderOptions& options, CorrectionKind kind) {
  if (kind == CorrectionKind::kSurface) return kSurfaceTangentStepRatio;
  if (options.tangent_step_ratio > 0) return options.tangent_step_ratio;
  return CoarseBound(options) ? 3.0 : 2.0;
}

// The steps a bound (absolute) needs with plain rounding.
CorrectionSteps BoundSteps(double bound, const EncoderOptions& options, CorrectionKind kind) {
  return StepsForBound(std::max(bound, 1e-12), TangentStepRatio(options, kind));
}

// The corrections' quantisation grid for a bound: λ times finer than the
// bound alone needs, the quantiser's slack λ/2 steps (AppendQuantizedFrame).
CorrectionSteps QuantisationSteps(double bound, const EncoderOptions& options, CorrectionKind kind) {
  CorrectionSteps steps = BoundSteps(bound, options, kind);
  const double lambda = Stickiness(options, kind);
  steps.normal /= lambda;
  steps.tangent /= lambda;
  return steps;
}

// Base mesh position bits when corrections follow: a step no finer than the
// normal step the bound needs (frame 0's corrections absorb the rest, and
// every later frame predicts it from frame 0), capped by the options' bits.
int BasePositionBitsFor(const Frame& frame, double normal_step, int max_bits) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Vec3& p : frame.positions)
    if (p.allFinite()) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const double side = (hi - lo).maxCoeff();
  if (!(side > 0) || !(normal_step > 0)) return max_bits;
  const int bits = static_cast<int>(std::ceil(std::log2(side / normal_step + 1.0)));
  return std::clamp(bits, std::min(8, max_bits), max_bits);
}

// A tracked segment (remeshed frames): canonical base mesh in Draco's order.
// A remeshed segment's base mesh: the frame, canonical.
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

// A remeshed segment of one frame (a keyframe): nothing in it moves, so one
// node holds every vertex, at rest. Its graph and tracks take a few bytes
// instead of the tracked graph's (about 1.3 KB on samba_tvm), and the frame
// needs no μ or Reeb graph. Frame 0 decodes as for any tracked segment:
// the base mesh, skinned by identity, plus frame 0's corrections if any.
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

// A remeshed keyframe quantised to the bound (--max-error): its base mesh
// with the fewest position bits whose decoded vertices are all within the
// bound of the frame's (MatchedVertexBound, metrics.h), so that it needs neither
// corrections nor a sampled measure, and the bound holds by construction.
// The bits start at what the quantisation grid's worst case (half a step
// per axis) allows and rise, a few times at most, where the decode is not
// proven (rounding, a thin face collapsed to zero area). None where no bit
// count is (a frame whose faces Draco drops): the keyframe then takes
// corrections and the measure.
struct BoundedKeyframe {
  EncodedSegment segment;
  double vertex_distance = 0;  // absolute
};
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

constexpr uint32_t kConsistentSkinSpreadMilli = 1000;

// A scene cut between remeshed frames: the surface area changes by more than
// this share of the segment's base frame's. A moving body keeps its area
// within a few per cent (over samba_tvm, cesiumman_walk_tvm and samba every
// third frame: 0.964 .. 1.006 of the first); a different object does not
// (a cube, then a dancer: the tracker would deform the cube into her).
constexpr double kShapeCutAreaShare = 0.25;

// Order-sensitive hash of positions' bits: the encoder's record of what it
// decoded, checked against a second decode when the segment is packed.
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

// The closed loop's proof: the decoder's path (whole tracks, its binding,
// ReconstructCorrected) gives bit for bit the positions each frame's
// corrections were quantised against (`hashes`, HashPositions).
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

// A consistent-connectivity segment being built (vertex_fit.h): the base
// frame's graph and canonical mesh in the input's own layout, the decoder's
// skin binding of it, one fitted pose per node per frame and, unless pose
// only, each frame's corrections (corrections.h), quantised against what the
// decoder will reconstruct.
class ConsistentSegment {
 public:
  static StatusOr<ConsistentSegment> Start(int frame_index, const Frame& frame, const CleanMesh& mesh,
                                           const ReebGraph& graph, const EncoderOptions& options) {
    ConsistentSegment c;
    c.base_ = frame;
    c.diagonal_ = BoundingBoxDiagonal(frame.positions);
    c.options_ = &options;
    TrackSegment& track = c.track_;
    track.first_frame = track.base_frame = track.last_frame = frame_index;
    track.levels = graph.levels;
    const auto& fine = graph.finest().nodes;
    track.nodes.resize(fine.size());
    for (size_t k = 0; k < fine.size(); ++k) {
      NodeTrack& node = track.nodes[k];
      node.id = static_cast<uint32_t>(k);
      node.interval = fine[k].interval;
      for (int m : fine[k].neighbors) node.neighbors.push_back(static_cast<uint32_t>(m));
    }
    c.graph_.nodes = StoredGraphNodes(track);
    BaseMeshOptions layout = options.base_mesh;
    layout.exact_layout = true;
    if (!options.pose_only)
      layout.position_bits = BasePositionBitsFor(
          frame,
          BoundSteps(options.max_error_pct / 100.0 * BoundingBoxDiagonal(frame.positions), options, CorrectionKind::kVertex)
              .normal,
          layout.position_bits);
    AMRG_ASSIGN_OR_RETURN(c.base_mesh_, EncodeBaseMeshCanonical(frame, layout));
    AMRG_RETURN_IF_ERROR(AttachFaceMaterials(frame, /*exact_layout=*/true, static_cast<uint32_t>(frame.materials.size()),
                                             &c.base_mesh_));
    c.vertex_node_ = ExactVertexNodes({frame, mesh.frame_to_welded, VertexNodesWithHosts(mesh, graph)}, NodeToTrack(track));
    // The binding the decoder will derive (BindSegments with the SKNP
    // parameters): weights twice as wide as for tracked segments, because
    // the fit below targets the blend (samba, per-vertex RMS: spread 0.25
    // 0.98 %, 0.5 0.91 %, 1.0 0.82 %, 1.5 0.86 %; tracked segments do best
    // at 0.5).
    c.skin_parameters_.spread_milli = kConsistentSkinSpreadMilli;
    SkinOptions skin;
    skin.spread = c.skin_parameters_.spread_milli / 1000.0;
    skin.max_steps = static_cast<int>(c.skin_parameters_.max_steps);
    AMRG_ASSIGN_OR_RETURN(c.across_pieces_, BindAcrossPieces(c.base_mesh_.mesh, c.vertex_node_,
                                                             static_cast<uint32_t>(fine.size()), skin));
    c.binding_ = c.across_pieces_;
    if (c.binding_.vertices.empty()) {
      AMRG_ASSIGN_OR_RETURN(c.binding_, ComputeSkinBinding(c.base_mesh_.mesh, c.vertex_node_,
                                                           static_cast<uint32_t>(fine.size()), skin));
    }
    std::vector<Vec3> centres(fine.size());
    for (size_t k = 0; k < fine.size(); ++k) centres[k] = fine[k].position;
    AMRG_ASSIGN_OR_RETURN(VertexMotionFitter fitter,
                          VertexMotionFitter::Create(c.base_mesh_.mesh.positions, c.binding_, centres));
    c.fitter_ = std::make_unique<VertexMotionFitter>(std::move(fitter));
    std::vector<NodeMotion> rest(fine.size());
    for (size_t k = 0; k < fine.size(); ++k) {
      track.nodes[k].base_position = c.fitter_->base_positions()[k];
      rest[k].position = track.nodes[k].base_position;
    }
    if (!options.pose_only) {
      c.frames_ = ComputeCorrectionFrames(c.base_mesh_.mesh, c.binding_);
      c.corrections_.emplace();
      c.corrections_->vertex_count = static_cast<uint32_t>(frame.positions.size());
      c.weld_ = !c.frames_.coincident.empty() && c.corrections_->coding == CorrectionCoding::kAdaptive;
    }
    AMRG_RETURN_IF_ERROR(c.Record(frame.positions, rest));
    return c;
  }

  const Frame& base() const { return base_; }
  size_t node_count() const { return track_.nodes.size(); }
  size_t frame_count() const { return static_cast<size_t>(track_.frame_count()); }
  // Whether one more frame fits the container's per-segment limits.
  bool HasRoomForAFrame() const {
    return node_count() * (frame_count() + 1) <= ContainerLimits::kMaxNodeFrames &&
           base_.positions.size() * (frame_count() + 1) <= ContainerLimits::kMaxCorrectionVertexFrames;
  }

  // Frame `frame_index` (the next one), SameConnectivity with the base. It
  // is fitted while the frame before it is recorded (Record: the decoder's
  // pose layer, the corrections, the error) on a second thread: a fit needs
  // only the fits before it, a record only its own frame's fit, so each sees
  // what it would in sequence and the bytes are the same for any thread
  // count. Its own record waits for the next Add or for Pack.
  Status Add(int frame_index, const Frame& frame) {
    if (frame_index != track_.last_frame + 1) return Internal("consistent segment: frames out of order");
    StatusOr<std::vector<NodeMotion>> motion = InvalidArgument("not fitted");
    if (unrecorded_ && options_->mu.threads != 1) {
      Status recorded;
      tbb::task_group group;
      group.run([&] { recorded = RecordUnrecorded(); });
      motion = fitter_->Fit(frame.positions);
      group.wait();
      AMRG_RETURN_IF_ERROR(recorded);
    } else {
      AMRG_RETURN_IF_ERROR(RecordUnrecorded());
      motion = fitter_->Fit(frame.positions);
    }
    if (!motion.ok()) return motion.status();
    track_.last_frame = frame_index;
    unrecorded_.emplace(UnrecordedFrame{frame.positions, std::move(motion).value()});
    return Status::Ok();
  }

  // The largest distance of a decoded vertex to its input vertex, per frame,
  // in % of the frame's bounding-box diagonal (≥ the Hausdorff distance of
  // the surfaces: the faces are the same). Complete once Pack has run.
  const std::vector<double>& max_error_pct() const { return max_error_pct_; }

  // The packed segment and, per frame, the bytes its corrections take.
  StatusOr<EncodedSegment> Pack(std::vector<size_t>* correction_bytes) {
    AMRG_RETURN_IF_ERROR(RecordUnrecorded());
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackSegment(track_, std::move(base_mesh_), std::move(vertex_node_),
                                                          diagonal_, /*store_rotations=*/true, *options_));
    if (!across_pieces_.vertices.empty()) seg.binding = across_pieces_;  // stored: see BindAcrossPieces
    else seg.skin_parameters = skin_parameters_;
    correction_bytes->assign(frame_count(), 0);
    if (!corrections_) return seg;
    if (corrections_->frame_count != seg.frame_count) return Internal("encoder: corrections of another frame count");
    seg.corrections = std::move(*corrections_);
    AMRG_RETURN_IF_ERROR(
        EncodeVertexCorrections(*seg.corrections, seg.base_mesh.mesh.triangles, correction_bytes).status());
    // The closed loop's proof: the decoder's path (whole tracks, ReconstructCorrected)
    // gives bit for bit the positions the corrections were quantised against.
    seg.binding = binding_;
    seg.welded_corrections = weld_;
    if (weld_) max_error_pct_ = welded_max_error_pct_;
    AMRG_RETURN_IF_ERROR(CheckClosedLoop(seg, frames_, weld_ ? welded_hash_ : decoded_hash_));
    seg.binding = across_pieces_;  // empty unless stored: the decoder derives it
    return seg;
  }

 private:
  CorrectionSteps StepsFor(const std::vector<Vec3>& positions) const {
    return QuantisationSteps(options_->max_error_pct / 100.0 * BoundingBoxDiagonal(positions), *options_,
                             CorrectionKind::kVertex);
  }

  // A fitted frame whose Record is still to come (see Add).
  struct UnrecordedFrame {
    std::vector<Vec3> positions;
    std::vector<NodeMotion> motion;
  };

  Status RecordUnrecorded() {
    if (!unrecorded_) return Status::Ok();
    UnrecordedFrame frame = std::move(*unrecorded_);
    unrecorded_.reset();
    return Record(frame.positions, frame.motion);
  }

  // Appends the next frame's poses; reconstructs it as the decoder will (pose
  // layer from the quantised tracks, then its corrections) and records its
  // error. `positions`: the input frame's.
  Status Record(const std::vector<Vec3>& positions, const std::vector<NodeMotion>& motion) {
    const uint32_t t = static_cast<uint32_t>(max_error_pct_.size());  // frames recorded before this one
    for (size_t k = 0; k < motion.size(); ++k) {
      NodePose pose;
      pose.position = motion[k].position;
      pose.rotation = motion[k].rotation;
      pose.rotation_confidence = 1.0f;
      track_.nodes[k].poses.push_back(pose);
    }
    AMRG_ASSIGN_OR_RETURN(NodeTracks stored, StoredTracks(track_, {0, t}, diagonal_, true, *options_));
    const std::vector<RigidTransform> transforms = NodeTransforms(stored, graph_, t == 0 ? 0 : 1);
    std::vector<Vec3> decoded;
    SkinPositions(base_mesh_.mesh.positions, binding_, transforms, decoded);
    if (corrections_) {
      const CorrectionSteps steps = StepsFor(positions);
      AMRG_RETURN_IF_ERROR(AppendQuantizedFrame(&*corrections_, base_mesh_.mesh.triangles, steps,
                                                LocalResiduals(decoded, positions, frames_, transforms, steps),
                                                0.5 * Stickiness(*options_, CorrectionKind::kVertex),
                                                options_->correction_slack_per_vertex ? QuantiserSlack::kPerVertex
                                                                                      : QuantiserSlack::kPerComponent));
      ApplyCorrections(&corrections_->values[size_t{t} * corrections_->vertex_count], frames_, transforms, steps,
                       decoded);
    }
    const double diagonal = std::max(BoundingBoxDiagonal(positions), 1e-300);
    decoded_hash_.push_back(HashPositions(decoded));
    const double worst = LargestVertexDistance(decoded, positions);
    max_error_pct_.push_back(100.0 * worst / diagonal);
    if (weld_) {
      // The same frame with the copies of each rest position at their mean
      // (CORW, what the decoder does with a welded segment). Each copy is
      // within the bound of its input vertex, so where the inputs of a group
      // coincide the mean is too; the segment is welded only if that held
      // in every frame (inputs whose copies part later: not welded).
      WeldCopies(frames_, decoded);
      welded_hash_.push_back(HashPositions(decoded));
      const double welded = LargestVertexDistance(decoded, positions);
      welded_max_error_pct_.push_back(100.0 * welded / diagonal);
      const double bound = options_->max_error_pct / 100.0 * BoundingBoxDiagonal(positions);
      if (!(welded <= std::max(bound, worst))) weld_ = false;
    }
    return Status::Ok();
  }

  // The largest distance of a decoded vertex to its input vertex (non-finite
  // ones skipped).
  static double LargestVertexDistance(const std::vector<Vec3>& decoded, const std::vector<Vec3>& positions) {
    double worst = 0;
    for (size_t v = 0; v < decoded.size() && v < positions.size(); ++v) {
      const double d = (decoded[v] - positions[v]).norm();
      if (std::isfinite(d)) worst = std::max(worst, d);
    }
    return worst;
  }

  Frame base_;
  double diagonal_ = 0;
  const EncoderOptions* options_ = nullptr;
  TrackSegment track_;
  GraphDescription graph_;  // nodes only: what NodeTransforms reads
  EncodedBaseMesh base_mesh_;
  std::vector<uint32_t> vertex_node_;
  SkinParameters skin_parameters_;
  SkinBinding binding_;        // the decoder's binding (stored or derived)
  SkinBinding across_pieces_;  // stored binding of a base mesh in bridged pieces; empty if none
  std::unique_ptr<VertexMotionFitter> fitter_;
  std::optional<UnrecordedFrame> unrecorded_;
  CorrectionFrames frames_;
  std::optional<VertexCorrections> corrections_;
  std::vector<uint64_t> decoded_hash_;
  std::vector<double> max_error_pct_;
  // Copies of one rest position (seams, Draco's or the input's duplicated
  // vertices) welded in the decode (CORW) while every frame so far stays
  // within the bound so; the welded decode's hashes and errors.
  bool weld_ = false;
  std::vector<uint64_t> welded_hash_;
  std::vector<double> welded_max_error_pct_;
};

// The encoder's measure of a remeshed frame samples both surfaces
// (tracked_error_samples), so it can only underestimate the true maximum:
// a frame counts as a miss above this share of the bound.
constexpr double kMeasuredShareOfBound = 0.8;

// How far (share of the diagonal) a remeshed frame's surface correction may
// move a base vertex: the pose layer of a tracked segment is off by 0.3–0.8 %
// RMS, a few per cent at worst; a surface farther than this along the normal
// belongs to another part (the other leg).
constexpr double kSurfaceMaxOffsetShare = 0.03;
// A vertex whose normal line ends farther than this share of the frame's
// bound from the surface goes to its closest point (SurfaceFitOptions). On
// `amrg-synth --remesh --frames 30` at E = 1: 11 segments, 102 867 B with
// normal moves only; 1 segment, 24 369 B with them.
constexpr double kOffNormalShareOfBound = 0.25;

// One frame's analysis: clean, μ, Reeb graph (timed into the report).
struct Analysis {
  CleanMesh mesh;
  MuField mu;
  ReebGraph graph;
};

StatusOr<Analysis> Analyse(const Frame& frame, const std::string& name, const EncoderOptions& options,
                           EncodeReport& rep) {
  Analysis a;
  rep.analysed_frames += 1;
  auto t0 = std::chrono::steady_clock::now();
  auto mesh = CleanFrame(frame);
  if (!mesh.ok()) return Status(mesh.status().code(), name + ": " + mesh.status().message());
  rep.t_clean += Seconds(t0);
  rep.degenerate_faces += mesh->report.degenerate_faces;
  rep.nonfinite_vertices += mesh->report.nonfinite_vertices;
  rep.tiny_components += mesh->report.tiny_components;
  a.mesh = std::move(mesh).value();

  t0 = std::chrono::steady_clock::now();
  auto mu = ComputeMu(a.mesh, options.mu);
  if (!mu.ok()) return Status(mu.status().code(), name + ": " + mu.status().message());
  rep.t_mu += Seconds(t0);
  a.mu = std::move(mu).value();
  t0 = std::chrono::steady_clock::now();
  auto graph = BuildReebGraph(a.mesh, a.mu, options.reeb);
  if (!graph.ok()) return Status(graph.status().code(), name + ": " + graph.status().message());
  rep.t_graph += Seconds(t0);
  a.graph = std::move(graph).value();
  return a;
}

// The frames of the tracker's current range as read (materials mapped) and
// analysed, kept so that what comes back to them (the measure of each
// packed segment, the restarts that track a frame afresh) neither reads nor
// analyses them again: the analysis of a frame does not depend on the
// segment it is tracked in, so the results are the same. Up to
// EncoderOptions::analysed_vertex_budget vertices; frames beyond it are
// read and analysed again when needed.
class AnalysedFrames {
 public:
  explicit AnalysedFrames(size_t vertex_budget) : budget_(vertex_budget) {}
  struct Entry {
    Frame frame;
    Analysis analysis;
  };
  void Keep(int index, const Frame& frame, const Analysis& analysis) {
    if (vertices_ + frame.positions.size() > budget_ || entries_.count(index)) return;
    vertices_ += frame.positions.size();
    entries_.emplace(index, Entry{frame, analysis});
  }
  const Entry* Find(int index) const {
    const auto it = entries_.find(index);
    return it == entries_.end() ? nullptr : &it->second;
  }
  void Clear() { entries_.clear(), vertices_ = 0; }

 private:
  size_t budget_;
  std::map<int, Entry> entries_;
  size_t vertices_ = 0;
};

// Whether a measured frame misses the bound (kMeasuredShareOfBound of it) in a
// way the encoder acts on: corrections on, frames measured, restarts kept.
bool MissesTheBound(const FrameQuality& q, const EncoderOptions& options) {
  if (options.pose_only || !options.restart_where_bound_missed || options.tracked_error_samples == 0) return false;
  return q.sampled && q.max_error_pct > kMeasuredShareOfBound * options.max_error_pct;
}

// A tracked segment's second pass over its input frames, read again from
// `files`: unless pose-only, the surface corrections (stage 6c) that move
// its base vertices onto each frame's surface, quantised in closed loop
// against the decoder's pose layer; then the surface distance (Hausdorff,
// both directions, % of the input frame's diagonal) of each decoded frame to
// its input, which the report must give (nothing bounds it for a remeshed
// frame). Where a frame t in 1..stop_after_miss_by (of the segment) misses
// the bound, the pass stops after it and leaves `packed` as it was (the
// caller packs a shorter segment), and `before_miss`, if given, gets the
// corrections of frames 0..t-1. Returns the frames measured.
//
// `reuse`: such corrections of an earlier pass whose segment this one cuts
// short at its miss. The corrections look back only, so they are this
// segment's where the decoder's pose layer of its frames is the same; the
// closed loop's check proves it (else every frame is done again), and the
// frames' measures stand.
struct CorrectedPrefix {
  uint32_t levels = 0;
  VertexCorrections corrections;
  std::vector<uint64_t> decoded_hash;
};
StatusOr<uint32_t> FinishTrackedSegment(EncodedSegment& packed, const std::vector<std::string>& files,
                                        const AnalysedFrames& analysed, const EncoderOptions& options,
                                        uint32_t subdivision_levels, uint32_t stop_after_miss_by, EncodeReport& rep,
                                        CorrectedPrefix* before_miss = nullptr,
                                        const CorrectedPrefix* reuse = nullptr) {
  size_t V = packed.base_mesh.mesh.positions.size();
  const bool fits = V * packed.frame_count <= ContainerLimits::kMaxCorrectionVertexFrames;
  if (!options.pose_only && !fits)
    rep.warnings.push_back("the remeshed segment at frame " + std::to_string(packed.first_frame) + " (" +
                           std::to_string(packed.frame_count) + " frames x " + std::to_string(V) +
                           " base vertices) is too long for corrections (at most 2^25 vertex-frames): pose layer only");
  const bool correct = !options.pose_only && fits;
  if (!correct && options.tracked_error_samples == 0) return packed.frame_count;
  EncodedSegment seg = packed;
  if (seg.binding.vertices.empty()) {  // derived as the decoder derives it
    AMRG_ASSIGN_OR_RETURN(seg.binding, ComputeSkinBinding(seg.base_mesh.mesh, seg.graph.vertex_node,
                                                          seg.tracks.node_count, SegmentSkinOptions(seg)));
  }
  CorrectionFrames frames;
  CoincidentVertices coincident;
  VertexCorrections corrections;
  uint32_t levels = 0;
  if (correct) {
    // The corrections' mesh: the base mesh subdivided (subdivision.h) where
    // asked and the segment's vertex-frames allow.
    for (levels = std::min(subdivision_levels, kMaxSubdivisionLevels); levels > 0; --levels) {
      AMRG_ASSIGN_OR_RETURN(SubdividedBase fine, SubdivideBase(seg.base_mesh.mesh, seg.binding, levels));
      if (fine.mesh.positions.size() * seg.frame_count > ContainerLimits::kMaxCorrectionVertexFrames) continue;
      seg.subdivision_levels = levels;
      seg.subdivided_mesh = std::move(fine.mesh);
      seg.subdivided_binding = std::move(fine.binding);
      break;
    }
    V = seg.CorrectedMesh().positions.size();
    seg.welded_corrections = true;
    frames = ComputeCorrectionFrames(seg.CorrectedMesh(), seg.CorrectedBinding());
    coincident = FindCoincidentVertices(seg.CorrectedMesh(), frames);
    corrections.vertex_count = static_cast<uint32_t>(V);
  }
  EvalOptions eval;
  eval.samples = options.tracked_error_samples;
  eval.threads = options.mu.threads;
  eval.vertices_in_hausdorff = true;
  Frame decoded = seg.CorrectedMesh();
  std::vector<uint64_t> decoded_hash;
  bool reused = false;
  if (correct && reuse != nullptr && reuse->levels == levels && reuse->corrections.vertex_count == V &&
      reuse->corrections.frame_count == seg.frame_count) {
    seg.corrections = reuse->corrections;
    reused = CheckClosedLoop(seg, frames, reuse->decoded_hash).ok();
    if (reused) corrections = reuse->corrections;
    seg.corrections.reset();
  }
  // What the corrections cannot remove (input the base mesh does not cover,
  // triangles across a fold): the previous frame's measured RMS, absolute.
  // Steps finer than it buy bits and no accuracy, so a frame's bound is at
  // least that (quantisation then adds about 2 % to the RMS in quadrature).
  double floor = 0;
  for (uint32_t t = 0; t < (reused ? 0 : seg.frame_count); ++t) {
    const AnalysedFrames::Entry* kept = analysed.Find(static_cast<int>(seg.first_frame + t));
    Frame read;
    if (kept == nullptr) {
      AMRG_ASSIGN_OR_RETURN(read, ReadFrame(files[seg.first_frame + t]));
    }
    const Frame& original = kept != nullptr ? kept->frame : read;
    const double diagonal = BoundingBoxDiagonal(original.positions);
    // One tree of the input's surface, for its corrections and its measure
    // (this loop runs only for one of them: see the return above).
    StatusOr<SurfaceDistance> surface = SurfaceDistance::Build(original.positions, original.triangles);
    if (!surface.ok())
      return Status(surface.status().code(), files[seg.first_frame + t] + ": " + surface.status().message());
    if (correct) {
      const double bound = std::max(options.max_error_pct / 100.0 * diagonal, floor);
      const CorrectionSteps steps = QuantisationSteps(bound, options, CorrectionKind::kSurface);
      SurfaceFitOptions fit;
      fit.max_offset = kSurfaceMaxOffsetShare * diagonal;
      fit.off_normal_distance = kOffNormalShareOfBound * bound;
      AMRG_ASSIGN_OR_RETURN(decoded.positions,
                            AppendSurfaceCorrectionFrame(seg, frames, coincident, t, *surface, steps,
                                                         0.5 * Stickiness(options, CorrectionKind::kSurface), fit,
                                                         &corrections));
      decoded_hash.push_back(HashPositions(decoded.positions));
    } else {
      AMRG_RETURN_IF_ERROR(Reconstruct(seg, t, ReconstructMethod::kSkin, decoded.positions));
    }
    if (options.tracked_error_samples > 0) {
      AMRG_ASSIGN_OR_RETURN(FrameError error, CompareFrames(original, decoded, eval, &*surface));
      rep.frame_quality[seg.first_frame + t].max_error_pct = error.hausdorff_pct;
      rep.frame_quality[seg.first_frame + t].sampled = true;
      floor = error.rms_pct / 100.0 * diagonal;
      if (t >= 1 && t <= stop_after_miss_by && MissesTheBound(rep.frame_quality[seg.first_frame + t], options)) {
        if (before_miss != nullptr && correct) {
          before_miss->levels = levels;
          before_miss->corrections = std::move(corrections);
          VertexCorrections& k = before_miss->corrections;
          k.frame_count = t;
          k.steps.resize(t);
          k.modes.resize(t);
          k.values.resize(size_t{t} * V);
          before_miss->decoded_hash.assign(decoded_hash.begin(), decoded_hash.begin() + t);
        }
        return t + 1;
      }
    }
  }
  if (!correct) return seg.frame_count;
  std::vector<size_t> correction_bytes;
  seg.corrections = std::move(corrections);
  AMRG_RETURN_IF_ERROR(EncodeSegmentCorrections(seg, &correction_bytes).status());
  // The closed loop's proof, as for a consistent segment: the decoder's path
  // gives bit for bit what the corrections were quantised against.
  if (!reused) AMRG_RETURN_IF_ERROR(CheckClosedLoop(seg, frames, decoded_hash));
  for (size_t t = 0; t < correction_bytes.size(); ++t) {
    rep.frame_quality[seg.first_frame + t].correction_bytes = correction_bytes[t];
    rep.bytes_corrections += correction_bytes[t];
  }
  packed.corrections = std::move(seg.corrections);
  packed.subdivision_levels = seg.subdivision_levels;
  packed.welded_corrections = seg.welded_corrections;
  return seg.frame_count;
}

// `largest_side`: the largest width or height of the textures stored so far.
StatusOr<EncodedTexture> StoreTexture(const std::string& path, const EncoderOptions& options, EncodeReport& rep,
                                      int& largest_side) {
  AMRG_ASSIGN_OR_RETURN(TextureInfo info, InspectTexture(path));
  rep.texture_width = info.width;
  rep.texture_height = info.height;
  largest_side = std::max({largest_side, info.width, info.height});
  auto bytes = options.texture_quality > 0 ? TranscodeTextureToJpeg(path, options.texture_quality)
                                           : ReadFileMaybeGzip(path);
  if (!bytes.ok()) return IoError("texture " + path + ": " + bytes.status().message());
  EncodedTexture tex;
  tex.file_name = std::filesystem::path(path).filename().string();
  if (options.texture_quality > 0) tex.file_name = std::filesystem::path(tex.file_name).replace_extension(".jpg").string();
  tex.media_type = MediaType(tex.file_name);
  tex.bytes = std::move(bytes).value();
  return tex;
}

// A first frame of several materials: every material, and every texture they
// name once (the first as TEXR, so that a 1.1 reader shows it), under
// distinct file names.
Status StoreMaterials(const Frame& frame, const EncoderOptions& options, EncodeReport& rep, EncodedSequence* seq,
                      int& largest_side) {
  std::vector<std::string> paths;
  int first_width = 0, first_height = 0;
  for (size_t i = 0; i < frame.materials.size(); ++i) {
    const Material& m = frame.materials[i];
    EncodedMaterial e;
    e.name = m.name.empty() ? "material" + std::to_string(i) : m.name;
    if (!m.texture_path.empty()) {
      auto it = std::find(paths.begin(), paths.end(), m.texture_path);
      e.texture = static_cast<uint32_t>(it - paths.begin());
      if (it == paths.end()) {
        AMRG_ASSIGN_OR_RETURN(EncodedTexture tex, StoreTexture(m.texture_path, options, rep, largest_side));
        const std::string stem = std::filesystem::path(tex.file_name).stem().string();
        const std::string ext = std::filesystem::path(tex.file_name).extension().string();
        auto taken = [&](const std::string& n) {
          return (seq->texture && seq->texture->file_name == n) ||
                 std::any_of(seq->extra_textures.begin(), seq->extra_textures.end(),
                             [&](const EncodedTexture& t) { return t.file_name == n; });
        };
        for (int k = 1; taken(tex.file_name); ++k) tex.file_name = stem + "_" + std::to_string(k) + ext;
        if (seq->texture) {
          rep.texture_width = first_width, rep.texture_height = first_height;  // the report names the first
          seq->extra_textures.push_back(std::move(tex));
        } else {
          first_width = rep.texture_width, first_height = rep.texture_height;
          seq->texture = std::move(tex);
        }
        paths.push_back(m.texture_path);
      }
    }
    seq->materials.push_back(std::move(e));
  }
  return Status::Ok();
}

// The base meshes' UV bits (EncoderOptions::uv_bits): the fewest with 2^bits
// at least the texels of the largest texture that the first frame's UV
// range spans, so that the step (range / (2^bits − 1)) is one texel or
// less to 0.1 % and every decoded UV is within half a texel of its input.
int UvBits(const Frame& first_frame, int largest_texture_side, const EncoderOptions& options) {
  if (options.uv_bits > 0) return options.uv_bits;
  if (largest_texture_side <= 0 || !first_frame.has_uvs()) return options.base_mesh.uv_bits;
  Vec2 lo = Vec2::Constant(std::numeric_limits<double>::max()), hi = -lo;
  for (const Vec2& uv : first_frame.uvs)
    if (uv.allFinite()) lo = lo.cwiseMin(uv), hi = hi.cwiseMax(uv);
  const double texels = std::max(hi.x() - lo.x(), hi.y() - lo.y()) * largest_texture_side;
  if (!(texels > 0) || !std::isfinite(texels)) return options.base_mesh.uv_bits;
  constexpr int kMinUvBits = 6, kMaxUvBits = 30;
  return std::clamp(static_cast<int>(std::ceil(std::log2(texels) - 1e-9)), kMinUvBits, kMaxUvBits);
}

// How segments restart where frames miss the bound (EncodeFramesToSink):
// after this many restarts in a row whose segment kept its base alone, every
// frame from the miss on is a segment alone; so it is too after
// kMaxRestartNesting restarts of one range (the restarts recurse).
constexpr int kMaxRestartDepth = 3;
constexpr int kMaxRestartNesting = 64;
// A tracked segment whose second frame misses the bound by less than this
// factor is tried on its base mesh subdivided once more (finish_subdividing).
constexpr double kSubdivisionReach = 2.0;

// The frames after a tracked segment's base, up to `last_measured`, that
// miss the bound (MissesTheBound).
std::vector<int> FramesMissingTheBound(const TrackSegment& track, int last_measured, const EncodeReport& rep,
                                       const EncoderOptions& options) {
  std::vector<int> misses;
  for (int t = track.first_frame + 1; t <= std::min(track.last_frame, last_measured); ++t)
    if (MissesTheBound(rep.frame_quality[static_cast<size_t>(t)], options)) misses.push_back(t);
  return misses;
}

// The segment's first frames only, up to `last_frame`.
void TruncateTrack(int last_frame, TrackSegment* track) {
  track->last_frame = last_frame;
  for (NodeTrack& node : track->nodes) node.poses.resize(static_cast<size_t>(track->frame_count()));
}

}  // namespace

// Segmentation: a frame with the same connectivity as the frame before it
// starts (or continues) a consistent segment; any other frame goes to the
// tracker. Deciding needs one frame of lookahead: a frame waits as `pending`
// until the next one shows whether it is the base of a consistent run.
StatusOr<EncodedSequence> EncodeFramesToSink(const std::string& frames_dir, const EncoderOptions& requested,
                                             const SegmentSink& sink, EncodeReport* report) {
  // What the sequence's first frame decides (the UV bits) is set in a copy.
  EncoderOptions options = requested;
  EncodeReport local;
  EncodeReport& rep = report ? *report : local;
  rep = EncodeReport();
  AMRG_ASSIGN_OR_RETURN(std::vector<std::string> all_files, ListFrames(frames_dir));
  // A chunk (first_frame..last_frame): its own frames are 0..count-1 from
  // here on; `first` places them in the directory (segment starts, the record).
  const uint32_t first = options.first_frame;
  if (all_files.empty() || first > options.last_frame || first >= all_files.size() ||
      (options.last_frame != EncoderOptions::kLastFrame && options.last_frame >= all_files.size()))
    return InvalidArgument("frames " + std::to_string(first) + ":" +
                           (options.last_frame == EncoderOptions::kLastFrame ? std::string("end")
                                                                             : std::to_string(options.last_frame)) +
                           ": expected A:B with 0 <= A <= B < " + std::to_string(all_files.size()) + " (the frames of " +
                           frames_dir + ")");
  const size_t last = std::min<size_t>(options.last_frame, all_files.size() - 1);
  const std::vector<std::string> files(all_files.begin() + first, all_files.begin() + last + 1);

  EncodedSequence seq;
  seq.frame_count = static_cast<uint32_t>(files.size());
  seq.fps = options.fps;
  seq.encoder = std::string("amrg ") + kVersionString;
  SetSequenceFirstFrame(&seq, first);
  rep.frame_quality.assign(files.size(), FrameQuality());
  if (!options.pose_only && !(options.max_error_pct > 0 && options.max_error_pct <= 100))
    return InvalidArgument("max_error_pct must be in (0, 100], got " + std::to_string(options.max_error_pct));
  if (!(options.tangent_step_ratio == 0 || (options.tangent_step_ratio >= 0.1 && options.tangent_step_ratio <= 10)))
    return InvalidArgument("tangent_step_ratio must be 0 (by the bound) or in [0.1, 10]");
  if (!(options.correction_stickiness == 0 ||
        (options.correction_stickiness >= 1 && options.correction_stickiness <= 16)))
    return InvalidArgument("correction_stickiness must be 0 (by the bound) or in [1, 16]");

  // Each segment leaves as soon as it is closed: the encoder holds one at a time.
  auto emit = [&](EncodedSegment&& segment) -> Status {
    rep.nodes += segment.tracks.node_count;
    rep.node_frames += static_cast<size_t>(segment.tracks.node_count) * segment.frame_count;
    rep.segments += 1;
    return sink(seq, std::move(segment));
  };
  std::optional<Tracker> tracker;
  std::vector<BaseFrame> tracked_bases;
  AnalysedFrames analysed(options.analysed_vertex_budget);  // the tracker's frames, for its measures and restarts
  std::optional<ConsistentSegment> consistent;
  std::optional<std::pair<int, Frame>> pending;
  std::vector<Material> sequence_materials;  // the first frame's, when it has several

  // A tracked segment leaves packed, corrected and measured. Its measure
  // stops at the first frame after its base that misses the bound
  // (FramesMissingTheBound); the segment ends before it, and the frames from
  // it to the segment's end are tracked afresh as one range (track_afresh)
  // with the miss as its base: the old pose layer's later misses say nothing
  // of where the new one's will be. `depth` counts the restarts in a row
  // whose segment kept its base alone; kMaxRestartDepth of them (or
  // kMaxRestartNesting restarts of one range, `nesting`) make every frame
  // from the miss on a segment alone (its base mesh is the frame itself).
  // A frame is re-analysed only where `analysed` no longer holds it.
  std::function<Status(int, int, int, int)> track_afresh;
  double restart_analysis_seconds = 0;  // of track_afresh's time, what is counted as read, clean, mu, graph, track
  // A segment of one frame: still (PackStillSegment), packed and finished.
  // Below the coarse bounds, quantised to the bound where that is proven
  // (PackBoundedKeyframe: no corrections, no measure), else corrected and
  // measured like any tracked segment. At coarse bounds the corrected
  // keyframe gives the lower RMS for its bytes (a coarse grid whose
  // vertices move along their normals onto the surface: samba_tvm E 1,
  // 8.72 bpvf at surface RMS 0.070 % against 8.63 at 0.092 % quantised);
  // at fine ones the two lie on one curve (E 0.1 quantised: 13.71 bpvf at
  // 0.0172 %; corrected, E 0.2: 13.82 at 0.0173 %), and the quantised one
  // costs a fifth of the time and holds the bound by construction.
  // A corrected keyframe that misses the bound (a coarse grid's chords
  // across a fold: `amrg-synth --remesh --pieces --seed 3` at E 0.3 had one
  // at 0.33 %) has no segment to restart in: the quantised one replaces it
  // where it is proven.
  auto finish_still = [&](int frame_index, const Frame& frame) -> StatusOr<EncodedSegment> {
    const auto t0 = std::chrono::steady_clock::now();
    FrameQuality& q = rep.frame_quality[static_cast<size_t>(frame_index)];
    q.correction_bytes = 0;  // what an earlier segment's pass over this frame left is not counted
    auto bounded_keyframe = [&]() -> StatusOr<std::optional<EncodedSegment>> {
      AMRG_ASSIGN_OR_RETURN(std::optional<BoundedKeyframe> bounded, PackBoundedKeyframe(frame_index, frame, options));
      if (!bounded) return std::optional<EncodedSegment>();
      rep.bytes_corrections -= q.correction_bytes;  // those of a corrected keyframe it replaces, if any
      q = FrameQuality();
      q.max_error_pct = 100.0 * bounded->vertex_distance / BoundingBoxDiagonal(frame.positions);
      q.keyframe = true;
      rep.t_measure += Seconds(t0);
      return std::optional<EncodedSegment>(std::move(bounded->segment));
    };
    if (!options.pose_only && !CoarseBound(options)) {
      AMRG_ASSIGN_OR_RETURN(std::optional<EncodedSegment> bounded, bounded_keyframe());
      if (bounded) return std::move(*bounded);
    }
    AMRG_ASSIGN_OR_RETURN(EncodedBaseMesh base_mesh, EncodeTrackedBaseMesh(frame, options));
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackStillSegment(frame_index, frame, std::move(base_mesh), options));
    AMRG_RETURN_IF_ERROR(FinishTrackedSegment(seg, files, analysed, options, 0, 0, rep).status());
    if (!options.pose_only && CoarseBound(options) && MissesTheBound(q, options)) {
      AMRG_ASSIGN_OR_RETURN(std::optional<EncodedSegment> bounded, bounded_keyframe());
      if (bounded) return std::move(*bounded);
    }
    rep.t_measure += Seconds(t0);
    return seg;
  };
  // FinishTrackedSegment on the base mesh itself and, where the segment's
  // second frame misses the bound there by less than kSubdivisionReach,
  // subdivided once more (up to options.subdivision_levels): a miss at once
  // is mostly the chords between the corrected vertices, which a level
  // halves at best (measured: 0.24 → 0.12–0.17 % on the generated figure),
  // and a pose layer that drifts later is not. `levels`: those of the last
  // try, which `seg` holds.
  auto finish_subdividing = [&](EncodedSegment& seg, uint32_t& levels, uint32_t stop_after_miss_by,
                                CorrectedPrefix* before_miss) -> StatusOr<uint32_t> {
    const EncodedSegment packed = seg;
    for (levels = 0;; ++levels) {
      AMRG_ASSIGN_OR_RETURN(const uint32_t measured, FinishTrackedSegment(seg, files, analysed, options, levels,
                                                                          stop_after_miss_by, rep, before_miss));
      const FrameQuality& second = rep.frame_quality[seg.first_frame + 1];
      const bool within_reach =
          measured == 2 && MissesTheBound(second, options) &&
          second.max_error_pct <= kSubdivisionReach * kMeasuredShareOfBound * options.max_error_pct;
      if (!within_reach || levels >= std::min(options.subdivision_levels, kMaxSubdivisionLevels))
        return measured;
      seg = packed;
    }
  };
  auto pack_tracked = [&](TrackSegment& track, const BaseFrame& base, int depth, int nesting) -> Status {
    if (track.frame_count() == 1) {
      AMRG_ASSIGN_OR_RETURN(EncodedSegment still, finish_still(track.first_frame, base.frame));
      return emit(std::move(still));
    }
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackTrackedSegment(track, base, options));
    const size_t correction_bytes_before = rep.bytes_corrections;
    auto t1 = std::chrono::steady_clock::now();
    uint32_t levels = 0;
    CorrectedPrefix before_miss;  // what the truncated segment below can keep
    AMRG_ASSIGN_OR_RETURN(const uint32_t measured,
                          finish_subdividing(seg, levels, std::numeric_limits<uint32_t>::max(), &before_miss));
    rep.t_measure += Seconds(t1);
    const std::vector<int> misses =
        FramesMissingTheBound(track, track.first_frame + static_cast<int>(measured) - 1, rep, options);
    const int tracked_last = track.last_frame;
    if (!misses.empty()) {
      // The frames before the first miss keep this segment, measured again
      // as what it now is (the same values: the corrections look back only).
      TruncateTrack(misses.front() - 1, &track);
      rep.bytes_corrections = correction_bytes_before;
      if (track.frame_count() == 1) {
        AMRG_ASSIGN_OR_RETURN(seg, finish_still(track.first_frame, base.frame));
      } else {
        AMRG_ASSIGN_OR_RETURN(seg, PackTrackedSegment(track, base, options));
        t1 = std::chrono::steady_clock::now();
        AMRG_RETURN_IF_ERROR(
            FinishTrackedSegment(seg, files, analysed, options, levels, 0, rep, nullptr, &before_miss).status());
        rep.t_measure += Seconds(t1);
      }
    }
    rep.predicted_node_frames += track.predicted_node_frames();
    const bool kept_base_alone = track.frame_count() == 1;
    AMRG_RETURN_IF_ERROR(emit(std::move(seg)));
    if (misses.empty()) return Status::Ok();
    const int next_depth = kept_base_alone ? depth + 1 : 0;
    if (next_depth >= kMaxRestartDepth || nesting + 1 >= kMaxRestartNesting) {
      rep.bound_restarts += static_cast<size_t>(tracked_last - misses.front() + 1);
      for (int f = misses.front(); f <= tracked_last; ++f)
        AMRG_RETURN_IF_ERROR(track_afresh(f, f, next_depth, nesting + 1));
      return Status::Ok();
    }
    rep.bound_restarts += 1;
    return track_afresh(misses.front(), tracked_last, next_depth, nesting + 1);
  };
  // A frame alone needs no analysis: it is a still segment.
  auto pack_still = [&](int frame_index) -> Status {
    if (const AnalysedFrames::Entry* kept = analysed.Find(frame_index)) {
      AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, finish_still(frame_index, kept->frame));
      return emit(std::move(seg));
    }
    auto t0 = std::chrono::steady_clock::now();
    AMRG_ASSIGN_OR_RETURN(Frame frame, ReadFrame(files[frame_index]));
    rep.t_read += Seconds(t0);
    std::vector<std::string> warnings;  // given when the frame was first read
    MapFrameMaterials(sequence_materials, &frame, &warnings);
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, finish_still(frame_index, frame));
    return emit(std::move(seg));
  };
  track_afresh = [&](int from, int to, int depth, int nesting) -> Status {
    if (from == to) return pack_still(from);
    Tracker afresh(options.tracker);
    std::vector<BaseFrame> bases;
    EncodeReport scratch;  // the frames' repairs and warnings were counted when they were first read
    const auto analysis_start = std::chrono::steady_clock::now();
    for (int i = from; i <= to; ++i) {
      const AnalysedFrames::Entry* kept = analysed.Find(i);
      std::optional<AnalysedFrames::Entry> again;  // read and analysed again
      if (kept == nullptr) {
        auto t0 = std::chrono::steady_clock::now();
        AMRG_ASSIGN_OR_RETURN(Frame frame, ReadFrame(files[i]));
        rep.t_read += Seconds(t0);
        MapFrameMaterials(sequence_materials, &frame, &scratch.warnings);
        AMRG_ASSIGN_OR_RETURN(Analysis a, Analyse(frame, files[i], options, scratch));
        again.emplace(AnalysedFrames::Entry{std::move(frame), std::move(a)});
      }
      const AnalysedFrames::Entry& entry = kept != nullptr ? *kept : *again;
      const Analysis& a = entry.analysis;
      auto t0 = std::chrono::steady_clock::now();
      AMRG_RETURN_IF_ERROR(afresh.Push(i, a.mesh, a.mu, a.graph));
      rep.t_track += Seconds(t0);
      if (afresh.current().first_frame == i)
        bases.push_back({entry.frame, a.mesh.frame_to_welded, VertexNodesWithHosts(a.mesh, a.graph)});
    }
    rep.t_clean += scratch.t_clean;
    rep.analysed_frames += scratch.analysed_frames;
    rep.t_mu += scratch.t_mu;
    rep.t_graph += scratch.t_graph;
    restart_analysis_seconds += Seconds(analysis_start);
    std::vector<TrackSegment> tracks = afresh.Finish();
    if (tracks.size() != bases.size())
      return Internal("encoder: " + std::to_string(tracks.size()) + " segments tracked again but " +
                      std::to_string(bases.size()) + " base frames kept");
    for (size_t s = 0; s < tracks.size(); ++s) AMRG_RETURN_IF_ERROR(pack_tracked(tracks[s], bases[s], depth, nesting));
    return Status::Ok();
  };
  // Set by the probes (track_frame): every tracked frame a keyframe, up to
  // where the tracker's range would have ended.
  bool keyframes_only = false;
  auto close_tracker = [&]() -> Status {
    keyframes_only = false;
    if (!tracker) return Status::Ok();
    auto t0 = std::chrono::steady_clock::now();
    const double analysed_before = restart_analysis_seconds;
    std::vector<TrackSegment> tracks = tracker->Finish();
    if (tracks.size() != tracked_bases.size())
      return Internal("encoder: " + std::to_string(tracks.size()) + " segments tracked but " +
                      std::to_string(tracked_bases.size()) + " base frames kept");
    for (size_t s = 0; s < tracks.size(); ++s) AMRG_RETURN_IF_ERROR(pack_tracked(tracks[s], tracked_bases[s], 0, 0));
    tracker.reset();
    tracked_bases.clear();
    analysed.Clear();
    rep.t_pack += Seconds(t0) - (restart_analysis_seconds - analysed_before);
    return Status::Ok();
  };
  auto close_consistent = [&]() -> Status {
    if (!consistent) return Status::Ok();
    auto t0 = std::chrono::steady_clock::now();
    rep.consistent_segments += 1;
    rep.consistent_frames += consistent->frame_count();
    rep.consistent_vertex_frames += consistent->frame_count() * consistent->base().positions.size();
    std::vector<size_t> correction_bytes;
    AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, consistent->Pack(&correction_bytes));
    for (size_t t = 0; t < correction_bytes.size(); ++t) {
      FrameQuality& q = rep.frame_quality[seg.first_frame + t];
      q.max_error_pct = consistent->max_error_pct()[t];
      q.correction_bytes = correction_bytes[t];
      rep.bytes_corrections += correction_bytes[t];
    }
    AMRG_RETURN_IF_ERROR(emit(std::move(seg)));
    consistent.reset();
    rep.t_pack += Seconds(t0);
    return Status::Ok();
  };
  double tracked_base_area = 0;  // surface area of the current tracked segment's base frame
  // The probe: where the tracker holds one segment and it reaches its
  // second frame, that segment is packed and its second frame measured at
  // once (PackTrackedSegment, FinishTrackedSegment stopping at the miss).
  // Where it misses, the packing would cut the segment to its base and track
  // afresh from the miss (pack_tracked), so that is done now: the base is a
  // keyframe and the tracker starts again from the frame that missed. After
  // kMaxRestartDepth such misses in a row, as on the last restart level,
  // every frame is a keyframe up to where the tracker's range would have
  // ended (close_tracker: a --segment-every boundary, a consistent run, the
  // end), and those frames are not analysed at all (no μ, no graph). The
  // bytes are those of packing the whole range first (on the sequences of
  // docs/RECONSTRUCTION.md); the analysis of most keyframes is spared.
  const bool probing = !options.pose_only && options.restart_where_bound_missed && options.tracked_error_samples > 0;
  int probe_misses = 0;  // in a row
  auto emit_keyframe = [&](int index, const Frame& frame) -> Status {
    AMRG_ASSIGN_OR_RETURN(EncodedSegment still, finish_still(index, frame));
    return emit(std::move(still));
  };
  auto track_frame = [&](int index, Frame frame) -> Status {
    if (keyframes_only) {
      rep.bound_restarts += 1;
      return emit_keyframe(index, frame);
    }
    AMRG_ASSIGN_OR_RETURN(Analysis a, Analyse(frame, files[index], options, rep));
    const double area = SurfaceArea(frame.positions, frame.triangles);
    if (tracker && std::fabs(area - tracked_base_area) > kShapeCutAreaShare * tracked_base_area) {
      rep.shape_cuts += 1;  // another shape: the pose layer of this segment cannot reach it
      AMRG_RETURN_IF_ERROR(close_tracker());
    }
    if (!tracker) tracker.emplace(options.tracker);
    analysed.Keep(index, frame, a);
    auto t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(tracker->Push(index, a.mesh, a.mu, a.graph));
    rep.t_track += Seconds(t0);
    if (tracker->current().first_frame == index) {  // the base frame of a new segment
      tracked_base_area = area;
      tracked_bases.push_back({std::move(frame), a.mesh.frame_to_welded, VertexNodesWithHosts(a.mesh, a.graph)});
      return Status::Ok();
    }
    if (!probing || tracked_bases.size() != 1 || tracker->current().first_frame != index - 1) return Status::Ok();
    t0 = std::chrono::steady_clock::now();
    AMRG_ASSIGN_OR_RETURN(EncodedSegment probe, PackTrackedSegment(tracker->current(), tracked_bases.back(), options));
    uint32_t levels = 0;
    AMRG_RETURN_IF_ERROR(finish_subdividing(probe, levels, 1, nullptr).status());
    rep.t_measure += Seconds(t0);
    if (!MissesTheBound(rep.frame_quality[static_cast<size_t>(index)], options)) {
      probe_misses = 0;
      return Status::Ok();
    }
    rep.bound_restarts += 1;
    const BaseFrame base = std::move(tracked_bases.back());
    tracker.reset();
    tracked_bases.clear();
    AMRG_RETURN_IF_ERROR(emit_keyframe(index - 1, base.frame));
    if (++probe_misses >= kMaxRestartDepth) {
      probe_misses = 0;
      keyframes_only = true;
      analysed.Clear();
      return emit_keyframe(index, frame);
    }
    // Tracked afresh from the frame that missed: it is the new base.
    tracker.emplace(options.tracker);
    t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(tracker->Push(index, a.mesh, a.mu, a.graph));
    rep.t_track += Seconds(t0);
    tracked_base_area = area;
    tracked_bases.push_back({std::move(frame), a.mesh.frame_to_welded, VertexNodesWithHosts(a.mesh, a.graph)});
    return Status::Ok();
  };
  auto start_consistent = [&](int index, const Frame& frame) -> Status {
    AMRG_ASSIGN_OR_RETURN(Analysis a, Analyse(frame, files[index], options, rep));
    auto t0 = std::chrono::steady_clock::now();
    AMRG_ASSIGN_OR_RETURN(ConsistentSegment c, ConsistentSegment::Start(index, frame, a.mesh, a.graph, options));
    consistent.emplace(std::move(c));
    rep.t_track += Seconds(t0);
    return Status::Ok();
  };

  auto add_consistent = [&](int index, const Frame& frame) -> Status {
    // Not cleaned (nothing else needs it): the fit skips non-finite vertices, counted here.
    for (const Vec3& p : frame.positions)
      if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z())) ++rep.nonfinite_vertices;
    auto t0 = std::chrono::steady_clock::now();
    AMRG_RETURN_IF_ERROR(consistent->Add(index, frame));
    rep.t_track += Seconds(t0);
    return Status::Ok();
  };

  // Two cores on a stream: frame i+1 is read and parsed on a second thread
  // while frame i is analysed and tracked (reading is a third of a consistent
  // encode). The frames, and the order of everything done with them, are
  // those of a sequential read, so the bytes are the same for any thread
  // count; errors surface in frame order too. mu.threads = 1: one thread.
  struct FrameRead {
    StatusOr<Frame> frame;
    ReadReport report;
    double seconds;
  };
  auto read_frame = [&files](size_t i) {
    const auto t0 = std::chrono::steady_clock::now();
    ReadReport read_report;
    StatusOr<Frame> frame = ReadFrame(files[i], &read_report);
    return FrameRead{std::move(frame), std::move(read_report), Seconds(t0)};
  };
  // The texture and the materials are the directory's first frame's, for a
  // chunk too: every chunk of a sequence then carries the same ones.
  // The UV bits follow the texture (EncoderOptions::uv_bits), set here
  // before any base mesh is coded.
  auto store_sequence_parts = [&](const Frame& first_frame) -> Status {
    int largest_side = 0;
    if (first_frame.materials.size() > 1) {
      AMRG_RETURN_IF_ERROR(StoreMaterials(first_frame, options, rep, &seq, largest_side));
      sequence_materials = first_frame.materials;
    } else if (!first_frame.texture_path.empty()) {
      AMRG_ASSIGN_OR_RETURN(EncodedTexture tex, StoreTexture(first_frame.texture_path, options, rep, largest_side));
      seq.texture = std::move(tex);
    }
    options.base_mesh.uv_bits = UvBits(first_frame, largest_side, requested);
    rep.uv_bits = first_frame.has_uvs() ? options.base_mesh.uv_bits : 0;
    return Status::Ok();
  };
  if (first > 0) {
    AMRG_ASSIGN_OR_RETURN(Frame first_frame, ReadFrame(all_files[0]));
    AMRG_RETURN_IF_ERROR(store_sequence_parts(first_frame));
  }
  // --segment-every: a frame whose index in the directory is a multiple of
  // segment_every starts a segment, with nothing carried over from the frames
  // before it (the pending frame is tracked, the tracker closed), so that the
  // segments are those of a chunk that starts there.
  auto starts_segment = [&](size_t i) {
    return options.segment_every > 0 && i > 0 && (first + i) % options.segment_every == 0;
  };

  const bool read_ahead = options.mu.threads != 1;
  std::future<FrameRead> next_read;
  if (read_ahead && !files.empty()) next_read = std::async(std::launch::async, read_frame, size_t{0});
  for (size_t i = 0; i < files.size(); ++i) {
    const int index = static_cast<int>(i);
    FrameRead current = read_ahead ? next_read.get() : read_frame(i);
    if (read_ahead && i + 1 < files.size()) next_read = std::async(std::launch::async, read_frame, i + 1);
    StatusOr<Frame>& frame = current.frame;
    const ReadReport& read = current.report;
    if (!frame.ok()) return frame.status();
    rep.t_read += current.seconds;  // on the second thread when reading ahead
    rep.input_bytes += read.input_bytes;
    rep.duplicated_vertices += read.duplicated_vertices;
    rep.canonical_bytes += 12 * frame->positions.size() + 12 * frame->triangles.size() + 8 * frame->uvs.size();
    seq.frame_names.push_back(FrameStem(files[i]));
    for (const std::string& w : read.warnings)
      if (std::find(rep.warnings.begin(), rep.warnings.end(), w) == rep.warnings.end()) rep.warnings.push_back(w);
    if (i == 0 && first == 0) AMRG_RETURN_IF_ERROR(store_sequence_parts(*frame));
    MapFrameMaterials(sequence_materials, &*frame, &rep.warnings);

    if (starts_segment(i)) {
      AMRG_RETURN_IF_ERROR(close_consistent());
      if (pending) AMRG_RETURN_IF_ERROR(track_frame(pending->first, std::move(pending->second)));
      pending.reset();
      AMRG_RETURN_IF_ERROR(close_tracker());
    }
    if (consistent && SameConnectivity(consistent->base(), *frame) && consistent->HasRoomForAFrame()) {
      AMRG_RETURN_IF_ERROR(add_consistent(index, *frame));
    } else {
      AMRG_RETURN_IF_ERROR(close_consistent());
      if (pending && SameConnectivity(pending->second, *frame)) {
        AMRG_RETURN_IF_ERROR(close_tracker());
        AMRG_RETURN_IF_ERROR(start_consistent(pending->first, pending->second));
        pending.reset();
        AMRG_RETURN_IF_ERROR(add_consistent(index, *frame));
      } else {
        if (pending) AMRG_RETURN_IF_ERROR(track_frame(pending->first, std::move(pending->second)));
        pending.emplace(index, std::move(frame).value());
      }
    }
    if (options.progress) options.progress(i + 1, files.size());
  }
  if (pending) AMRG_RETURN_IF_ERROR(track_frame(pending->first, std::move(pending->second)));
  AMRG_RETURN_IF_ERROR(close_consistent());
  AMRG_RETURN_IF_ERROR(close_tracker());

  seq.source_bytes = rep.input_bytes;
  rep.frames = files.size();
  return seq;
}

StatusOr<EncodedSequence> EncodeFrames(const std::string& frames_dir, const EncoderOptions& options,
                                       EncodeReport* report) {
  std::vector<EncodedSegment> segments;
  AMRG_ASSIGN_OR_RETURN(EncodedSequence seq,
                        EncodeFramesToSink(
                            frames_dir, options,
                            [&segments](const EncodedSequence&, EncodedSegment&& segment) {
                              segments.push_back(std::move(segment));
                              return Status::Ok();
                            },
                            report));
  seq.segments = std::move(segments);
  return seq;
}

namespace {

// The report's byte counts: payloads by part (as MeasureParts counts them),
// from the segments' chunks as written and the header's textures.
class PartCounter {
 public:
  void Segment(std::string_view chunks) {
    for (size_t pos = 0; pos + 8 <= chunks.size();) {
      const std::string_view type = chunks.substr(pos, 4);
      uint32_t length = 0;
      for (int i = 0; i < 4; ++i) length |= uint32_t{static_cast<uint8_t>(chunks[pos + 4 + i])} << (8 * i);
      if (type == "BMSH" || type == "CUVS" || type == "FMAT") base_mesh_ += length;
      else if (type == "SKIN") binding_ += length;
      else if (type == "TRCK") tracks_ += length;
      else if (type == "GRPH") graph_ += length;
      else if (IsCorrectionsChunk(type)) corrections_ += length;
      pos += 12 + uint64_t{length};
    }
  }
  void Report(const EncodedSequence& header, uint64_t total, EncodeReport* report) const {
    report->bytes_total = total;
    report->bytes_texture = header.texture ? header.texture->bytes.size() : 0;  // the image files
    for (const EncodedTexture& t : header.extra_textures) report->bytes_texture += t.bytes.size();
    report->bytes_base_mesh = base_mesh_;
    report->bytes_binding = binding_;
    report->bytes_tracks = tracks_;
    report->bytes_graph = graph_;
    report->bytes_corrections = corrections_;
  }

 private:
  size_t base_mesh_ = 0, binding_ = 0, tracks_ = 0, graph_ = 0, corrections_ = 0;
};

}  // namespace

// Each segment is written into its chunks when it is closed and dropped:
// an encode holds one segment and the compressed bytes.
StatusOr<std::string> EncodeToBytes(const std::string& frames_dir, const EncoderOptions& options,
                                    EncodeReport* report) {
  std::string chunks;
  uint32_t segments = 0;
  uint64_t next_frame = 0;
  PartCounter parts;
  auto write_segment = [&](const EncodedSequence& header, EncodedSegment&& segment) -> Status {
    AMRG_ASSIGN_OR_RETURN(std::string bytes,
                          WriteSegmentChunks(segment, segments, next_frame, !header.materials.empty()));
    parts.Segment(bytes);
    chunks += bytes;
    segments += 1;
    next_frame += segment.frame_count;
    return Status::Ok();
  };
  AMRG_ASSIGN_OR_RETURN(EncodedSequence header, EncodeFramesToSink(frames_dir, options, write_segment, report));
  AMRG_ASSIGN_OR_RETURN(std::string bytes, WriteContainerWithSegmentChunks(header, segments, chunks));
  if (report) parts.Report(header, bytes.size(), report);
  return bytes;
}

// The same bytes, with the segments spilled to disk as they are made: what
// grows with the sequence's length is its frame names and the per-frame
// report, not the segments or the file.
Status EncodeToFile(const std::string& frames_dir, const std::string& path, const EncoderOptions& options,
                    EncodeReport* report) {
  AMRG_ASSIGN_OR_RETURN(std::unique_ptr<ContainerFileWriter> writer, ContainerFileWriter::Create(path));
  PartCounter parts;
  auto write_segment = [&](const EncodedSequence& header, EncodedSegment&& segment) -> Status {
    AMRG_ASSIGN_OR_RETURN(std::string bytes, writer->Add(segment, !header.materials.empty()));
    parts.Segment(bytes);
    return Status::Ok();
  };
  AMRG_ASSIGN_OR_RETURN(EncodedSequence header, EncodeFramesToSink(frames_dir, options, write_segment, report));
  AMRG_ASSIGN_OR_RETURN(uint64_t size, writer->Finish(header));
  if (report) parts.Report(header, size, report);
  return Status::Ok();
}

StatusOr<PartSizes> MeasureParts(const EncodedSequence& sequence) {
  PartSizes p;
  if (sequence.texture) p.texture = sequence.texture->bytes.size();
  for (const EncodedTexture& t : sequence.extra_textures) p.texture += t.bytes.size();
  for (const EncodedSegment& s : sequence.segments) {
    // CUVS is the base mesh's UVs, FMAT its triangles' materials
    p.base_mesh += s.base_mesh.bytes.size() + s.base_mesh.corner_uvs.size() + s.base_mesh.face_materials.size();
    AMRG_ASSIGN_OR_RETURN(std::string tracks, EncodeTracks(s.tracks));
    AMRG_ASSIGN_OR_RETURN(std::string graph, EncodeGraph(s.graph));
    p.tracks += tracks.size();
    p.graph += graph.size();
    if (s.corrections) {
      AMRG_ASSIGN_OR_RETURN(std::string corrections, EncodeSegmentCorrections(s));
      p.corrections += corrections.size();
    }
    if (!s.binding.vertices.empty()) {
      AMRG_ASSIGN_OR_RETURN(std::string skin, EncodeSkinBinding(s.binding, s.tracks.node_count));
      p.binding += skin.size();
    }
  }
  p.total = p.base_mesh + p.texture + p.binding + p.tracks + p.graph + p.corrections;
  return p;
}

}  // namespace amrg

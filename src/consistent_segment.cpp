// A consistent-connectivity segment being built: see consistent_segment.h.
#include "consistent_segment.h"

#include <tbb/task_group.h>

#include <algorithm>
#include <cmath>

#include "amrg/materials.h"

namespace amrg::internal {

StatusOr<ConsistentSegment> ConsistentSegment::Start(int frame_index, const Frame& frame, const CleanMesh& mesh,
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

bool ConsistentSegment::HasRoomForAFrame() const {
  return node_count() * (frame_count() + 1) <= ContainerLimits::kMaxNodeFrames &&
         base_.positions.size() * (frame_count() + 1) <= ContainerLimits::kMaxCorrectionVertexFrames;
}

Status ConsistentSegment::Add(int frame_index, const Frame& frame) {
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

StatusOr<EncodedSegment> ConsistentSegment::Pack(std::vector<size_t>* correction_bytes) {
  AMRG_RETURN_IF_ERROR(RecordUnrecorded());
  AMRG_ASSIGN_OR_RETURN(EncodedSegment seg, PackSegment(track_, std::move(base_mesh_), std::move(vertex_node_),
                                                        diagonal_, /*store_rotations=*/true, *options_));
  // Stored where it crosses bridges (see BindAcrossPieces) or on request
  // (EncoderOptions::store_binding); else the decoder derives it with the
  // SKNP parameters.
  const bool store = !across_pieces_.vertices.empty() || (options_->store_binding && node_count() > 1);
  const SkinBinding& stored = !across_pieces_.vertices.empty() ? across_pieces_ : binding_;
  if (store) seg.binding = stored;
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
  seg.binding = store ? stored : SkinBinding();  // empty unless stored: the decoder derives it
  return seg;
}

CorrectionSteps ConsistentSegment::StepsFor(const std::vector<Vec3>& positions) const {
  return QuantisationSteps(options_->max_error_pct / 100.0 * BoundingBoxDiagonal(positions), *options_,
                           CorrectionKind::kVertex);
}

Status ConsistentSegment::RecordUnrecorded() {
  if (!unrecorded_) return Status::Ok();
  UnrecordedFrame frame = std::move(*unrecorded_);
  unrecorded_.reset();
  return Record(frame.positions, frame.motion);
}

Status ConsistentSegment::Record(const std::vector<Vec3>& positions, const std::vector<NodeMotion>& motion) {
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
                                              PredictionSlack(*options_, CorrectionKind::kVertex),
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

double ConsistentSegment::LargestVertexDistance(const std::vector<Vec3>& decoded, const std::vector<Vec3>& positions) {
  double worst = 0;
  for (size_t v = 0; v < decoded.size() && v < positions.size(); ++v) {
    const double d = (decoded[v] - positions[v]).norm();
    if (std::isfinite(d)) worst = std::max(worst, d);
  }
  return worst;
}

}  // namespace amrg::internal

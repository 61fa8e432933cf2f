// Stage 5 for consistent connectivity (vertex_fit.h): a segment of frames
// that share the base frame's vertices and faces, its node motion fitted to
// the vertices and, unless pose-only, each frame's corrections quantised in
// closed loop. Internal to the library (EncodeFramesToSink, encoder.cpp).
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "amrg/vertex_fit.h"
#include "segment_packing.h"

namespace amrg::internal {

// A consistent-connectivity segment being built (vertex_fit.h): the base
// frame's graph and canonical mesh in the input's own layout, the decoder's
// skin binding of it, one fitted pose per node per frame and, unless pose
// only, each frame's corrections (corrections.h), quantised against what the
// decoder will reconstruct.
class ConsistentSegment {
 public:
  static StatusOr<ConsistentSegment> Start(int frame_index, const Frame& frame, const CleanMesh& mesh,
                                           const ReebGraph& graph, const EncoderOptions& options);

  const Frame& base() const { return base_; }
  size_t node_count() const { return track_.nodes.size(); }
  size_t frame_count() const { return static_cast<size_t>(track_.frame_count()); }
  // Whether one more frame fits the container's per-segment limits.
  bool HasRoomForAFrame() const;

  // Frame `frame_index` (the next one), SameConnectivity with the base. It
  // is fitted while the frame before it is recorded (Record: the decoder's
  // pose layer, the corrections, the error) on a second thread: a fit needs
  // only the fits before it, a record only its own frame's fit, so each sees
  // what it would in sequence and the bytes are the same for any thread
  // count. Its own record waits for the next Add or for Pack.
  Status Add(int frame_index, const Frame& frame);

  // The largest distance of a decoded vertex to its input vertex, per frame,
  // in % of the frame's bounding-box diagonal (≥ the Hausdorff distance of
  // the surfaces: the faces are the same). Complete once Pack has run.
  const std::vector<double>& max_error_pct() const { return max_error_pct_; }

  // The packed segment and, per frame, the bytes its corrections take.
  StatusOr<EncodedSegment> Pack(std::vector<size_t>* correction_bytes);

 private:
  CorrectionSteps StepsFor(const std::vector<Vec3>& positions) const;

  // A fitted frame whose Record is still to come (see Add).
  struct UnrecordedFrame {
    std::vector<Vec3> positions;
    std::vector<NodeMotion> motion;
  };

  Status RecordUnrecorded();

  // Appends the next frame's poses; reconstructs it as the decoder will (pose
  // layer from the quantised tracks, then its corrections) and records its
  // error. `positions`: the input frame's.
  Status Record(const std::vector<Vec3>& positions, const std::vector<NodeMotion>& motion);

  // The largest distance of a decoded vertex to its input vertex (non-finite
  // ones skipped).
  static double LargestVertexDistance(const std::vector<Vec3>& decoded, const std::vector<Vec3>& positions);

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

}  // namespace amrg::internal

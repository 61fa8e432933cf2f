// The decoder: .amrg bytes → EncodedSequence → skin binding → frames.
// See include/amrg/codec.h.
#include <filesystem>

#include "amrg/codec.h"
#include "amrg/corrections.h"
#include "amrg/frame_patch.h"
#include "amrg/io.h"
#include "amrg/materials.h"
#include "amrg/metrics.h"
#include "amrg/subdivision.h"

namespace amrg {

SkinOptions SegmentSkinOptions(const EncodedSegment& segment, const SkinOptions& options) {
  SkinOptions out = options;
  if (segment.skin_parameters) {
    out.spread = segment.skin_parameters->spread_milli / 1000.0;
    out.max_steps = static_cast<int>(segment.skin_parameters->max_steps);
  }
  return out;
}

Status BindSegment(EncodedSegment& s, const SkinOptions& options) {
  if (s.binding.vertices.empty()) {
    AMRG_ASSIGN_OR_RETURN(s.binding, ComputeSkinBinding(s.base_mesh.mesh, s.graph.vertex_node, s.tracks.node_count,
                                                        SegmentSkinOptions(s, options)));
  }
  if (s.subdivision_levels > 0 && s.subdivided_binding.vertices.size() != s.corrections->vertex_count) {
    AMRG_ASSIGN_OR_RETURN(SubdividedBase fine, SubdivideBase(s.base_mesh.mesh, s.binding, s.subdivision_levels));
    s.subdivided_mesh = std::move(fine.mesh);
    s.subdivided_binding = std::move(fine.binding);
  }
  if (s.corrections && s.correction_frames.basis.size() != s.CorrectedMesh().positions.size())
    s.correction_frames = ComputeCorrectionFrames(s.CorrectedMesh(), s.CorrectedBinding());
  return Status::Ok();
}

Status BindSegments(EncodedSequence& sequence, const SkinOptions& options) {
  for (EncodedSegment& s : sequence.segments) AMRG_RETURN_IF_ERROR(BindSegment(s, options));
  return Status::Ok();
}

StatusOr<Frame> DecodeFrame(const EncodedSequence& sequence, uint32_t index, ReconstructMethod method,
                            bool pose_only) {
  for (const EncodedSegment& s : sequence.segments) {
    if (index < s.first_frame || index >= s.first_frame + s.frame_count) continue;
    const bool corrected = s.corrections && !pose_only && method == ReconstructMethod::kSkin;
    if (corrected && s.subdivision_levels > 0 && s.subdivided_binding.vertices.size() != s.corrections->vertex_count)
      return InvalidArgument("frame " + std::to_string(index) +
                             ": its segment's subdivided mesh is not derived (BindSegments first)");
    Frame out = corrected ? s.CorrectedMesh() : s.base_mesh.mesh;
    out.materials = SequenceMaterials(sequence);
    if (!out.materials.empty()) {
      out.material_name = out.materials[0].name;
      out.texture_path = out.materials[0].texture_path;
    }
    if (corrected) {
      CorrectionFrames computed;  // only for a sequence BindSegments has not seen
      const bool bound = s.correction_frames.basis.size() == out.positions.size();
      if (!bound) computed = ComputeCorrectionFrames(s.CorrectedMesh(), s.CorrectedBinding());
      AMRG_RETURN_IF_ERROR(
          ReconstructCorrected(s, bound ? s.correction_frames : computed, index - s.first_frame, out.positions));
      if (const FramePatch* patch = FindFramePatch(s, index - s.first_frame)) {
        const Status applied = ApplyFramePatch(*patch, out);
        if (!applied.ok()) return Status(applied.code(), "frame " + std::to_string(index) + ": " + applied.message());
      }
    } else {
      AMRG_RETURN_IF_ERROR(Reconstruct(s, index - s.first_frame, method, out.positions));
    }
    return out;
  }
  return InvalidArgument("frame " + std::to_string(index) + " is not in the sequence (" +
                         std::to_string(sequence.frame_count) + " frames)");
}


namespace {

// A .amrg file as a FrameSource for amrg-eval: frames decoded on demand
// with the default reconstruction.
class AmrgFrameSource : public FrameSource {
 public:
  AmrgFrameSource(EncodedSequence sequence, uint64_t total, uint64_t geometry)
      : sequence_(std::move(sequence)), total_(total), geometry_(geometry) {}
  size_t frame_count() const override { return sequence_.frame_count; }
  StatusOr<Frame> Load(size_t index) override {
    return DecodeFrame(sequence_, static_cast<uint32_t>(index), ReconstructMethod::kSkin);
  }
  std::string frame_name(size_t index) const override {
    return index < sequence_.frame_names.size() ? sequence_.frame_names[index] : FrameSource::frame_name(index);
  }
  std::optional<uint64_t> total_bytes() const override { return total_; }
  std::optional<uint64_t> geometry_bytes() const override { return geometry_; }

 private:
  EncodedSequence sequence_;
  uint64_t total_, geometry_;
};

}  // namespace

StatusOr<std::unique_ptr<FrameSource>> OpenAmrgFrameSource(const std::string& path) {
  AMRG_ASSIGN_OR_RETURN(std::string bytes, ReadFileMaybeGzip(path));
  auto sequence = ReadContainer(bytes);
  if (!sequence.ok()) return Status(sequence.status().code(), path + ": " + sequence.status().message());
  AMRG_RETURN_IF_ERROR(BindSegments(*sequence));
  uint64_t texture = 0;
  AMRG_ASSIGN_OR_RETURN(std::vector<ChunkInfo> chunks, ListChunks(bytes));
  for (const ChunkInfo& c : chunks)
    if (c.type == "TEXR" || c.type == "TEXA") texture += c.length + 12;  // type + length + payload + CRC
  const uint64_t total = bytes.size();
  return std::unique_ptr<FrameSource>(new AmrgFrameSource(std::move(sequence).value(), total, total - texture));
}

}  // namespace amrg

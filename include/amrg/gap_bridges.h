// Stage 1c: gap bridges, so that a character exported in many pieces is one
// shape for μ and the Reeb graph.
//
// Game and cartoon exports come as dozens of unwelded pieces: a hand, a
// forearm, a sleeve, a belt, each its own open component, with duplicated
// seam vertices, overlaps, and small pieces (eyes, buttons, feathers)
// floating just off the surface. Seams with exactly equal positions are
// welded by CleanFrame; the rest touch only *nearly*. A gap bridge is an
// extra edge between two vertices of different pieces that lie within the
// gap of each other's surface: the geodesic graph walks across it (one μ
// field over the welded-by-proximity shape), the Reeb graph joins regions
// across it (nodes span pieces, a hand follows its forearm) and, when the
// segment says so, the skin weights diffuse across it (no crack opens at a
// seam between two pieces).
//
// The gap: kDefaultBridgeGap = 0.5 % of the frame's bounding-box diagonal
// (about 1 cm on a 1.8 m character, whose diagonal is about 2 m). Pieces of
// an export sit closer than that to what they belong to (seam offsets,
// sleeves over arms, eyes in their sockets, buttons on a coat: 0.05–0.3 %
// on the generated figure, a few millimetres on real exports), while parts
// that are meant to be apart (a hanging hand and the thigh, two legs in a
// stride) are several centimetres apart. Surfaces that touch (a hand on the
// hip) are bridged at any gap; a frame with such a contact is a topology
// change the tracker handles as it does for a welded figure.
#pragma once

#include <cstdint>
#include <vector>

#include "amrg/types.h"

namespace amrg {

// Share of the bounding-box diagonal below which two pieces are one shape.
constexpr double kDefaultBridgeGap = 0.005;

struct GapBridge {
  uint32_t a = 0, b = 0;  // vertex ids, a < b, in different pieces
  double length = 0;      // |p_a − p_b|
};

// Bridges between the pieces of a mesh.
//
//   positions  #V vertex positions
//   triangles  #T faces (indices into positions)
//   piece      #V piece id of each vertex (face-connected component)
//   gap        absolute distance, >= 0 (0: no bridges)
//
// Vertex a gets one bridge to each other piece P whose surface comes within
// `gap` of it (exact point-to-triangle distance): to the corner of P's
// nearest triangle that is nearest to a. Vertices used by no triangle get
// none. The result is sorted by (a, b), without duplicates; deterministic.
// Cost: O(#V · k) with k the vertices within gap + the 99th-percentile edge
// length of a vertex (a uniform grid), so a mesh of one piece costs one grid.
std::vector<GapBridge> FindGapBridges(const std::vector<Vec3>& positions, const std::vector<Triangle>& triangles,
                                      const std::vector<uint32_t>& piece, double gap);

}  // namespace amrg

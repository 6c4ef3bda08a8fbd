#pragma once
// A closed box mesh for tests of mesh-based code (shape metrics, meshing).

#include <Eigen/Core>

#include "nudge/core/triangle_mesh.hpp"

namespace nudge::test {

/// The axis-aligned box [lo, hi]: 8 vertices, 12 outward (counter-clockwise) triangles.
inline TriangleMesh boxMesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back((i & 1) ? hi.x() : lo.x(), ((i >> 1) & 1) ? hi.y() : lo.y(),
                            ((i >> 2) & 1) ? hi.z() : lo.z());
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.faces.emplace_back(q[0], q[1], q[2]);
    m.faces.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

}  // namespace nudge::test

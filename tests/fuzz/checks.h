#pragma once
// What every accepted input must give, whichever parser read it.
#include <sd/core/mesh/mesh.h>
#include <sd/splat/camera.h>

#include <cmath>

#include "target.h"

namespace sd::fuzz {

/// Finite vertices, every face index a vertex.
inline void check_mesh(const Mesh& m) {
  check(m.V.allFinite(), "mesh: accepted a non-finite vertex");
  if (m.F.size() > 0)
    check(m.F.minCoeff() >= 0 && m.F.maxCoeff() < m.V.rows(), "mesh: accepted a face index out of range");
}

/// A usable camera: positive whole sizes, positive finite focal lengths, an orthonormal rotation.
inline void check_camera(const Camera& c) {
  check(c.width > 0 && c.height > 0, "camera: accepted a non-positive size");
  check(std::isfinite(c.fx) && std::isfinite(c.fy) && c.fx > 0 && c.fy > 0, "camera: accepted a bad focal length");
  check(std::isfinite(c.cx) && std::isfinite(c.cy), "camera: accepted a non-finite principal point");
  check(c.t.allFinite() && c.R.allFinite(), "camera: accepted a non-finite pose");
  check((c.R * c.R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-2,
        "camera: accepted a non-orthonormal rotation");
  double depth = 0;
  (void)c.project(Eigen::Vector3d(0.25, -0.5, 1.0), &depth);
}

}  // namespace sd::fuzz

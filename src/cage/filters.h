#pragma once
// Internal to the cage builders and checks (verify.cpp, sweep.cpp): certain-sign floating-point
// filters in front of CGAL's exact predicates.
#include <cmath>

namespace sd::cage_internal {

// Floating-point filters with Shewchuk's static error bounds [shewchuk-predicates]: a sign they
// return as certain is the exact sign; 0 means "not certain" and the exact test decides.
inline constexpr double kEps = 1.1102230246251565e-16;  // 2^-53
inline constexpr double kO3dBound = (7.0 + 56.0 * kEps) * kEps;
inline constexpr double kCcwBound = (3.0 + 16.0 * kEps) * kEps;

// Certain sign of orient3d(a, b, c, d) (the determinant of a−d, b−d, c−d), or 0.
inline int orient3d_certain(const double* a, const double* b, const double* c, const double* d) {
  const double adx = a[0] - d[0], ady = a[1] - d[1], adz = a[2] - d[2];
  const double bdx = b[0] - d[0], bdy = b[1] - d[1], bdz = b[2] - d[2];
  const double cdx = c[0] - d[0], cdy = c[1] - d[1], cdz = c[2] - d[2];
  const double bc = bdx * cdy - cdx * bdy, ca = cdx * ady - adx * cdy, ab = adx * bdy - bdx * ady;
  const double det = adz * bc + bdz * ca + cdz * ab;
  const double permanent = std::abs(adz) * (std::abs(bdx * cdy) + std::abs(cdx * bdy)) +
                           std::abs(bdz) * (std::abs(cdx * ady) + std::abs(adx * cdy)) +
                           std::abs(cdz) * (std::abs(adx * bdy) + std::abs(bdx * ady));
  const double bound = kO3dBound * permanent;
  return det > bound ? 1 : det < -bound ? -1 : 0;
}

// True when the triangle is certainly not degenerate (some axis projection has a certain
// non-zero orientation).
inline bool certainly_proper(const double* t) {
  for (int k = 0; k < 3; ++k) {
    const int x = (k + 1) % 3, y = (k + 2) % 3;
    const double l = (t[x] - t[6 + x]) * (t[3 + y] - t[6 + y]), r = (t[y] - t[6 + y]) * (t[3 + x] - t[6 + x]);
    const double det = l - r;
    if (std::abs(det) > kCcwBound * (std::abs(l) + std::abs(r))) return true;
  }
  return false;
}

}  // namespace sd::cage_internal

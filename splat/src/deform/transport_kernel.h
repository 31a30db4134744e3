#pragma once
// The batched Gaussian transport kernel's interface: plain data only, no Eigen or standard library
// headers, because the kernel is compiled once per instruction set (transport_sse2/avx2/avx512.cpp)
// and an inline function shared with baseline units could otherwise be taken from the wrong one.
// Private to sd::splat (transport.cpp fills the lanes and picks the kernel).
#include <cstdint>

namespace sd::detail {

inline constexpr int kTransportLanes = 16;

// Up to kTransportLanes Gaussians to move by their local affine maps (μ', J), as
// transport_gaussian: each lane points at the Gaussian's rows (read from the *_in rows, then
// written, in place when they are the same).
struct TransportLanes {
  int n = 0;          // lanes in use (the rest are ignored)
  int sh_degree = 0;  // 0 … 3
  double mu[3][kTransportLanes];
  double J[9][kTransportLanes];  // row-major: J[3 r + c]
  float* mean[kTransportLanes];
  float* rotation[kTransportLanes];  // w, x, y, z
  float* log_scale[kTransportLanes];
  float* sh[kTransportLanes];  // 3 (degree + 1)² floats, coefficient-major
  // The rows read (the Gaussian before its move): the ones above, or another scene's.
  const float* rotation_in[kTransportLanes];
  const float* log_scale_in[kTransportLanes];
  const float* sh_in[kTransportLanes];
  // Out: 1 where the lane was moved; 0 where it needs the scalar path (a reflection, a (nearly)
  // singular J, an iteration that did not converge): nothing of that Gaussian was written.
  unsigned char ok[kTransportLanes];
};

// The SH band rotation's fixed sample directions and operators (transport.cpp's BandFit).
struct ShBandTables {
  double dirs[7][3];
  double p2[5][7];      // least squares, band 2
  double p3[7][7];      // inverse, band 3
  double c2[5], c3[7];  // the basis constants (kShC2, kShC3) in double
};

using TransportKernel = void (*)(TransportLanes& lanes, const ShBandTables& tables);
void transport_lanes_sse2(TransportLanes& lanes, const ShBandTables& tables);
void transport_lanes_avx2(TransportLanes& lanes, const ShBandTables& tables);
void transport_lanes_avx512(TransportLanes& lanes, const ShBandTables& tables);

}  // namespace sd::detail

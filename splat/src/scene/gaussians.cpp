#include <sd/core/error.h>
#include <sd/splat/gaussians.h>

#include <Eigen/Geometry>
#include <cstdint>
#ifdef __linux__
#include <sys/mman.h>
#endif

namespace sd {

void Gaussians::resize(Eigen::Index n, int degree) {
  if (degree < 0 || degree > 3) throw InvalidInput("Gaussians::resize: SH degree must be 0..3");
  sh_degree = degree;
  means.setZero(n, 3);
  rotations.setZero(n, 4);
  rotations.col(0).setOnes();
  log_scales.setZero(n, 3);
  opacity_logits.setZero(n);
  sh.setZero(n, 3 * sh_coeffs());
  extras.clear();
}

namespace {
// Ask Linux for transparent huge pages on the 2 MiB-aligned interior of a large array: loading a
// big scene otherwise spends much of its time in page faults. Purely advisory.
void advise_huge(void* data, std::size_t bytes) {
#ifdef __linux__
  constexpr std::uintptr_t kHuge = 2u << 20;
  if (bytes < 4 * kHuge) return;
  const std::uintptr_t b = (reinterpret_cast<std::uintptr_t>(data) + kHuge - 1) & ~(kHuge - 1);
  const std::uintptr_t e = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHuge - 1);
  if (e > b) ::madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
#endif
}
}  // namespace

void Gaussians::allocate(Eigen::Index n, int degree) {
  if (degree < 0 || degree > 3) throw InvalidInput("Gaussians::allocate: SH degree must be 0..3");
  sh_degree = degree;
  means.resize(n, 3);
  rotations.resize(n, 4);
  log_scales.resize(n, 3);
  opacity_logits.resize(n);
  sh.resize(n, 3 * sh_coeffs());
  extras.clear();
  advise_huge(means.data(), sizeof(float) * means.size());
  advise_huge(rotations.data(), sizeof(float) * rotations.size());
  advise_huge(log_scales.data(), sizeof(float) * log_scales.size());
  advise_huge(sh.data(), sizeof(float) * sh.size());
}

void Gaussians::filter(const std::vector<bool>& keep) {
  const Eigen::Index n = size();
  if (static_cast<Eigen::Index>(keep.size()) != n) throw InvalidInput("Gaussians::filter: mask size mismatch");
  Eigen::Index m = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    if (m != i) {
      means.row(m) = means.row(i);
      rotations.row(m) = rotations.row(i);
      log_scales.row(m) = log_scales.row(i);
      opacity_logits(m) = opacity_logits(i);
      sh.row(m) = sh.row(i);
      for (auto& e : extras) e.values[m] = e.values[i];
    }
    ++m;
  }
  means.conservativeResize(m, 3);
  rotations.conservativeResize(m, 4);
  log_scales.conservativeResize(m, 3);
  opacity_logits.conservativeResize(m);
  sh.conservativeResize(m, sh.cols());
  for (auto& e : extras) e.values.resize(m);
}

Eigen::Matrix3f covariance(const Gaussians& g, Eigen::Index i) {
  Eigen::Vector4f q = g.rotations.row(i).transpose();
  q /= q.norm();
  const float r = q(0), x = q(1), y = q(2), z = q(3);
  Eigen::Matrix3f R;
  R << 1.f - 2.f * (y * y + z * z), 2.f * (x * y - r * z), 2.f * (x * z + r * y), 2.f * (x * y + r * z),
      1.f - 2.f * (x * x + z * z), 2.f * (y * z - r * x), 2.f * (x * z - r * y), 2.f * (y * z + r * x),
      1.f - 2.f * (x * x + y * y);
  Eigen::Vector3f s(std::exp(g.log_scales(i, 0)), std::exp(g.log_scales(i, 1)), std::exp(g.log_scales(i, 2)));
  Eigen::Matrix3f M = R * s.asDiagonal();
  return M * M.transpose();
}

}  // namespace sd

// Binding caches (`--bind-cache`): header, trailer and every record read back in chunks.
#include <sd/core/coords/binding.h>
#include <sd/core/coords/grid_binding.h>

#include <cstring>
#include <vector>

#include "target.h"

SD_FUZZ_TARGET(binding_cache) {
  const auto path = sd::fuzz::scratch_file(data, size, ".bind");
  return sd::fuzz::refusal_ok([&] {
    sd::BindingReader r(path, sd::BindingKey{});
    const std::size_t n = r.key().points;
    for (std::size_t first = 0; first < n; first += 7) {
      const std::size_t count = std::min<std::size_t>(7, n - first);
      const sd::CageBinding b = r.read(first, count);
      sd::fuzz::check(static_cast<std::size_t>(b.points()) == count, "binding: chunk of the wrong size");
      for (Eigen::Index i = 0; i < b.points(); ++i) (void)b.inside(i);
    }
  });
}

// Grid binding caches (`--binding grid --bind-cache`): header, trailer, every index, then a map of
// every point. The file's own grid options are passed back (the header's bytes 48–80), so a
// mutation reaches the checks after the options' comparison.
SD_FUZZ_TARGET(grid_binding_cache) {
  const auto path = sd::fuzz::scratch_file(data, size, ".bind");
  sd::GridBindingOptions o;
  if (size >= 80) {
    std::uint64_t cells = 0;
    std::memcpy(&cells, data + 48, 8);
    o.cells = static_cast<int>(cells & 0x7fffffff);
    std::memcpy(&o.position_tolerance, data + 56, 8);
    std::memcpy(&o.jacobian_tolerance, data + 64, 8);
    std::memcpy(&o.max_node_share, data + 72, 8);
  }
  return sd::fuzz::refusal_ok([&] {
    const sd::GridBinding g = sd::GridBinding::load(path, sd::BindingKey{}, o);
    if (g.basis() > 4096 || g.points() > 4096) return;  // (the seed is small; a mutation's large binding reads slowly)
    const Eigen::MatrixX3d delta = Eigen::MatrixX3d::Constant(g.basis(), 3, 0.01);
    const sd::GridBinding::Prepared p = g.prepare(delta);
    std::vector<Eigen::Index> idx(static_cast<std::size_t>(g.points()));
    std::vector<Eigen::Vector3d> x(idx.size(), Eigen::Vector3d(0.5, 0.5, 0.5)), y(idx.size());
    std::vector<Eigen::Matrix3d> J(idx.size());
    for (std::size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<Eigen::Index>(i);
    g.map_batch(p, idx.data(), idx.size(), x.data(), y.data(), J.data());
    for (Eigen::Index i = 0; i < g.points(); ++i) (void)g.inside(i);
  });
}

#include <sd/core/cage/region.h>
#include <sd/core/error.h>

#include <algorithm>

namespace sd {

std::vector<bool> select_region(const Mesh& m, const Region& r) {
  const std::size_t n = static_cast<std::size_t>(m.V.rows());
  std::vector<bool> sel(n, r.kind == Region::Kind::All);
  switch (r.kind) {
    case Region::Kind::All:
      break;
    case Region::Kind::Sphere:
      if (!(r.radius > 0)) throw InvalidInput(r.name + ": a sphere needs a radius > 0");
      for (Eigen::Index i = 0; i < m.V.rows(); ++i) sel[i] = (m.V.row(i) - r.center.transpose()).norm() <= r.radius;
      break;
    case Region::Kind::Box:
      for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
        bool in = true;
        for (int a = 0; a < 3; ++a)
          in = in && m.V(i, a) >= std::min(r.lo(a), r.hi(a)) && m.V(i, a) <= std::max(r.lo(a), r.hi(a));
        sel[i] = in;
      }
      break;
    case Region::Kind::Plane: {
      const double len = r.normal.norm();
      if (!(len > 0)) throw InvalidInput(r.name + ": the plane normal is zero");
      for (Eigen::Index i = 0; i < m.V.rows(); ++i)
        sel[i] = m.V.row(i).dot(r.normal.transpose()) / len >= r.offset / len;
      break;
    }
    case Region::Kind::Indices:
      for (long long i : r.indices) {
        if (i < 0 || i >= m.V.rows())
          throw InvalidInput(r.name + ": vertex index " + std::to_string(i) + " out of range (mesh has " +
                             std::to_string(m.V.rows()) + ")");
        sel[static_cast<std::size_t>(i)] = true;
      }
      break;
  }
  return sel;
}

Mesh region_submesh(const Mesh& m, const std::vector<bool>& sel) {
  std::vector<int> remap(m.V.rows(), -1);
  std::vector<double> vs;
  std::vector<int> fs;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    if (!sel[m.F(f, 0)] || !sel[m.F(f, 1)] || !sel[m.F(f, 2)]) continue;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[m.F(f, k)];
      if (r < 0) {
        r = static_cast<int>(vs.size() / 3);
        vs.insert(vs.end(), {m.V(m.F(f, k), 0), m.V(m.F(f, k), 1), m.V(m.F(f, k), 2)});
      }
      fs.push_back(r);
    }
  }
  if (fs.empty()) throw InvalidInput("region selects no face of the mesh");
  return mesh_from_lists(vs, fs);
}

}  // namespace sd

#include <sd/core/cage/proxy.h>
#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/spatial.h>
#include <sd/core/mesh/winding.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace sd {

std::vector<int> face_components(const Mesh& m, int& count) {
  std::vector<int> parent(m.V.rows());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    parent[find(m.F(f, 0))] = find(m.F(f, 1));
    parent[find(m.F(f, 1))] = find(m.F(f, 2));
  }
  std::vector<int> label(m.V.rows(), -1), comp(m.F.rows());
  count = 0;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const int r = find(m.F(f, 0));
    if (label[r] < 0) label[r] = count++;
    comp[f] = label[r];
  }
  return comp;
}

Mesh keep_faces(const Mesh& m, const std::function<bool(Eigen::Index)>& keep) {
  std::vector<int> remap(m.V.rows(), -1);
  std::vector<Eigen::Vector3i> faces;
  std::vector<Eigen::Vector3d> verts;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    if (!keep(f)) continue;
    Eigen::Vector3i t;
    for (int k = 0; k < 3; ++k) {
      int& r = remap[m.F(f, k)];
      if (r < 0) {
        r = static_cast<int>(verts.size());
        verts.push_back(m.V.row(m.F(f, k)).transpose());
      }
      t(k) = r;
    }
    faces.push_back(t);
  }
  Mesh out;
  out.V.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (std::size_t v = 0; v < verts.size(); ++v) out.V.row(static_cast<Eigen::Index>(v)) = verts[v].transpose();
  out.F.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) out.F.row(static_cast<Eigen::Index>(f)) = faces[f].transpose();
  return out;
}

OuterComponents outermost_components(const Mesh& m) {
  int ncomp = 0;
  const std::vector<int> comp = face_components(m, ncomp);
  // Split into per-component meshes in one pass.
  std::vector<Mesh> parts(ncomp);
  {
    std::vector<std::vector<Eigen::Index>> faces(ncomp);
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) faces[comp[f]].push_back(f);
    std::vector<int> remap(m.V.rows(), -1);
    for (int c = 0; c < ncomp; ++c) {
      std::vector<Eigen::Index> verts;
      for (Eigen::Index f : faces[c])
        for (int k = 0; k < 3; ++k)
          if (remap[m.F(f, k)] < 0) remap[m.F(f, k)] = static_cast<int>(verts.size()), verts.push_back(m.F(f, k));
      parts[c].V.resize(static_cast<Eigen::Index>(verts.size()), 3);
      for (std::size_t v = 0; v < verts.size(); ++v) parts[c].V.row(static_cast<Eigen::Index>(v)) = m.V.row(verts[v]);
      parts[c].F.resize(static_cast<Eigen::Index>(faces[c].size()), 3);
      for (std::size_t j = 0; j < faces[c].size(); ++j)
        for (int k = 0; k < 3; ++k) parts[c].F(static_cast<Eigen::Index>(j), k) = remap[m.F(faces[c][j], k)];
    }
  }
  std::vector<Eigen::Vector3d> lo(ncomp), hi(ncomp);
  for (int c = 0; c < ncomp; ++c) {
    lo[c] = parts[c].V.colwise().minCoeff().transpose();
    hi[c] = parts[c].V.colwise().maxCoeff().transpose();
  }
  // A component is kept when its first vertex lies outside every other component: that removes
  // the (inward-facing) boundaries of voids and whatever floats inside them.
  std::vector<char> keep(ncomp, 1);
  tbb::parallel_for(0, ncomp, [&](int c) {
    const Eigen::Vector3d p = parts[c].V.row(0).transpose();
    for (int d = 0; d < ncomp && keep[c]; ++d)
      if (d != c && (p.array() > lo[d].array()).all() && (p.array() < hi[d].array()).all() &&
          std::abs(winding_number(parts[d], p)) >= 0.5)
        keep[c] = 0;
  });
  std::size_t dropped = 0;
  for (int c = 0; c < ncomp; ++c) dropped += !keep[c];
  return {keep_faces(m, [&](Eigen::Index f) { return keep[comp[f]] != 0; }), dropped};
}

double auto_closing(int vertices) { return 0.3 / std::sqrt(std::max(1, vertices)); }

long auto_proxy_budget(int vertices) { return std::max<long>(10000, 40L * std::max(1, vertices)); }

namespace {
OffsetProxy offset_proxy_at(const Mesh& input, const ProxyOptions& o);
}

OffsetProxy offset_proxy(const Mesh& input, const ProxyOptions& o) {
  if (input.F.rows() == 0) throw InvalidInput("offset_proxy: input has no faces");
  if (!(o.offset > 0) || !(o.step > 0)) throw InvalidInput("offset_proxy: offset and step must be positive");
  if (o.max_vertices <= 0) return offset_proxy_at(input, o);
  // The probe at 2ε (an eighth of the grid points) predicts the count at ε as four times its own.
  ProxyOptions probe_options = o;
  probe_options.offset = 2 * o.offset;
  OffsetProxy probe = offset_proxy_at(input, probe_options);
  const double budget = static_cast<double>(o.max_vertices);
  const double at_probe = static_cast<double>(probe.surface.V.rows());
  OffsetProxy out;
  double scale = 1;
  if (4 * at_probe <= budget) {
    out = offset_proxy_at(input, o);
  } else {
    scale = 2 * std::sqrt(at_probe / budget);
    if (scale >= 1.9 && scale <= 2.1) {
      scale = 2;
      out = std::move(probe);
    } else {
      ProxyOptions coarse = o;
      coarse.offset = scale * o.offset;
      out = offset_proxy_at(input, coarse);
    }
  }
  out.stats.budget = o.max_vertices;
  out.stats.coarsened = scale;
  return out;
}

namespace {
OffsetProxy offset_proxy_at(const Mesh& input, const ProxyOptions& o) {
  // Only referenced vertices count for the bounds (stray vertices would blow up the grid).
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (Eigen::Index f = 0; f < input.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      lo = lo.cwiseMin(input.V.row(input.F(f, k)).transpose());
      hi = hi.cwiseMax(input.V.row(input.F(f, k)).transpose());
    }
  const double diag = (hi - lo).norm();
  const double eps = o.offset * diag, step = o.step * eps;
  const MeshIndex index(input);
  const double closing = std::max(0.0, o.closing) * diag;
  const auto field = [&](const Eigen::Vector3d& p) { return index.closest_point(p).distance - eps; };
  const Eigen::Vector3d glo = lo.array() - 2 * eps - 2 * step - closing,
                        ghi = hi.array() + 2 * eps + 2 * step + closing;
  Mesh level;
  std::size_t closing_points = 0;
  if (closing > 0) {
    GridSamples grid = sample_grid(field, glo, ghi, step);
    closing_points = close_grid(grid, 0.0, closing);
    level = mesh_grid(grid);
  } else {
    level = mesh_implicit(field, glo, ghi, step);
  }
  // Keep the components outside the input: the inner offset sheets have winding number ≈ 1.
  int ncomp = 0;
  const std::vector<int> comp = face_components(level, ncomp);
  std::vector<int> probe(ncomp, -1);
  for (Eigen::Index f = 0; f < level.F.rows(); ++f)
    if (probe[comp[f]] < 0) probe[comp[f]] = level.F(f, 0);
  std::vector<char> keep(ncomp, 0);
  std::size_t kept = 0;
  for (int c = 0; c < ncomp; ++c) {
    keep[c] = winding_number(input, level.V.row(probe[c]).transpose()) < 0.5;
    kept += keep[c];
  }
  OffsetProxy out;
  out.surface = keep_faces(level, [&](Eigen::Index f) { return keep[comp[f]] != 0; });
  ProxyStats& st = out.stats;
  st.offset = eps;
  st.step = step;
  const Eigen::Vector3d ext = ghi - glo;
  st.grid_points = static_cast<std::size_t>((ext.x() / step + 1) * (ext.y() / step + 1) * (ext.z() / step + 1));
  st.components_kept = kept;
  st.components_removed = static_cast<std::size_t>(ncomp) - kept;
  st.closing = closing;
  st.closing_points = closing_points;
  return out;
}
}  // namespace

}  // namespace sd

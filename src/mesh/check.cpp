#include <sd/core/error.h>
#include <sd/core/mesh/check.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <numeric>
#include <sstream>
#include <unordered_map>
#include <vector>

namespace sd {

namespace {
struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  }
  void unite(int a, int b) { parent[find(a)] = find(b); }
};

std::uint64_t edge_key(int a, int b) {
  const auto lo = static_cast<std::uint64_t>(std::min(a, b)), hi = static_cast<std::uint64_t>(std::max(a, b));
  return lo << 32 | hi;
}
}  // namespace

MeshReport check_mesh(const Mesh& m) {
  MeshReport r;
  r.vertices = static_cast<std::size_t>(m.V.rows());
  r.faces = static_cast<std::size_t>(m.F.rows());
  const int nv = static_cast<int>(m.V.rows());
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) < 0 || m.F(f, k) >= nv)
        throw InvalidInput("face " + std::to_string(f) + " references vertex " + std::to_string(m.F(f, k)) + " of " +
                           std::to_string(nv));
  std::vector<char> used(nv, 0);
  // Edge → faces using it, with the direction each face traverses it.
  struct EdgeUse {
    int count = 0, forward = 0;
  };
  std::unordered_map<std::uint64_t, EdgeUse> edges;
  edges.reserve(3 * r.faces);
  UnionFind comps(nv);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
    used[a] = used[b] = used[c] = 1;
    comps.unite(a, b);
    comps.unite(b, c);
    const Eigen::Vector3d pa = m.V.row(a), pb = m.V.row(b), pc = m.V.row(c);
    if (a == b || b == c || a == c || (pb - pa).cross(pc - pa).squaredNorm() == 0) ++r.degenerate_faces;
    r.signed_volume += pa.dot(pb.cross(pc)) / 6.0;
    const int tri[3] = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      const int u = tri[k], v = tri[(k + 1) % 3];
      EdgeUse& e = edges[edge_key(u, v)];
      ++e.count;
      e.forward += u < v;
    }
  }
  for (const auto& [key, e] : edges) {
    if (e.count == 1)
      ++r.boundary_edges;
    else if (e.count > 2)
      ++r.nonmanifold_edges;
    else if (e.forward != 1)
      ++r.misoriented_edges;
  }
  for (int v = 0; v < nv; ++v) {
    if (!used[v])
      ++r.unreferenced_vertices;
    else if (comps.find(v) == v)
      ++r.components;
  }
  // Non-manifold vertices: the faces around a vertex, joined through edges at that vertex,
  // must form a single fan.
  std::vector<std::vector<int>> vf(nv);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) vf[m.F(f, k)].push_back(static_cast<int>(f));
  for (int v = 0; v < nv; ++v) {
    const auto& fs = vf[v];
    if (fs.size() < 2) continue;
    UnionFind fan(fs.size());
    std::unordered_map<int, int> by_other;  // other vertex of an edge at v → first local face
    for (std::size_t i = 0; i < fs.size(); ++i)
      for (int k = 0; k < 3; ++k) {
        const int w = m.F(fs[i], k);
        if (w == v) continue;
        auto [it, added] = by_other.emplace(w, static_cast<int>(i));
        if (!added) fan.unite(static_cast<int>(i), it->second);
      }
    int roots = 0;
    for (std::size_t i = 0; i < fs.size(); ++i) roots += fan.find(static_cast<int>(i)) == static_cast<int>(i);
    if (roots > 1) ++r.nonmanifold_vertices;
  }
  return r;
}

std::string MeshReport::summary() const {
  std::ostringstream s;
  s << vertices << " vertices, " << faces << " faces, "
    << (closed() ? "closed" : "open (" + std::to_string(boundary_edges) + " boundary edges)") << ", "
    << (manifold() ? "manifold" : "non-manifold") << ", " << (oriented() ? "oriented" : "inconsistently oriented")
    << ", " << components << (components == 1 ? " component" : " components");
  if (degenerate_faces) s << ", " << degenerate_faces << " degenerate faces";
  if (unreferenced_vertices) s << ", " << unreferenced_vertices << " unreferenced vertices";
  s << ", volume " << signed_volume;
  return s.str();
}

Eigen::MatrixX3d face_normals(const Mesh& m) {
  Eigen::MatrixX3d n(m.F.rows(), 3);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::Vector3d a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
    Eigen::Vector3d x = (b - a).cross(c - a);
    const double len = x.norm();
    n.row(f) = (len > 0 ? Eigen::Vector3d(x / len) : Eigen::Vector3d::Zero()).transpose();
  }
  return n;
}

Eigen::VectorXd face_areas(const Mesh& m) {
  Eigen::VectorXd a(m.F.rows());
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    a(f) = 0.5 * (m.V.row(m.F(f, 1)) - m.V.row(m.F(f, 0))).cross(m.V.row(m.F(f, 2)) - m.V.row(m.F(f, 0))).norm();
  return a;
}

Eigen::MatrixX3d vertex_normals(const Mesh& m) {
  Eigen::MatrixX3d n = Eigen::MatrixX3d::Zero(m.V.rows(), 3);
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Eigen::RowVector3d x =
        (m.V.row(m.F(f, 1)) - m.V.row(m.F(f, 0))).cross(m.V.row(m.F(f, 2)) - m.V.row(m.F(f, 0)));
    for (int k = 0; k < 3; ++k) n.row(m.F(f, k)) += x;  // |x| = 2·area: area weighting
  }
  for (Eigen::Index v = 0; v < n.rows(); ++v) {
    const double len = n.row(v).norm();
    if (len > 0) n.row(v) /= len;
  }
  return n;
}

void bounding_box(const Mesh& m, Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  if (m.V.rows() == 0) throw InvalidInput("bounding_box: mesh has no vertices");
  lo = m.V.colwise().minCoeff().transpose();
  hi = m.V.colwise().maxCoeff().transpose();
}

int vertex_components(const Mesh& m, std::vector<int>& component) {
  const int nv = static_cast<int>(m.V.rows());
  UnionFind u(static_cast<std::size_t>(nv));
  for (Eigen::Index f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = m.F(f, k);
      if (a < 0 || a >= nv) throw InvalidInput("face " + std::to_string(f) + " references a missing vertex");
      if (k) u.unite(a, m.F(f, 0));
    }
  component.assign(static_cast<std::size_t>(nv), -1);
  std::vector<int> id(static_cast<std::size_t>(nv), -1);
  int count = 0;
  for (int v = 0; v < nv; ++v) {
    const int r = u.find(v);
    if (id[static_cast<std::size_t>(r)] < 0) id[static_cast<std::size_t>(r)] = count++;
    component[static_cast<std::size_t>(v)] = id[static_cast<std::size_t>(r)];
  }
  return count;
}

}  // namespace sd

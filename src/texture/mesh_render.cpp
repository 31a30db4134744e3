#include <sd/core/error.h>
#include <sd/core/mesh/check.h>
#include <sd/core/texture/mesh_render.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace sd {

std::vector<MeshView> orbit_mesh_views(const Mesh& mesh, int count, int width, int height,
                                       const Eigen::Vector3d& up_in) {
  if (count < 1 || width < 1 || height < 1) throw InvalidInput("orbit_mesh_views: the count and size must be positive");
  Eigen::Vector3d lo, hi;
  bounding_box(mesh, lo, hi);
  const Eigen::Vector3d c = 0.5 * (lo + hi), up = up_in.normalized();
  const double r = std::max(1e-9, 0.5 * (hi - lo).norm());
  MeshView base;
  const double half = std::min(base.fov_y_degrees, base.fov_y_degrees * width / double(height)) * M_PI / 360;
  const double dist = 1.08 * r / std::sin(half);
  // A horizontal frame: the first view from +z projected off the up axis (or +x when up is z).
  Eigen::Vector3d f0 = Eigen::Vector3d::UnitZ() - up * up.z();
  if (f0.norm() < 1e-6) f0 = Eigen::Vector3d::UnitX() - up * up.x();
  f0.normalize();
  const Eigen::Vector3d s0 = up.cross(f0);
  std::vector<MeshView> views;
  const double el = 20 * M_PI / 180;
  for (int i = 0; i < count; ++i) {
    const double az = 2 * M_PI * i / count;
    const Eigen::Vector3d dir = std::cos(el) * (std::cos(az) * f0 + std::sin(az) * s0) + std::sin(el) * up;
    MeshView v;
    v.eye = c + dist * dir;
    v.target = c;
    v.up = up;
    v.width = width;
    v.height = height;
    views.push_back(v);
  }
  return views;
}

Eigen::Vector3d sample_texture(const Image& t, double u, double v) {
  if (t.empty() || t.channels < 3) return Eigen::Vector3d::Constant(0.7);
  const double x = (u - std::floor(u)) * t.width - 0.5, y = (1 - (v - std::floor(v))) * t.height - 0.5;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  auto px = [&](int xi, int yi) {
    xi = ((xi % t.width) + t.width) % t.width;
    yi = std::clamp(yi, 0, t.height - 1);
    return Eigen::Vector3d(t.at(xi, yi, 0), t.at(xi, yi, 1), t.at(xi, yi, 2));
  };
  return (1 - fy) * ((1 - fx) * px(x0, y0) + fx * px(x0 + 1, y0)) +
         fy * ((1 - fx) * px(x0, y0 + 1) + fx * px(x0 + 1, y0 + 1));
}

Image render_mesh(const TexturedMesh& tm, const MeshView& view, const MeshShading& shading) {
  const Mesh& m = tm.mesh;
  const int W = view.width, H = view.height;
  if (W < 1 || H < 1) throw InvalidInput("render_mesh: the image size must be positive");
  Image img(W, H, 3);
  for (int p = 0; p < W * H; ++p)
    for (int c = 0; c < 3; ++c) img.data[3 * static_cast<std::size_t>(p) + c] = shading.background[c];
  // Camera frame: forward f, right s, up u.
  const Eigen::Vector3d f = (view.target - view.eye).normalized(), s = f.cross(view.up).normalized(), u = s.cross(f);
  const double focal = 0.5 * H / std::tan(view.fov_y_degrees * M_PI / 360);
  const double near = 1e-4 * (view.target - view.eye).norm();
  Eigen::MatrixX3d cam(m.V.rows(), 3);  // (pixel x, pixel y, depth)
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
    const Eigen::Vector3d d = m.V.row(i).transpose() - view.eye;
    const double z = d.dot(f);
    cam.row(i) << 0.5 * W + focal * d.dot(s) / z, 0.5 * H - focal * d.dot(u) / z, z;
  }
  const bool have_colours = shading.vertex_colours.rows() == m.V.rows();
  const bool textured = shading.texture && !shading.texture->empty() && tm.fuv.rows() == m.F.rows();
  std::vector<float> depth(static_cast<std::size_t>(W) * H, std::numeric_limits<float>::infinity());
  for (Eigen::Index fi = 0; fi < m.F.rows(); ++fi) {
    const int a = m.F(fi, 0), b = m.F(fi, 1), c = m.F(fi, 2);
    if (cam(a, 2) < near || cam(b, 2) < near || cam(c, 2) < near) continue;  // no clipping: such faces are dropped
    const Eigen::Vector3d pa = m.V.row(a), pb = m.V.row(b), pc = m.V.row(c);
    if (view.clip_normal.squaredNorm() > 0 && view.clip_normal.dot(pa + pb + pc) / 3 > view.clip_offset) continue;
    Eigen::Vector3d n = (pb - pa).cross(pc - pa);
    if (!(n.norm() > 0)) continue;
    n.normalize();
    const double shade = 0.3 + 0.7 * std::abs(n.dot(f));
    const double x0 = cam(a, 0), y0 = cam(a, 1), x1 = cam(b, 0), y1 = cam(b, 1), x2 = cam(c, 0), y2 = cam(c, 1);
    const double area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
    if (std::abs(area) < 1e-12) continue;
    const int xmin = std::max(0, static_cast<int>(std::floor(std::min({x0, x1, x2})))),
              xmax = std::min(W - 1, static_cast<int>(std::ceil(std::max({x0, x1, x2})))),
              ymin = std::max(0, static_cast<int>(std::floor(std::min({y0, y1, y2})))),
              ymax = std::min(H - 1, static_cast<int>(std::ceil(std::max({y0, y1, y2}))));
    const bool tex = textured && tm.face_textured(fi);
    for (int y = ymin; y <= ymax; ++y)
      for (int x = xmin; x <= xmax; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        double w0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) / area;
        double w1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) / area;
        double w2 = 1 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        // Perspective-correct weights.
        const double i0 = w0 / cam(a, 2), i1 = w1 / cam(b, 2), i2 = w2 / cam(c, 2), is = i0 + i1 + i2;
        const float z = static_cast<float>(1 / is);
        float& zb = depth[static_cast<std::size_t>(y) * W + x];
        if (z >= zb) continue;
        zb = z;
        w0 = i0 / is, w1 = i1 / is, w2 = i2 / is;
        Eigen::Vector3d col;
        if (tex) {
          const Eigen::Vector2d t = w0 * tm.uv.row(tm.fuv(fi, 0)).transpose() +
                                    w1 * tm.uv.row(tm.fuv(fi, 1)).transpose() +
                                    w2 * tm.uv.row(tm.fuv(fi, 2)).transpose();
          col = sample_texture(*shading.texture, t.x(), t.y());
        } else if (have_colours) {
          col = w0 * shading.vertex_colours.row(a).transpose() + w1 * shading.vertex_colours.row(b).transpose() +
                w2 * shading.vertex_colours.row(c).transpose();
        } else {
          col = Eigen::Vector3d::Constant(0.75);
        }
        for (int k = 0; k < 3; ++k) img.at(x, y, k) = static_cast<float>(std::clamp(col(k) * shade, 0.0, 1.0));
      }
  }
  return img;
}

}  // namespace sd

#include <sd/core/error.h>
#include <sd/core/texture/character.h>

#include <Eigen/Geometry>
#include <cmath>

namespace sd {

namespace {

// A latitude–longitude sphere: `rings` bands, 2·rings steps around; faces whose centre direction
// is within `holes[k].second` degrees of `holes[k].first` left out. UVs per corner when `uv`.
struct Sphere {
  std::vector<double> xyz;
  std::vector<int> tris;
  std::vector<double> uv;
  std::vector<int> corners;
};

Sphere lat_long(double radius, int rings, const std::vector<std::pair<Eigen::Vector3d, double>>& holes) {
  Sphere s;
  const int steps = 2 * rings;
  auto dir = [&](int i, int j) {
    const double th = M_PI * i / rings, ph = 2 * M_PI * j / steps;
    return Eigen::Vector3d(std::sin(th) * std::sin(ph), std::cos(th), std::sin(th) * std::cos(ph));
  };
  // Vertices: the north pole, rings 1..rings−1, the south pole.
  auto vid = [&](int i, int j) {
    return i == 0 ? 0 : i == rings ? 1 + (rings - 1) * steps : 1 + (i - 1) * steps + (j % steps);
  };
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j < ((i == 0 || i == rings) ? 1 : steps); ++j) {
      const Eigen::Vector3d p = radius * dir(i, j);
      s.xyz.insert(s.xyz.end(), {p.x(), p.y(), p.z()});
    }
  // UVs on the (rings + 1) × (steps + 1) grid: the seam column doubled.
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j <= steps; ++j) s.uv.insert(s.uv.end(), {double(j) / steps, 1.0 - double(i) / rings});
  auto tid = [&](int i, int j) { return i * (steps + 1) + j; };
  auto add = [&](int i0, int j0, int i1, int j1, int i2, int j2) {
    const Eigen::Vector3d c = (dir(i0, j0) + dir(i1, j1) + dir(i2, j2)).normalized();
    for (const auto& [h, deg] : holes)
      if (std::acos(std::clamp(c.dot(h), -1.0, 1.0)) < deg * M_PI / 180) return;
    s.tris.insert(s.tris.end(), {vid(i0, j0), vid(i1, j1), vid(i2, j2)});
    s.corners.insert(s.corners.end(), {tid(i0, j0), tid(i1, j1), tid(i2, j2)});
  };
  // Outward (counter-clockwise seen from outside): colatitude grows downwards, longitude eastwards.
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < steps; ++j) {
      if (i > 0) add(i, j, i + 1, j, i, j + 1);
      if (i + 1 < rings) add(i, j + 1, i + 1, j, i + 1, j + 1);
    }
  return s;
}

// A closed slab between radii r0 < r1 over the angular square [a0, a1] × [b0, b1] of the frame
// (m forward, s right, u up): d(α, β) = cos β (cos α m + sin α s) + sin β u.
void slab(std::vector<double>& xyz, std::vector<int>& tris, const Eigen::Vector3d& m, const Eigen::Vector3d& s,
          const Eigen::Vector3d& u, double r0, double r1, double a0, double a1, double b0, double b1, int n,
          bool open_outside = false) {
  const int base = static_cast<int>(xyz.size() / 3);
  auto d = [&](double a, double b) {
    return (std::cos(b) * (std::cos(a) * m + std::sin(a) * s) + std::sin(b) * u).eval();
  };
  // Two grids (inner, outer) of (n+1)²; walls join their borders.
  for (int layer = 0; layer < 2; ++layer)
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j) {
        const Eigen::Vector3d p = (layer ? r1 : r0) * d(a0 + (a1 - a0) * j / n, b0 + (b1 - b0) * i / n);
        xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
      }
  auto id = [&](int layer, int i, int j) { return base + layer * (n + 1) * (n + 1) + i * (n + 1) + j; };
  // Faces are listed counter-clockwise for a right-handed (s, u, m); flipped otherwise.
  const bool flip = m.dot(s.cross(u)) < 0;
  auto tri = [&](int a, int b, int c) {
    if (flip) std::swap(b, c);
    tris.insert(tris.end(), {a, b, c});
  };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      // Outer grid seen from outside (along m): j to the right (s), i up (u).
      if (!open_outside) {
        tri(id(1, i, j), id(1, i, j + 1), id(1, i + 1, j + 1));
        tri(id(1, i, j), id(1, i + 1, j + 1), id(1, i + 1, j));
      }
      tri(id(0, i, j), id(0, i + 1, j + 1), id(0, i, j + 1));
      tri(id(0, i, j), id(0, i + 1, j), id(0, i + 1, j + 1));
    }
  for (int k = 0; k < n; ++k) {
    // Bottom (i = 0), top (i = n), left (j = 0), right (j = n) walls.
    tri(id(0, 0, k), id(0, 0, k + 1), id(1, 0, k + 1));
    tri(id(0, 0, k), id(1, 0, k + 1), id(1, 0, k));
    tri(id(0, n, k), id(1, n, k + 1), id(0, n, k + 1));
    tri(id(0, n, k), id(1, n, k), id(1, n, k + 1));
    tri(id(0, k, 0), id(1, k + 1, 0), id(0, k + 1, 0));
    tri(id(0, k, 0), id(1, k, 0), id(1, k + 1, 0));
    tri(id(0, k, n), id(0, k + 1, n), id(1, k + 1, n));
    tri(id(0, k, n), id(1, k + 1, n), id(1, k, n));
  }
}

}  // namespace

const char* character_part_name(CharacterPart p) {
  switch (p) {
    case CharacterPart::Head:
      return "head";
    case CharacterPart::Skull:
      return "skull";
    case CharacterPart::Eye:
      return "eye";
    case CharacterPart::Teeth:
      return "teeth";
    case CharacterPart::Tongue:
      return "tongue";
    case CharacterPart::Accessory:
      return "accessory";
    case CharacterPart::MouthBag:
      return "mouth_bag";
  }
  return "?";
}

NczCharacter make_ncz_character(const NczCharacterOptions& o) {
  if (o.cage_rings < 6 || o.head_rings < 6)
    throw InvalidInput("the character needs at least 6 rings on the cage and the head");
  if (o.part_steps < 2) throw InvalidInput("the character's parts need at least 2 steps");
  NczCharacter c;
  const double down = 17 * M_PI / 180;
  c.mouth = Eigen::Vector3d(0, -std::sin(down), std::cos(down));
  c.back_hole = Eigen::Vector3d(0, 0.5, -1).normalized();
  c.accessory = Eigen::Vector3d(1, -0.15, 0.1).normalized();
  const Eigen::Vector3d mouth_right =
      Eigen::Vector3d::UnitY().cross(c.mouth).normalized() * -1;  // +x seen from the front
  const Eigen::Vector3d mouth_up = c.mouth.cross(mouth_right).normalized() * -1;

  // The cage.
  const Sphere cage =
      lat_long(1.0, o.cage_rings, {{c.mouth, c.mouth_cage_degrees}, {c.back_hole, c.back_hole_degrees}});
  c.cage.mesh = mesh_from_lists(cage.xyz, cage.tris);
  c.cage.uv.resize(static_cast<Eigen::Index>(cage.uv.size() / 2), 2);
  for (Eigen::Index i = 0; i < c.cage.uv.rows(); ++i) c.cage.uv.row(i) << cage.uv[2 * i], cage.uv[2 * i + 1];
  c.cage.fuv.resize(c.cage.mesh.F.rows(), 3);
  for (Eigen::Index f = 0; f < c.cage.fuv.rows(); ++f)
    c.cage.fuv.row(f) << cage.corners[3 * f], cage.corners[3 * f + 1], cage.corners[3 * f + 2];

  // The target, part by part.
  std::vector<double> xyz;
  std::vector<int> tris;
  std::vector<CharacterPart> vpart;
  std::vector<int> fpart;
  // Marks the vertices and faces added since the last call as part p.
  auto close_part = [&](CharacterPart p) {
    vpart.resize(xyz.size() / 3, p);
    fpart.resize(tris.size() / 3, static_cast<int>(p));
  };
  auto append_sphere = [&](const Sphere& s, const Eigen::Vector3d& centre, CharacterPart p) {
    // Only the vertices a face uses (a hole leaves some unused).
    std::vector<int> id(s.xyz.size() / 3, -1);
    for (const int t : s.tris) id[static_cast<std::size_t>(t)] = 0;
    for (std::size_t v = 0; v < id.size(); ++v) {
      if (id[v] < 0) continue;
      id[v] = static_cast<int>(xyz.size() / 3);
      xyz.insert(xyz.end(), {s.xyz[3 * v] + centre.x(), s.xyz[3 * v + 1] + centre.y(), s.xyz[3 * v + 2] + centre.z()});
    }
    for (const int t : s.tris) tris.push_back(id[static_cast<std::size_t>(t)]);
    close_part(p);
  };
  append_sphere(lat_long(0.96, o.head_rings, {{c.mouth, c.mouth_head_degrees}}), Eigen::Vector3d::Zero(),
                CharacterPart::Head);
  append_sphere(lat_long(0.55, std::max(6, o.head_rings / 4), {}), Eigen::Vector3d::Zero(), CharacterPart::Skull);
  for (const double side : {-1.0, 1.0}) {
    const Eigen::Vector3d centre = 0.8 * Eigen::Vector3d(0.38 * side, 0.28, 1).normalized();
    append_sphere(lat_long(0.11, std::max(6, o.head_rings / 5), {}), centre, CharacterPart::Eye);
  }
  const double deg = M_PI / 180;
  const int n = o.part_steps;
  slab(xyz, tris, c.mouth, mouth_right, mouth_up, 0.86, 0.92, -19 * deg, 19 * deg, -3 * deg, 3 * deg, n);
  close_part(CharacterPart::Teeth);
  slab(xyz, tris, c.mouth, mouth_right, mouth_up, 0.79, 0.83, -10 * deg, 10 * deg, -9 * deg, -3.5 * deg, n);
  close_part(CharacterPart::Tongue);
  // The mouth bag: an open cup behind the opening, its rim just under the head's surface.
  slab(xyz, tris, c.mouth, mouth_right, mouth_up, 0.75, 0.955, -22 * deg, 22 * deg, -22 * deg, 22 * deg, 2 * n, true);
  close_part(CharacterPart::MouthBag);
  const Eigen::Vector3d acc_up = (Eigen::Vector3d::UnitY() - c.accessory * c.accessory.y()).normalized();
  const Eigen::Vector3d acc_right = acc_up.cross(c.accessory).normalized() * -1;
  slab(xyz, tris, c.accessory, acc_right, acc_up, 0.965, 0.985, -c.accessory_degrees * deg, c.accessory_degrees * deg,
       -c.accessory_degrees * deg, c.accessory_degrees * deg, n);
  close_part(CharacterPart::Accessory);
  // Only the vertices a face uses (the mouth bag's open side leaves some unused).
  std::vector<int> id(xyz.size() / 3, -1);
  for (const int t : tris) id[static_cast<std::size_t>(t)] = 0;
  std::vector<double> kept;
  for (std::size_t v = 0; v < id.size(); ++v) {
    if (id[v] < 0) continue;
    id[v] = static_cast<int>(kept.size() / 3);
    kept.insert(kept.end(), {xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2]});
    c.vertex_part.push_back(vpart[v]);
  }
  for (int& t : tris) t = id[static_cast<std::size_t>(t)];
  c.target = mesh_from_lists(kept, tris);
  c.face_part = std::move(fpart);
  return c;
}

Image character_texture(int size) {
  if (size < 16) throw InvalidInput("the character texture needs at least 16 pixels across");
  const int w = size, h = size / 2;
  Image img(w, h, 3);
  const int cells = 16;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int cx = x * cells / w, cy = y * (cells / 2) / h;
      // A hue per cell (columns), a brightness per row, a dark grid line.
      const double hue = std::fmod(cx * 0.381966 + cy * 0.13, 1.0) * 6;
      const int sector = static_cast<int>(hue);
      const double f = hue - sector, v = 0.55 + 0.4 * ((cy % 2) ? 0.6 : 1.0), sat = 0.65;
      const double p = v * (1 - sat), q = v * (1 - sat * f), t = v * (1 - sat * (1 - f));
      double rgb[3];
      switch (sector % 6) {
        case 0:
          rgb[0] = v, rgb[1] = t, rgb[2] = p;
          break;
        case 1:
          rgb[0] = q, rgb[1] = v, rgb[2] = p;
          break;
        case 2:
          rgb[0] = p, rgb[1] = v, rgb[2] = t;
          break;
        case 3:
          rgb[0] = p, rgb[1] = q, rgb[2] = v;
          break;
        case 4:
          rgb[0] = t, rgb[1] = p, rgb[2] = v;
          break;
        default:
          rgb[0] = v, rgb[1] = p, rgb[2] = q;
          break;
      }
      const bool line = (x * cells) % w < cells * 2 || (y * (cells / 2)) % h < cells;
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = static_cast<float>(line ? 0.25 * rgb[k] : rgb[k]);
    }
  return img;
}

}  // namespace sd

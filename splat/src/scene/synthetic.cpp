#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/splat/synthetic.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace sd {
namespace {

// Appends one Gaussian: centre, standard deviations, rotation, opacity, base colour.
struct Writer {
  Gaussians& g;
  Eigen::Index n = 0;
  void add(const Eigen::Vector3d& mu, const Eigen::Vector3d& sigma, const Eigen::Quaterniond& q, double opacity,
           const Eigen::Vector3d& rgb) {
    g.means.row(n) = mu.cast<float>().transpose();
    for (int k = 0; k < 3; ++k) g.log_scales(n, k) = static_cast<float>(std::log(sigma(k)));
    g.rotations.row(n) << static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
        static_cast<float>(q.z());
    g.opacity_logits(n) = logit(static_cast<float>(std::clamp(opacity, 0.005, 0.995)));
    for (int c = 0; c < 3; ++c) g.sh(n, c) = static_cast<float>((std::clamp(rgb(c), 0.0, 1.0) - 0.5) / kShC0);
    ++n;
  }
};

Eigen::Quaterniond about_z(double angle) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()));
}

Eigen::Quaterniond random_rotation(Rng& r) {
  Eigen::Quaterniond q(r.normal(), r.normal(), r.normal(), r.normal());
  return q.normalized();
}

// Ground height: gentle bumps around z = 0.4.
double ground_z(double x, double y) {
  return 0.4 + 0.06 * std::sin(1.7 * x) * std::cos(1.3 * y) + 0.03 * std::sin(4.1 * x + 2.3 * y);
}

}  // namespace

Gaussians flat_capture(const FlatCaptureOptions& o, FlatCaptureParts* parts) {
  if (!(o.size > 0) || !(o.max_height > 0) || o.ground < 1 || o.blades < 0 || o.flowers < 0 || o.fringe < 0 ||
      o.floaters < 0 || o.flowers > o.blades)
    throw InvalidInput(
        "flat_capture: size and max_height must be positive, counts >= 0, flowers <= blades, ground >= 1");
  constexpr int kBlade = 24, kFlower = 30;
  const Eigen::Index total = o.ground + static_cast<Eigen::Index>(o.blades) * kBlade +
                             static_cast<Eigen::Index>(o.flowers) * kFlower + o.fringe + o.floaters;
  Gaussians g;
  g.resize(total, 0);
  Writer w{g};
  Rng r(o.seed);
  const double s = o.size;
  auto lognormal = [&](double median, double sd) { return median * std::exp(sd * r.normal()); };
  // Ground: flat discs (thin along z), soil and moss colours.
  for (int i = 0; i < o.ground; ++i) {
    const double x = r.uniform(0, s), y = r.uniform(0, s);
    const double d = lognormal(0.035, 0.45);
    const Eigen::Vector3d rgb(0.35 + 0.1 * r.normal(), 0.3 + 0.15 * r.uniform(), 0.18 + 0.05 * r.normal());
    w.add({x, y, ground_z(x, y) + 0.01 * r.normal()}, {d * lognormal(1, 0.2), d * lognormal(1, 0.2), 0.15 * d},
          about_z(r.uniform(0, 2 * M_PI)), r.uniform(0.05, 1.0), rgb);
  }
  // Blades: heights mostly short, a few tall (h = H·u³); bent along a random direction.
  std::vector<Eigen::Vector3d> tips;
  std::vector<double> heights;
  for (int b = 0; b < o.blades; ++b) {
    const double x0 = r.uniform(0.1 * s, 0.9 * s), y0 = r.uniform(0.1 * s, 0.9 * s);
    const double u = r.uniform(0.2, 1.0);
    const double h = o.max_height * u * u * u;
    const double lean = r.uniform(0.05, 0.35), dir = r.uniform(0, 2 * M_PI);
    const Eigen::Vector3d base(x0, y0, ground_z(x0, y0));
    const Eigen::Vector3d bend(std::cos(dir), std::sin(dir), 0);
    Eigen::Vector3d prev = base;
    for (int k = 1; k <= kBlade; ++k) {
      const double t = static_cast<double>(k) / kBlade;
      const Eigen::Vector3d p = base + Eigen::Vector3d(0, 0, h * t) + bend * (lean * h * t * t);
      const Eigen::Vector3d axis = (p - prev).normalized();
      const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis);
      const double len = 0.5 * (p - prev).norm() + 0.004;
      const double width = lognormal(0.008, 0.3) * (1.2 - t);
      w.add(0.5 * (p + prev), {width, 0.4 * width, len}, q, r.uniform(0.2, 1.0),
            {0.2 + 0.1 * r.uniform(), 0.55 + 0.2 * t, 0.15});
      prev = p;
    }
    tips.push_back(prev);
    heights.push_back(h);
  }
  // Flowers on the tallest blades.
  std::vector<int> order(tips.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return heights[a] > heights[b]; });
  for (int f = 0; f < o.flowers; ++f) {
    const Eigen::Vector3d c = tips[static_cast<std::size_t>(order[static_cast<std::size_t>(f)])];
    const Eigen::Vector3d petal =
        r.uniform() < 0.5 ? Eigen::Vector3d(0.9, 0.85, 0.2) : Eigen::Vector3d(0.85, 0.3, 0.55);
    const double radius = r.uniform(0.06, 0.14);
    for (int k = 0; k < kFlower; ++k) {
      const Eigen::Vector3d d = Eigen::Vector3d(r.normal(), r.normal(), 0.5 * r.normal()).normalized();
      w.add(c + radius * r.uniform(0.3, 1.0) * d, Eigen::Vector3d::Constant(lognormal(0.018, 0.35)), random_rotation(r),
            r.uniform(0.3, 1.0), petal + 0.05 * Eigen::Vector3d(r.normal(), r.normal(), r.normal()));
    }
  }
  // Fringe: large soft Gaussians along the border, inside and beyond it (log-normal tail of sizes).
  for (int i = 0; i < o.fringe; ++i) {
    const int side = static_cast<int>(r.uniform() * 4);
    const double along = r.uniform(-0.2 * s, 1.2 * s), across = -0.25 * s * std::abs(r.normal()) + 0.05 * s;
    double x = 0, y = 0;
    switch (side) {
      case 0:
        x = along, y = across;
        break;
      case 1:
        x = along, y = s - across;
        break;
      case 2:
        x = across, y = along;
        break;
      default:
        x = s - across, y = along;
        break;
    }
    const double d = lognormal(0.12 * s, 0.55);
    w.add({x, y, 0.4 + 0.3 * s * r.uniform() * r.uniform()}, {d, d * lognormal(0.7, 0.3), 0.5 * d}, random_rotation(r),
          0.25 * r.uniform() * r.uniform() + 0.01,
          {0.5 + 0.1 * r.normal(), 0.55 + 0.1 * r.normal(), 0.5 + 0.1 * r.normal()});
  }
  // Floaters: sparse, anywhere over the tile up to twice the blade height.
  for (int i = 0; i < o.floaters; ++i) {
    const Eigen::Vector3d p(r.uniform(-0.1 * s, 1.1 * s), r.uniform(-0.1 * s, 1.1 * s),
                            r.uniform(0.6, 2 * o.max_height + 0.4));
    w.add(p, Eigen::Vector3d::Constant(lognormal(0.04, 0.5)), random_rotation(r), r.uniform(0.05, 1.0),
          Eigen::Vector3d::Constant(r.uniform(0.3, 0.8)));
  }
  if (parts) {
    parts->ground_end = o.ground;
    parts->blades_end = parts->ground_end + static_cast<Eigen::Index>(o.blades) * kBlade;
    parts->flowers_end = parts->blades_end + static_cast<Eigen::Index>(o.flowers) * kFlower;
    parts->fringe_end = parts->flowers_end + o.fringe;
    parts->floaters_end = parts->fringe_end + o.floaters;
  }
  return g;
}

}  // namespace sd

#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/polygon/polygon.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>
#include <unordered_map>

namespace sd {

double signed_area(const Polygon2& p) {
  double a = 0;
  const Eigen::Index n = p.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index j = (i + 1) % n;
    a += p.V(i, 0) * p.V(j, 1) - p.V(j, 0) * p.V(i, 1);
  }
  return 0.5 * a;
}

namespace {

Polygon2 finish(const std::filesystem::path& path, std::vector<Eigen::Vector2d> pts) {
  // A closing vertex repeated at the end is common in hand-written lists.
  if (pts.size() > 1 && pts.front() == pts.back()) pts.pop_back();
  if (pts.size() < 3)
    throw InvalidInput(path.string() + ": a polygon needs at least 3 vertices, found " + std::to_string(pts.size()));
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (pts[i] == pts[(i + 1) % pts.size()])
      throw InvalidInput(path.string() + ": vertex " + std::to_string(i + 1) + " repeats the next one");
  Polygon2 p;
  p.V.resize(static_cast<Eigen::Index>(pts.size()), 2);
  for (std::size_t i = 0; i < pts.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  // The shoelace sum's rounding error is below n·ε times the sum of its terms' magnitudes: an area
  // within that bound has no reliable sign (zero, or coordinates so far apart in magnitude that
  // the terms cancel; found by fuzzing with a vertex at 1.8e70), and the loop cannot be oriented.
  double a = 0, magnitude = 0;
  const Eigen::Index n = p.size();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index j = (i + 1) % n;
    const double u = p.V(i, 0) * p.V(j, 1), v = p.V(j, 0) * p.V(i, 1);
    a += u - v, magnitude += std::abs(u) + std::abs(v);
  }
  if (!(std::abs(a) > 4.0 * static_cast<double>(n) * std::numeric_limits<double>::epsilon() * magnitude) ||
      !std::isfinite(magnitude))
    throw InvalidInput(path.string() +
                       ": the polygon has zero area (or coordinates too far apart in magnitude to orient it)");
  if (a < 0) p.V = p.V.colwise().reverse().eval();
  return p;
}

bool parse_numbers(const std::string& s, double* out, int count) {
  const char* c = s.c_str();
  for (int k = 0; k < count; ++k) {
    char* end = nullptr;
    out[k] = std::strtod(c, &end);
    if (end == c || !std::isfinite(out[k])) return false;
    c = end;
    while (*c == ' ' || *c == '\t' || *c == ',' || *c == ';') ++c;
  }
  return true;
}

}  // namespace

PlanarInput planar_input_kind(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff" || ext == ".bmp" ||
      ext == ".exr")
    return PlanarInput::Mask;
  if (ext == ".txt" || ext == ".xy" || ext == ".csv" || ext == ".dat") return PlanarInput::Polygon;
  if (ext != ".obj") return PlanarInput::None;
  // An OBJ is a polygon when it has line elements and no faces.
  const std::string text = read_text_file(path);
  bool lines = false, faces = false;
  std::size_t at = 0;
  while (at < text.size()) {
    std::size_t end = text.find('\n', at);
    if (end == std::string::npos) end = text.size();
    const std::size_t b = text.find_first_not_of(" \t", at);
    if (b < end && b + 1 < end && (text[b + 1] == ' ' || text[b + 1] == '\t')) {
      lines |= text[b] == 'l';
      faces |= text[b] == 'f';
    }
    at = end + 1;
  }
  return lines && !faces ? PlanarInput::Polygon : PlanarInput::None;
}

Polygon2 read_polygon(const std::filesystem::path& path) {
  const std::string text = read_text_file(path);
  std::istringstream in(text);
  std::string line;
  std::vector<Eigen::Vector2d> verts;
  std::vector<long> loop;
  const bool obj = lower_extension(path) == ".obj";
  std::size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    const std::string where = path.string() + ":" + std::to_string(lineno) + ": ";
    if (obj) {
      std::istringstream ls(line.substr(first));
      std::string tag;
      ls >> tag;
      if (tag == "v") {
        double xy[2];
        std::string rest;
        std::getline(ls, rest);
        if (!parse_numbers(rest, xy, 2)) throw InvalidInput(where + "vertex needs two finite coordinates");
        verts.emplace_back(xy[0], xy[1]);
      } else if (tag == "l") {
        if (!loop.empty()) throw InvalidInput(where + "more than one 'l' element (one closed polygon expected)");
        std::string tok;
        while (ls >> tok) {
          char* end = nullptr;
          const long idx = std::strtol(tok.c_str(), &end, 10);
          if (end == tok.c_str()) throw InvalidInput(where + "bad index '" + tok + "'");
          const long n = static_cast<long>(verts.size());
          const long r = idx < 0 ? n + idx : idx - 1;
          if (r < 0 || r >= n) throw InvalidInput(where + "index " + tok + " out of range");
          loop.push_back(r);
        }
      } else if (tag == "f") {
        throw InvalidInput(where + "faces found: this is a mesh, not a polygon (use 'l')");
      }
      // o, g, s, vn, vt and the rest carry nothing for a polygon.
    } else {
      double xy[2];
      if (!parse_numbers(line.substr(first), xy, 2)) throw InvalidInput(where + "expected 'x y'");
      verts.emplace_back(xy[0], xy[1]);
    }
  }
  if (!loop.empty()) {
    std::vector<Eigen::Vector2d> ordered;
    for (long r : loop) ordered.push_back(verts[static_cast<std::size_t>(r)]);
    return finish(path, std::move(ordered));
  }
  return finish(path, std::move(verts));
}

void write_polygon(const std::filesystem::path& path, const Polygon2& p) {
  std::string out;
  char buf[96];
  const bool obj = lower_extension(path) == ".obj";
  if (obj) out += "# polygon: " + std::to_string(p.size()) + " vertices, counter-clockwise\n";
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    std::snprintf(buf, sizeof buf, obj ? "v %.17g %.17g 0\n" : "%.17g %.17g\n", p.V(i, 0), p.V(i, 1));
    out += buf;
  }
  if (obj) {
    out += "l";
    for (Eigen::Index i = 0; i <= p.size(); ++i) {
      out += ' ';
      out += std::to_string(i % p.size() + 1);
    }
    out += "\n";
  }
  write_file_atomic(path, out);
}

MaskOutline polygon_from_mask(const std::filesystem::path& path) {
  const Image img = read_image(path);
  const int W = img.width, H = img.height;
  auto lum = [&](int x, int y) {
    if (img.channels >= 3) return 0.2126f * img.at(x, y, 0) + 0.7152f * img.at(x, y, 1) + 0.0722f * img.at(x, y, 2);
    return img.at(x, y, 0);
  };
  // The border's majority decides which side is background.
  std::size_t bright = 0, border = 0;
  for (int x = 0; x < W; ++x) bright += (lum(x, 0) > 0.5f) + (lum(x, H - 1) > 0.5f), border += 2;
  for (int y = 0; y < H; ++y) bright += (lum(0, y) > 0.5f) + (lum(W - 1, y) > 0.5f), border += 2;
  const bool invert = 2 * bright > border;
  // Padded grid: one background pixel around the image, so every outline closes.
  const int PW = W + 2, PH = H + 2;
  std::vector<char> fg(static_cast<std::size_t>(PW) * PH, 0);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) fg[static_cast<std::size_t>(y + 1) * PW + x + 1] = (lum(x, y) > 0.5f) != invert;
  auto at = [&](int x, int y) { return fg[static_cast<std::size_t>(y) * PW + x] != 0; };
  // Crossing points live on grid edges: id 2·(y·PW + x) for the edge (x,y)→(x+1,y), +1 for (x,y)→(x,y+1).
  auto hid = [&](int x, int y) { return 2 * (static_cast<long>(y) * PW + x); };
  auto vid = [&](int x, int y) { return 2 * (static_cast<long>(y) * PW + x) + 1; };
  std::unordered_map<long, long> next;  // segment start → end, foreground on the left
  for (int y = 0; y + 1 < PH; ++y)
    for (int x = 0; x + 1 < PW; ++x) {
      // Cell corners in cycle order c0 (x,y), c1 (x+1,y), c2 (x+1,y+1), c3 (x,y+1); edge k joins c_k, c_k+1.
      const bool c[4] = {at(x, y), at(x + 1, y), at(x + 1, y + 1), at(x, y + 1)};
      const long e[4] = {hid(x, y), vid(x + 1, y), hid(x, y + 1), vid(x, y)};
      // Each crossing that leaves the foreground (along the cycle) joins the next one that enters
      // it: foreground stays on the left, and saddles connect the foreground diagonal.
      for (int k = 0; k < 4; ++k) {
        if (!(c[k] && !c[(k + 1) % 4])) continue;
        for (int s = 1; s < 4; ++s) {
          const int m = (k + s) % 4;
          if (!c[m] && c[(m + 1) % 4]) {
            next[e[k]] = e[m];
            break;
          }
        }
      }
    }
  auto point = [&](long id) {
    const long cell = id / 2;
    const double x = static_cast<double>(cell % PW) - 1, y = static_cast<double>(cell / PW) - 1;
    const Eigen::Vector2d p = id % 2 == 0 ? Eigen::Vector2d(x + 0.5, y) : Eigen::Vector2d(x, y + 0.5);
    return Eigen::Vector2d(p.x(), H - 1 - p.y());
  };
  std::unordered_map<long, char> used;
  std::vector<Eigen::Vector2d> best;
  double best_area = 0;
  std::size_t loops = 0;
  for (const auto& kv : next) {
    if (used.count(kv.first)) continue;
    std::vector<Eigen::Vector2d> pts;
    long id = kv.first;
    while (!used.count(id)) {
      used[id] = 1;
      pts.push_back(point(id));
      const auto it = next.find(id);
      if (it == next.end()) break;
      id = it->second;
    }
    ++loops;
    // Drop collinear midpoints of straight runs (they add nothing to the outline).
    std::vector<Eigen::Vector2d> clean;
    const std::size_t n = pts.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d a = pts[(i + n - 1) % n], b = pts[i], c = pts[(i + 1) % n];
      const Eigen::Vector2d u = b - a, v = c - b;
      if (std::abs(u.x() * v.y() - u.y() * v.x()) > 1e-12 || u.dot(v) < 0) clean.push_back(b);
    }
    Polygon2 loop;
    loop.V.resize(static_cast<Eigen::Index>(clean.size()), 2);
    for (std::size_t i = 0; i < clean.size(); ++i) loop.V.row(static_cast<Eigen::Index>(i)) = clean[i].transpose();
    const double a = clean.size() >= 3 ? std::abs(signed_area(loop)) : 0;
    if (a > best_area) best_area = a, best = clean;
  }
  if (best.size() < 3) throw InvalidInput(path.string() + ": no foreground region in the mask");
  Polygon2 p;
  p.V.resize(static_cast<Eigen::Index>(best.size()), 2);
  for (std::size_t i = 0; i < best.size(); ++i) p.V.row(static_cast<Eigen::Index>(i)) = best[i].transpose();
  if (signed_area(p) < 0) p.V = p.V.colwise().reverse().eval();
  return {std::move(p), {W, H, loops, invert}};
}

double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double l2 = d.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (a + t * d - p).norm();
}

namespace {
// One direction: samples of `from` to the outline of `to`; returns max, mean, rms.
void one_side(const Polygon2& from, const Polygon2& to, std::size_t samples, double& mx, double& mean, double& rms) {
  double perimeter = 0;
  const Eigen::Index n = from.size(), m = to.size();
  for (Eigen::Index i = 0; i < n; ++i) perimeter += (from.V.row((i + 1) % n) - from.V.row(i)).norm();
  std::vector<Eigen::Vector2d> pts;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector2d a = from.V.row(i), b = from.V.row((i + 1) % n);
    pts.push_back(a);
    const std::size_t k =
        perimeter > 0 ? static_cast<std::size_t>((b - a).norm() / perimeter * static_cast<double>(samples)) : 0;
    for (std::size_t j = 1; j <= k; ++j)
      pts.push_back(a + (b - a) * (static_cast<double>(j) / static_cast<double>(k + 1)));
  }
  mx = mean = rms = 0;
  for (const Eigen::Vector2d& p : pts) {
    double d = INFINITY;
    for (Eigen::Index j = 0; j < m; ++j) d = std::min(d, point_segment_distance(p, to.V.row(j), to.V.row((j + 1) % m)));
    mx = std::max(mx, d);
    mean += d;
    rms += d * d;
  }
  mean /= static_cast<double>(pts.size());
  rms = std::sqrt(rms / static_cast<double>(pts.size()));
}
}  // namespace

PolygonDistances polygon_distances(const Polygon2& a, const Polygon2& b, std::size_t samples) {
  if (a.size() < 2 || b.size() < 2) throw InvalidInput("polygon_distances: empty polygon");
  PolygonDistances d;
  one_side(a, b, samples, d.max_ab, d.mean_ab, d.rms_ab);
  one_side(b, a, samples, d.max_ba, d.mean_ba, d.rms_ba);
  d.diagonal = (a.V.colwise().maxCoeff() - a.V.colwise().minCoeff()).norm();
  return d;
}

bool is_simple_polygon(const Polygon2& p) {
  const Eigen::Index n = p.size();
  auto orient = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    const double d = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    return (d > 0) - (d < 0);
  };
  auto on_segment = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
    return std::min(a.x(), b.x()) <= c.x() && c.x() <= std::max(a.x(), b.x()) && std::min(a.y(), b.y()) <= c.y() &&
           c.y() <= std::max(a.y(), b.y());
  };
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index j = i + 1; j < n; ++j) {
      const bool adjacent = j == i + 1 || (i == 0 && j == n - 1);
      const Eigen::Vector2d a = p.V.row(i), b = p.V.row((i + 1) % n), c = p.V.row(j), d = p.V.row((j + 1) % n);
      const int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
      if (adjacent) {
        // Consecutive edges may only share their common vertex: collinear and folding back overlaps.
        const Eigen::Vector2d shared = j == i + 1 ? b : a;
        const Eigen::Vector2d u = (j == i + 1 ? a : b) - shared, v = (j == i + 1 ? d : c) - shared;
        if (u.x() * v.y() - u.y() * v.x() == 0 && u.dot(v) > 0) return false;
        continue;
      }
      if (o1 != o2 && o3 != o4) return false;
      if (o1 == 0 && on_segment(a, b, c)) return false;
      if (o2 == 0 && on_segment(a, b, d)) return false;
      if (o3 == 0 && on_segment(c, d, a)) return false;
      if (o4 == 0 && on_segment(c, d, b)) return false;
    }
  return true;
}

void write_svg(const std::filesystem::path& path, const std::vector<SvgLayer>& layers, int size) {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = -lo;
  for (const SvgLayer& l : layers)
    if (l.polygon && l.polygon->size()) {
      lo = lo.cwiseMin(l.polygon->V.colwise().minCoeff().transpose());
      hi = hi.cwiseMax(l.polygon->V.colwise().maxCoeff().transpose());
    }
  if (!(hi.array() >= lo.array()).all()) throw InvalidInput(path.string() + ": nothing to draw");
  const double margin = 0.04 * std::max((hi - lo).maxCoeff(), 1e-12);
  lo.array() -= margin;
  hi.array() += margin;
  const double scale = size / std::max((hi - lo).maxCoeff(), 1e-300);
  const int w = static_cast<int>(std::ceil((hi.x() - lo.x()) * scale)),
            h = static_cast<int>(std::ceil((hi.y() - lo.y()) * scale));
  std::string s;
  char buf[160];
  std::snprintf(buf, sizeof buf,
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%d\" height=\"%d\" viewBox=\"0 0 %d %d\">\n", w, h,
                w, h);
  s += buf;
  s += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  auto X = [&](double x) { return (x - lo.x()) * scale; };
  auto Y = [&](double y) { return (hi.y() - y) * scale; };
  for (const SvgLayer& l : layers) {
    if (!l.polygon || l.polygon->size() == 0) continue;
    s += "<polygon fill=\"" + l.fill + "\" stroke=\"" + l.stroke + "\" stroke-width=\"" + std::to_string(l.width) +
         "\" stroke-linejoin=\"round\" points=\"";
    for (Eigen::Index i = 0; i < l.polygon->size(); ++i) {
      std::snprintf(buf, sizeof buf, "%.2f,%.2f ", X(l.polygon->V(i, 0)), Y(l.polygon->V(i, 1)));
      s += buf;
    }
    s += "\"/>\n";
    if (l.dots)
      for (Eigen::Index i = 0; i < l.polygon->size(); ++i) {
        std::snprintf(buf, sizeof buf, "<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%.1f\" fill=\"%s\"/>\n",
                      X(l.polygon->V(i, 0)), Y(l.polygon->V(i, 1)), 1.6 * l.width, l.stroke.c_str());
        s += buf;
      }
  }
  s += "</svg>\n";
  write_file_atomic(path, s);
}

}  // namespace sd

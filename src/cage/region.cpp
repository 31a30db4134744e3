#include <sd/core/cage/region.h>
#include <sd/core/error.h>
#include <sd/core/file.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <sstream>

namespace sd {

namespace {
std::vector<double> numbers(const std::string& text, const std::string& what) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw InvalidInput("region '" + what + "': '" + item + "' is not a number");
    }
  }
  return v;
}

std::vector<bool> by_shape(const Mesh& m, const std::string& kind, const std::vector<double>& p, const std::string& what) {
  std::vector<bool> sel(m.V.rows(), false);
  if (kind == "sphere") {
    if (p.size() != 4 || !(p[3] > 0)) throw InvalidInput("region '" + what + "': a sphere needs cx,cy,cz,r with r > 0");
    const Eigen::RowVector3d c(p[0], p[1], p[2]);
    for (Eigen::Index i = 0; i < m.V.rows(); ++i) sel[i] = (m.V.row(i) - c).norm() <= p[3];
  } else if (kind == "box") {
    if (p.size() != 6) throw InvalidInput("region '" + what + "': a box needs x0,y0,z0,x1,y1,z1");
    for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
      bool in = true;
      for (int a = 0; a < 3; ++a) in = in && m.V(i, a) >= std::min(p[a], p[a + 3]) && m.V(i, a) <= std::max(p[a], p[a + 3]);
      sel[i] = in;
    }
  } else if (kind == "plane") {
    if (p.size() != 4) throw InvalidInput("region '" + what + "': a plane needs nx,ny,nz,d (selects n·v ≥ d)");
    const Eigen::RowVector3d n(p[0], p[1], p[2]);
    if (!(n.norm() > 0)) throw InvalidInput("region '" + what + "': the plane normal is zero");
    const double len = n.norm();
    for (Eigen::Index i = 0; i < m.V.rows(); ++i) sel[i] = m.V.row(i).dot(n) / len >= p[3] / len;
  } else {
    throw InvalidInput("region '" + what + "': unknown kind '" + kind + "' (sphere, box, plane, indices or all)");
  }
  return sel;
}

std::vector<bool> by_indices(const Mesh& m, const std::vector<long long>& idx, const std::string& what) {
  std::vector<bool> sel(m.V.rows(), false);
  for (long long i : idx) {
    if (i < 0 || i >= m.V.rows())
      throw InvalidInput(what + ": vertex index " + std::to_string(i) + " out of range (mesh has " + std::to_string(m.V.rows()) + ")");
    sel[static_cast<std::size_t>(i)] = true;
  }
  return sel;
}
}  // namespace

std::vector<bool> select_region(const Mesh& m, const std::string& spec) {
  if (spec == "all") return std::vector<bool>(static_cast<std::size_t>(m.V.rows()), true);
  const auto colon = spec.find(':');
  if (colon == std::string::npos) throw InvalidInput("region '" + spec + "': expected KIND:VALUES or all");
  const std::string kind = spec.substr(0, colon), rest = spec.substr(colon + 1);
  if (kind != "indices") return by_shape(m, kind, numbers(rest, spec), spec);
  // indices:FILE, or an inline list indices:3,8,12 (when no such file exists).
  const bool inline_list = !rest.empty() && rest.find_first_not_of("0123456789, ") == std::string::npos && !std::filesystem::exists(rest);
  const std::string text = inline_list ? rest : read_text_file(rest);
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && (text[first] == '[' || text[first] == '{')) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
      if (j.is_array()) return by_indices(m, j.get<std::vector<long long>>(), rest);
      if (j.contains("vertices")) return by_indices(m, j["vertices"].get<std::vector<long long>>(), rest);
      if (j.contains("sphere")) return by_shape(m, "sphere", j["sphere"].get<std::vector<double>>(), rest);
      if (j.contains("box")) return by_shape(m, "box", j["box"].get<std::vector<double>>(), rest);
    } catch (const nlohmann::json::exception& e) {
      throw InvalidInput(rest + ": invalid region JSON: " + e.what());
    }
    throw InvalidInput(rest + ": region JSON needs a list, or a 'vertices', 'sphere' or 'box' key");
  }
  std::vector<long long> idx;
  std::stringstream ss(text);
  std::string tok;
  while (ss >> tok) {
    std::stringstream parts(tok);
    std::string item;
    while (std::getline(parts, item, ',')) {
      if (item.empty()) continue;
      try {
        std::size_t used = 0;
        idx.push_back(std::stoll(item, &used));
        if (used != item.size()) throw std::invalid_argument(item);
      } catch (const std::exception&) {
        throw InvalidInput(rest + ": '" + item + "' is not a vertex index");
      }
    }
  }
  return by_indices(m, idx, rest);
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

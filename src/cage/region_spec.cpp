// Regions and edit operations typed as text (region.h, edit.h); the number lists and axis names
// they share (parse.h).
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/json.h>
#include <sd/core/parse.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

namespace sd {

std::vector<double> parse_numbers(const std::string& text, const std::string& what) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(part, &used));
      if (used != part.size() || !std::isfinite(v.back())) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw InvalidInput(what + ": '" + part + "' is not a number");
    }
  }
  return v;
}

namespace {
bool control(char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; }
}  // namespace

bool has_control_character(const std::string& text) { return std::any_of(text.begin(), text.end(), control); }

std::string shown(const std::string& text, std::size_t max) {
  std::string out = text.size() > max ? text.substr(0, max) : text;
  for (char& c : out)
    if (control(c)) c = '?';
  if (text.size() > max) out += "… (" + std::to_string(text.size()) + " characters)";
  return out;
}

Eigen::Vector3d parse_axis(const std::string& s, const std::string& flag) {
  if (s == "x") return Eigen::Vector3d::UnitX();
  if (s == "y") return Eigen::Vector3d::UnitY();
  if (s == "z") return Eigen::Vector3d::UnitZ();
  if (s == "-x") return -Eigen::Vector3d::UnitX();
  if (s == "-y") return -Eigen::Vector3d::UnitY();
  if (s == "-z") return -Eigen::Vector3d::UnitZ();
  throw InvalidInput(flag + " '" + s + "': expected x, y, z, -x, -y or -z");
}

namespace {
Region shape(const std::string& kind, const std::vector<double>& p, const std::string& what) {
  Region r;
  r.name = "region '" + what + "'";
  if (kind == "sphere") {
    if (p.size() != 4 || !(p[3] > 0)) throw InvalidInput(r.name + ": a sphere needs cx,cy,cz,r with r > 0");
    r.kind = Region::Kind::Sphere;
    r.center = {p[0], p[1], p[2]};
    r.radius = p[3];
  } else if (kind == "box") {
    if (p.size() != 6) throw InvalidInput(r.name + ": a box needs x0,y0,z0,x1,y1,z1");
    r.kind = Region::Kind::Box;
    r.lo = {p[0], p[1], p[2]};
    r.hi = {p[3], p[4], p[5]};
  } else if (kind == "plane") {
    if (p.size() != 4) throw InvalidInput(r.name + ": a plane needs nx,ny,nz,d (selects n·v ≥ d)");
    r.kind = Region::Kind::Plane;
    r.normal = {p[0], p[1], p[2]};
    r.offset = p[3];
    if (!(r.normal.norm() > 0)) throw InvalidInput(r.name + ": the plane normal is zero");
  } else {
    throw InvalidInput(r.name + ": unknown kind '" + kind + "' (sphere, box, plane, indices or all)");
  }
  return r;
}

// The vertex indices of a JSON list: integers only (nlohmann would convert 2.5 or 1e300 with a
// plain cast, undefined for values beyond long long).
std::vector<long long> json_indices(const nlohmann::json& list, const std::string& what) {
  if (!list.is_array()) throw InvalidInput(what + ": the vertex indices must be a list");
  std::vector<long long> idx;
  idx.reserve(list.size());
  for (std::size_t k = 0; k < list.size(); ++k) {
    const nlohmann::json& v = list[k];
    if (!v.is_number_integer())
      throw InvalidInput(what + ": entry " + std::to_string(k) + " (" + v.dump() + ") is not a vertex index");
    idx.push_back(v.is_number_unsigned() && v.get<std::uint64_t>() > std::uint64_t(1) << 62 ? (1ll << 62)
                                                                                            : v.get<long long>());
  }
  return idx;
}

Region indices(std::vector<long long> idx, const std::string& what) {
  Region r;
  r.kind = Region::Kind::Indices;
  r.indices = std::move(idx);
  r.name = what;
  return r;
}
}  // namespace

Region parse_region(const std::string& spec, const std::filesystem::path& base) {
  if (spec == "all") {
    Region r;
    r.name = "region 'all'";
    return r;
  }
  const auto colon = spec.find(':');
  if (colon == std::string::npos) throw InvalidInput("region '" + shown(spec) + "': expected KIND:VALUES or all");
  const std::string kind = spec.substr(0, colon), rest = spec.substr(colon + 1);
  if (kind != "indices") return shape(kind, parse_numbers(rest, "region '" + shown(spec) + "'"), shown(spec));
  // indices:FILE, or an inline list indices:3,8,12 (when no such file exists).
  // Something that looks like numbers (signs and points included) and names no file is a list,
  // checked as one: "indices:-1" says that -1 is not a vertex index, not "-1: cannot open".
  // (The error_code form: a list longer than a file name may be is not a file, not an error.)
  const std::filesystem::path file =
      std::filesystem::path(rest).is_absolute() || base.empty() ? std::filesystem::path(rest) : base / rest;
  std::error_code ec;
  const bool exists = rest.size() < 4096 && std::filesystem::exists(file, ec) && !ec;
  const bool inline_list = !rest.empty() && rest.find_first_not_of("0123456789, +-.eE\t\r\n") == std::string::npos &&
                           rest.find_first_of("0123456789") != std::string::npos && !exists;
  if (!inline_list && !exists)
    throw InvalidInput("region '" + shown(spec) + "': " + shown(rest) +
                       " is neither a list of vertex indices nor a file");
  const std::string text = inline_list ? rest : read_text_file(file);
  const std::string what = inline_list ? shown(rest) : file.string();
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && (text[first] == '[' || text[first] == '{')) {
    nlohmann::json j;
    try {
      j = parse_json(text);
      if (j.is_array()) return indices(json_indices(j, what), what);
      if (j.is_object() && j.contains("vertices")) return indices(json_indices(j["vertices"], what), what);
      if (j.is_object() && j.contains("sphere")) return shape("sphere", j["sphere"].get<std::vector<double>>(), what);
      if (j.is_object() && j.contains("box")) return shape("box", j["box"].get<std::vector<double>>(), what);
    } catch (const nlohmann::json::exception& e) {
      throw InvalidInput(what + ": invalid region JSON: " + json_message(e) +
                         " (expected a list of vertex indices, or 'vertices', 'sphere' or 'box')");
    }
    throw InvalidInput(what + ": region JSON needs a list, or a 'vertices', 'sphere' or 'box' key");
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
        if (used != item.size() || idx.back() < 0) throw std::invalid_argument(item);
      } catch (const std::exception&) {
        throw InvalidInput("region '" + shown(spec) + "': '" + shown(item) + "' is not a vertex index (0, 1, 2, ...)");
      }
    }
  }
  return indices(std::move(idx), what);
}

EditOp parse_edit_op(const std::string& s, const std::string& flag) {
  if (s == "translate") return EditOp::Translate;
  if (s == "rotate") return EditOp::Rotate;
  if (s == "scale") return EditOp::Scale;
  if (s == "bend") return EditOp::Bend;
  if (s == "twist") return EditOp::Twist;
  throw InvalidInput(flag + " '" + s + "': expected translate, rotate, scale, bend or twist");
}

}  // namespace sd

// Reading and checking an edit file (edit_file.h): the JSON walked with the path of each value
// for messages, cages read, built or boxed, scripted targets replayed, every map checked.
#include <sd/core/coords/check.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/json.h>
#include <sd/core/mesh/io.h>
#include <sd/core/parse.h>
#include <sd/splat/deform.h>
#include <sd/splat/edit/edit_file.h>
#include <sd/splat/splat_cage.h>

#include <Eigen/Geometry>
#include <cmath>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

namespace fs = std::filesystem;
using nlohmann::json;

namespace sd {

namespace {

// A JSON value with its path in the file, for messages.
struct Node {
  const json& v;
  std::string path;

  [[noreturn]] void fail(const std::string& problem) const {
    throw InvalidInput(path.empty() ? problem : path + ": " + problem);
  }
  Node at(const std::string& key) const { return {v.at(key), path.empty() ? key : path + "." + key}; }
  Node at(std::size_t k) const { return {v.at(k), path + "[" + std::to_string(k) + "]"}; }
  bool has(const std::string& key) const { return v.contains(key); }

  void keys(std::initializer_list<const char*> allowed) const {
    if (!v.is_object()) fail("must be an object");
    const std::set<std::string> ok(allowed.begin(), allowed.end());
    for (const auto& item : v.items())
      if (!ok.count(item.key())) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail("unknown key '" + item.key() + "' (expected " + list + ")");
      }
  }
  std::string str() const {
    if (!v.is_string()) fail("must be a string");
    std::string s = v.get<std::string>();
    // Strings name files and regions: a NUL would cut a path short (another file), a control
    // character has no business in either.
    if (has_control_character(s)) fail("'" + shown(s) + "' holds a NUL or control character");
    return s;
  }
  double number() const {
    if (!v.is_number()) fail("must be a number");
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail("must be finite");
    return d;
  }
  int integer(int lo, int hi) const {
    if (!v.is_number_integer()) fail("must be an integer");
    const long long k =
        v.is_number_unsigned() && v.get<std::uint64_t>() > (1ull << 62) ? (1ll << 62) : v.get<long long>();
    if (k < lo || k > hi)
      fail("must be in " + std::to_string(lo) + ".." + std::to_string(hi) + ", not " + std::to_string(k));
    return static_cast<int>(k);
  }
  Eigen::Vector3d vec3() const {
    if (!v.is_array() || v.size() != 3) fail("must be a list of three numbers");
    return {at(std::size_t(0)).number(), at(std::size_t(1)).number(), at(std::size_t(2)).number()};
  }
};

fs::path resolve(const fs::path& base, const std::string& p) {
  return fs::path(p).is_absolute() ? fs::path(p) : base / p;
}

Mesh read_cage_file(const Node& n, const fs::path& base) {
  const fs::path p = resolve(base, n.str());
  if (!fs::exists(p)) n.fail(p.string() + ": no such file");
  try {
    return read_mesh(p);
  } catch (const InvalidInput& e) {
    n.fail(e.what());
  }
}

Mesh box_cage(const Node& n, EditFrame frame) {
  if (!n.v.is_array() || n.v.size() != 2) n.fail("a box is [[x0,y0,z0],[x1,y1,z1]]");
  const Eigen::Vector3d lo = n.at(std::size_t(0)).vec3(), hi = n.at(std::size_t(1)).vec3();
  if (!(lo.array() < hi.array()).all()) n.fail("a box needs x0 < x1, y0 < y1, z0 < z1");
  // In another frame the corners turn (the turn maps axes to axes, so the box stays a box).
  const Eigen::Matrix3d F = frame_to_file(frame);
  const Eigen::Vector3d a = F * lo, b = F * hi;
  return box_mesh(a.cwiseMin(b), a.cwiseMax(b));
}

CageEdit parse_op(const Node& n, Region& region, EditFrame frame, const fs::path& base) {
  n.keys({"op", "by", "factors", "axis", "along", "angle", "euler", "center", "region"});
  if (!n.has("op")) n.fail("missing 'op' (translate, rotate, scale, bend or twist)");
  CageEdit e;
  e.op = parse_edit_op(n.at("op").str(), n.path + ".op");
  if (n.has("by")) e.by = n.at("by").vec3();
  if (n.has("factors")) {
    const Node f = n.at("factors");
    e.factors = f.v.is_number() ? Eigen::Vector3d::Constant(f.number()) : f.vec3();
  }
  if (n.has("axis")) e.axis = n.at("axis").vec3();
  if (n.has("along")) e.along = n.at("along").vec3();
  if (n.has("angle")) e.angle_deg = n.at("angle").number();
  if (n.has("center")) e.center = n.at("center").vec3();
  if (n.has("euler")) {  // Rz(z)·Ry(y)·Rx(x), degrees: SuperSplat's rotation fields
    if (e.op != EditOp::Rotate) n.at("euler").fail("applies to \"op\": \"rotate\" only");
    if (n.has("axis") || n.has("angle")) n.at("euler").fail("give either \"euler\" or \"axis\" and \"angle\"");
    std::tie(e.axis, e.angle_deg) = euler_to_axis_angle(n.at("euler").vec3());
  }
  e = edit_to_file(e, frame);
  region = Region{};
  region.name = n.path + ".region 'all'";
  if (n.has("region")) {
    const Node r = n.at("region");
    try {
      region = region_to_file(parse_region(r.str(), base), frame);
    } catch (const InvalidInput& x) {
      r.fail(x.what());
    }
  }
  return e;
}

// "render": the cameras (a file, or an orbit's options), background and antialiasing.
EditRender read_render(const Node& r, const fs::path& base, EditFrame frame) {
  EditRender render;
  r.keys({"cameras", "background", "antialiased"});
  if (r.has("antialiased")) {
    if (!r.at("antialiased").v.is_boolean()) r.at("antialiased").fail("must be true or false");
    render.antialiased = r.at("antialiased").v.get<bool>();
  }
  if (r.has("cameras")) {
    const Node c = r.at("cameras");
    if (c.v.is_string()) {
      render.cameras = resolve(base, c.str());
      if (!fs::exists(*render.cameras)) c.fail(render.cameras->string() + ": no such file");
    } else {
      c.keys({"orbit", "width", "height", "up", "fov", "elevation"});
      if (c.has("orbit")) render.orbit = c.at("orbit").integer(1, 100000);
      if (c.has("width")) render.width = c.at("width").integer(1, 16384);
      if (c.has("height")) render.height = c.at("height").integer(1, 16384);
      if (c.has("up")) {
        render.up = c.at("up").str();
        static const std::set<std::string> axes = {"x", "y", "z", "-x", "-y", "-z"};
        if (!axes.count(render.up)) c.at("up").fail("must be x, y, z, -x, -y or -z");
        // SuperSplat's up (its +y) is the file's −y: turned like every other vector.
        if (frame == EditFrame::PlayCanvas && render.up.back() != 'z')
          render.up = render.up[0] == '-' ? render.up.substr(1) : "-" + render.up;
      }
      if (c.has("fov")) render.fov_deg = c.at("fov").number();
      if (c.has("elevation")) render.elevation_deg = c.at("elevation").number();
      if (!(render.fov_deg > 0 && render.fov_deg < 180)) c.fail("fov must be in (0, 180) degrees");
    }
  }
  if (r.has("background")) {
    const Eigen::Vector3d b = r.at("background").vec3();
    for (int k = 0; k < 3; ++k) render.background[static_cast<std::size_t>(k)] = static_cast<float>(b(k));
  }
  return render;
}

// "lattice": {"nodes", "box", "basis"} instead of inner and outer cages; a box-less lattice is put
// over the scene's robust bounds.
void read_lattice(const Node& e, const EditFile& spec, const SceneContent& content, EditEntry& entry) {
  // A control lattice instead of nested cages: its nodes are what the target moves.
  for (const char* key : {"inner", "outer", "mode", "coords"})
    if (e.has(key)) e.at(key).fail("does not go with \"lattice\" (a lattice edit has no inner or outer cage)");
  if (!e.has("target")) e.fail("missing 'target'");
  const Node l = e.at("lattice");
  l.keys({"nodes", "box", "basis"});
  if (!l.has("nodes")) l.fail("give {\"nodes\": [NX, NY, NZ]} (and optionally \"box\", \"basis\")");
  const Node nn = l.at("nodes");
  if (!nn.v.is_array() || nn.v.size() != 3) nn.fail("must be three node counts");
  Lattice lat;
  for (std::size_t a = 0; a < 3; ++a) lat.n(static_cast<int>(a)) = nn.at(a).integer(2, 256);
  if (l.has("box")) {
    const Mesh b = box_cage(l.at("box"), spec.frame);
    lat.lo = b.V.colwise().minCoeff().transpose(), lat.hi = b.V.colwise().maxCoeff().transpose();
  } else {
    // The scene's robust bounds, as splatdeform --lattice puts it.
    Region all;
    all.name = l.path + " (the whole scene)";
    if (!content) l.fail("a lattice without a \"box\" is put over the scene's bounds: it needs the scene");
    const Gaussians whole = content(spec.scene, all);
    if (whole.size() < 1) l.fail("the scene is empty: give a \"box\"");
    lat = robust_lattice(whole, lat.n);
  }
  if (l.has("basis")) {
    const std::string b = l.at("basis").str();
    if (b == "bernstein")
      entry.lattice_basis = LatticeBasis::Bernstein;
    else if (b != "trilinear")
      l.at("basis").fail("must be \"trilinear\" or \"bernstein\", not \"" + b + "\"");
  }
  entry.lattice = lat;
  entry.inner.V = lat.rest_nodes();
  entry.inner.F.resize(0, 3);
  entry.inner_rule = "lattice";
}

// "inner" (a file, a box, or {"auto": …} built around the scene's content), "mode", "coords" and
// "outer" (a file, a box, or the inner cage grown by an offset × its bounding-box diagonal).
void read_cages(const Node& e, const EditFile& spec, const fs::path& base, const SceneContent& content,
                EditEntry& entry) {
  const Node in = e.at("inner");
  if (in.v.is_string()) {
    entry.inner = read_cage_file(in, base);
  } else {
    in.keys({"box", "auto"});
    if (in.has("auto")) {
      // Built by the splat cage builder around the scene's content in the region.
      const Node a = in.at("auto");
      a.keys({"region", "vertices"});
      if (!a.has("region") || !a.has("vertices"))
        a.fail("give {\"region\": \"box:x0,y0,z0,x1,y1,z1\", \"vertices\": N}");
      const Region region = [&] {
        try {
          return region_to_file(parse_region(a.at("region").str(), base), spec.frame);
        } catch (const InvalidInput& x) {
          a.at("region").fail(x.what());
        }
      }();
      const int vertices = a.at("vertices").integer(8, 100000);
      if (!content) a.fail("a cage built around a part of the scene needs the scene (nerfedit or splatdeform --edit)");
      const Gaussians part = content(spec.scene, region);
      if (part.size() < 4)
        a.at("region").fail("selects " + std::to_string(part.size()) +
                            " of the scene's Gaussians or cells: too few to build a cage around");
      SplatCageOptions co;
      co.cage.simplify.target_vertices = vertices;
      co.cage.name = a.path;
      try {
        entry.inner = build_splat_cage(part, co).cage;
      } catch (const InvalidInput& x) {
        a.fail(x.what());
      }
      entry.inner_rule = "auto";
    } else {
      if (!in.has("box"))
        in.fail(
            "give a cage file, {\"box\": [[x0,y0,z0],[x1,y1,z1]]} or {\"auto\": {\"region\": ..., \"vertices\": "
            "N}}");
      entry.inner = box_cage(in.at("box"), spec.frame);
      entry.inner_rule = "box";
    }
  }
  check_cage(entry.inner, in.path);
  if (e.has("mode")) {
    const std::string m = e.at("mode").str();
    if (m == "continuous")
      entry.options.mode = NestedMode::Continuous;
    else if (m == "discrete")
      entry.options.mode = NestedMode::Discrete;
    else
      e.at("mode").fail("must be \"continuous\" or \"discrete\", not \"" + m + "\"");
  }
  if (e.has("coords")) {
    const std::string c = e.at("coords").str();
    if (c == "mvc")
      entry.options.coords = Coords::Mvc;
    else if (c == "green")
      entry.options.coords = Coords::Green;
    else
      e.at("coords").fail("must be \"mvc\" or \"green\", not \"" + c + "\"");
  }
  // outer: a file, a box, or the inner cage grown by an offset (× its bounding-box diagonal)
  const Node out = e.at("outer");
  if (out.v.is_string()) {
    entry.outer = read_cage_file(out, base), entry.outer_rule = "file";
  } else {
    out.keys({"box", "offset"});
    if (out.has("box") == out.has("offset"))
      out.fail("give a cage file, {\"box\": [[x0,y0,z0],[x1,y1,z1]]} or {\"offset\": r}");
    if (out.has("box")) {
      entry.outer = box_cage(out.at("box"), spec.frame), entry.outer_rule = "box";
    } else {
      const double r = out.at("offset").number();
      if (!(r > 0)) out.at("offset").fail("must be positive (a fraction of the inner cage's bounding-box diagonal)");
      const double diag = (entry.inner.V.colwise().maxCoeff() - entry.inner.V.colwise().minCoeff()).norm();
      entry.outer = offset_outer_cage(entry.inner, r * diag, entry.outer_rule);
    }
  }
}

// "target": the edited inner cage (or moved lattice nodes) as a file, or scripted operations;
// then every check of the entry's map, before any work.
void read_target(const Node& e, const EditFile& spec, const fs::path& base, EditEntry& entry) {
  // target: the edited inner cage as a file, or scripted operations
  const Node t = e.at("target");
  if (t.v.is_string()) {
    const Mesh m = read_cage_file(t, base);
    if (m.V.rows() != entry.inner.V.rows())
      t.fail(std::to_string(m.V.rows()) + (entry.lattice ? " nodes, the lattice has " : " vertices, inner cage has ") +
             std::to_string(entry.inner.V.rows()));
    if (!entry.lattice && m.F != entry.inner.F)
      t.fail("not the inner cage's faces (same vertex order and faces needed)");
    entry.target = m.V;
  } else {
    t.keys({"ops"});
    if (!t.has("ops")) t.fail("give the edited cage's file or {\"ops\": [...]}");
    const Node ops = t.at("ops");
    if (!ops.v.is_array() || ops.v.empty()) ops.fail("must be a non-empty list of operations");
    if (ops.v.size() > kMaxOps)
      ops.fail("holds " + std::to_string(ops.v.size()) + " operations, more than the " + std::to_string(kMaxOps) +
               " allowed");
    Mesh cur = entry.inner;
    for (std::size_t q = 0; q < ops.v.size(); ++q) {
      const Node op = ops.at(q);
      ScriptedOp so;
      so.edit = parse_op(op, so.region, spec.frame, base);
      try {
        cur = edit_cage(cur, select_region(cur, so.region), so.edit).cage;
      } catch (const InvalidInput& x) {
        op.fail(x.what());
      }
      entry.ops.push_back(so);
    }
    entry.target = cur.V;
  }
  // Every check of the maps, before any work.
  if (entry.lattice) {
    if (!entry.target.allFinite()) t.fail("the moved lattice nodes are not all finite");
  } else {
    NestedCageMap check(entry.inner, entry.target, entry.outer, entry.options);
  }
}

}  // namespace

Mesh offset_outer_cage(const Mesh& inner, double distance, std::string& rule) {
  Eigen::MatrixX3d n = Eigen::MatrixX3d::Zero(inner.V.rows(), 3);
  for (Eigen::Index f = 0; f < inner.F.rows(); ++f) {
    const Eigen::Vector3d a = inner.V.row(inner.F(f, 0)), b = inner.V.row(inner.F(f, 1)),
                          c = inner.V.row(inner.F(f, 2));
    const Eigen::Vector3d area_normal = (b - a).cross(c - a);  // weighted by area
    for (int k = 0; k < 3; ++k) n.row(inner.F(f, k)) += area_normal.transpose();
  }
  Mesh grown = inner;
  for (Eigen::Index i = 0; i < n.rows(); ++i) {
    const double len = n.row(i).norm();
    if (len > 0) grown.V.row(i) += distance * n.row(i) / len;
  }
  try {
    NestedCageOptions o;
    o.mode = NestedMode::Discrete;
    NestedCageMap check(inner, inner.V, grown, o);  // a cage, strictly containing inner
    rule = "offset";
    return grown;
  } catch (const InvalidInput&) {
    rule = "offset (box: the offset surface was not a valid cage around the inner one)";
    const Eigen::Vector3d lo = inner.V.colwise().minCoeff().transpose(), hi = inner.V.colwise().maxCoeff().transpose();
    return box_mesh(lo - Eigen::Vector3d::Constant(distance), hi + Eigen::Vector3d::Constant(distance));
  }
}

Gaussians gaussians_in(const Gaussians& g, const Region& region) {
  Mesh points;
  points.V = g.means.cast<double>();
  points.F.resize(0, 3);
  Gaussians part = g;
  part.filter(select_region(points, region));
  return part;
}

EditFile read_edit_file(const fs::path& file, const SceneContent& content) {
  const std::string where = file.string();
  try {
    json j;
    try {
      j = parse_json(read_text_file(file, kMaxJsonBytes));
    } catch (const json::exception& e) {
      throw InvalidInput("not valid JSON (" + std::string(e.what()) + ")");
    }
    const Node root{j, ""};
    if (!j.is_object()) throw InvalidInput("an edit file is a JSON object");
    root.keys({"splatdeform_edit", "scene", "frame", "edits", "render", "frames"});
    if (!root.has("splatdeform_edit"))
      throw InvalidInput("splatdeform_edit: missing (the version of the edit file format, 1)");
    if (root.at("splatdeform_edit").integer(1, 1000000) != 1)
      root.at("splatdeform_edit")
          .fail("version " + std::to_string(j["splatdeform_edit"].get<long long>()) +
                " is not supported (this build reads 1)");
    const fs::path base = file.has_parent_path() ? file.parent_path() : fs::path(".");
    EditFile spec;
    spec.file = file;
    if (!root.has("scene")) throw InvalidInput("scene: missing (a .ngp checkpoint or a 3DGS .ply/.splat)");
    spec.scene = resolve(base, root.at("scene").str());
    if (root.has("frames")) spec.frames = root.at("frames").integer(0, 100000);
    if (root.has("frame")) {
      try {
        spec.frame = parse_edit_frame(root.at("frame").str(), "frame");
      } catch (const InvalidInput& x) {
        root.at("frame").fail(x.what());
      }
    }
    if (root.has("render")) spec.render = read_render(root.at("render"), base, spec.frame);
    if (!root.has("edits")) throw InvalidInput("edits: missing (a list of edits)");
    const Node edits = root.at("edits");
    if (!edits.v.is_array() || edits.v.empty()) edits.fail("must be a non-empty list of edits");
    if (edits.v.size() > kMaxEdits)
      edits.fail("holds " + std::to_string(edits.v.size()) + " edits, more than the " + std::to_string(kMaxEdits) +
                 " an edit file may chain");
    for (std::size_t k = 0; k < edits.v.size(); ++k) {
      const Node e = edits.at(k);
      e.keys({"name", "inner", "outer", "lattice", "target", "mode", "coords"});
      EditEntry entry;
      entry.where = e.path;
      entry.name = e.has("name") ? e.at("name").str() : e.path;
      entry.options.name = e.path;
      if (e.has("lattice")) {
        read_lattice(e, spec, content, entry);
      } else {
        for (const char* key : {"inner", "outer", "target"})
          if (!e.has(key)) e.fail(std::string("missing '") + key + "'");
        read_cages(e, spec, base, content, entry);
      }
      read_target(e, spec, base, entry);
      spec.edits.push_back(std::move(entry));
    }
    return spec;
  } catch (const InvalidInput& e) {
    throw InvalidInput(where + ": " + e.what());
  } catch (const json::exception& e) {
    throw InvalidInput(where + ": " + e.what());
  }
}

OrbitOptions EditRender::orbit_options() const {
  OrbitOptions o;
  o.count = orbit;
  o.width = width, o.height = height;
  o.fov_x_deg = fov_deg;
  o.elevation_deg = elevation_deg;
  o.up = parse_axis(up, "render.cameras.up");
  return o;
}

std::vector<Camera> edit_cameras(const EditFile& edit,
                                 const Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>& points) {
  if (edit.render.cameras) return read_camera_file(*edit.render.cameras);
  return orbit_cameras(points, edit.render.orbit_options());
}

Eigen::MatrixX3d target_at(const EditEntry& e, double t) {
  if (t == 1) return e.target;
  if (t == 0) return e.inner.V;
  if (e.ops.empty()) return e.inner.V + t * (e.target - e.inner.V);
  Mesh cur = e.inner;
  for (const ScriptedOp& so : e.ops) {
    CageEdit part = so.edit;
    part.by *= t, part.angle_deg *= t;
    for (int k = 0; k < 3; ++k) {
      const double f = so.edit.factors(k);
      part.factors(k) = f > 0 ? std::pow(f, t) : 1 + t * (f - 1);
    }
    cur = edit_cage(cur, select_region(cur, so.region), part).cage;
  }
  return cur.V;
}

double frame_time(int k, int frames) { return frames <= 1 ? 1.0 : static_cast<double>(k) / (frames - 1); }

}  // namespace sd

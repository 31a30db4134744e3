// texturetransfer: a textured source cage's UVs onto a target mesh, with non-cosmetic zones
// (internal parts, regions behind holes, artist exclusions) filtered out ([ncz-transfer]).
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/check.h>
#include <sd/core/mesh/io.h>
#include <sd/core/texture/character.h>
#include <sd/core/texture/mesh_render.h>
#include <sd/core/texture/ncz_transfer.h>
#include <sd/core/texture/textured_mesh.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "support/cli.h"
#include "support/paths.h"
#include "support/report.h"

namespace fs = std::filesystem;
using namespace sd;

namespace {

const Eigen::Vector3d kMagenta(1.0, 0.0, 1.0);

// One integer label per target face, whitespace-separated ('#' comments skipped).
std::vector<int> read_face_labels(const fs::path& path, Eigen::Index faces) {
  const std::string text = read_text_file(path);
  std::vector<int> out;
  std::istringstream in(text);
  std::string line;
  long lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string tok;
    while (ls >> tok) {
      long v = 0;
      std::size_t used = 0;
      try {
        v = std::stol(tok, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != tok.size() || v < -2147483647L || v > 2147483647L)
        throw InvalidInput(path.string() + ":" + std::to_string(lineno) + ": '" + tok +
                           "' is not an integer segment label");
      if (static_cast<Eigen::Index>(out.size()) >= faces)
        throw InvalidInput(path.string() + ": more labels than the target's " + std::to_string(faces) + " faces");
      out.push_back(static_cast<int>(v));
    }
  }
  if (static_cast<Eigen::Index>(out.size()) != faces)
    throw InvalidInput(path.string() + ": " + std::to_string(out.size()) + " labels for the target's " +
                       std::to_string(faces) + " faces");
  return out;
}

// --exclude: faces:i,j,… or faces:FILE (cage face indices), or a region on the cage's vertices
// (a face is excluded when its three vertices are in the region).
std::vector<char> excluded_faces(const std::string& spec, const Mesh& cage) {
  std::vector<char> out(static_cast<std::size_t>(cage.F.rows()), 0);
  if (spec.rfind("faces:", 0) == 0) {
    const std::string rest = spec.substr(6);
    const std::string text = fs::exists(rest) ? read_text_file(rest) : rest;
    std::string t = text;
    for (char& ch : t)
      if (ch == ',') ch = ' ';
    std::istringstream in(t);
    std::string tok;
    while (in >> tok) {
      long f = -1;
      std::size_t used = 0;
      try {
        f = std::stol(tok, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != tok.size() || f < 0 || f >= cage.F.rows())
        throw InvalidInput("--exclude '" + spec + "': '" + tok + "' is not a cage face (0.." +
                           std::to_string(cage.F.rows() - 1) + ")");
      out[static_cast<std::size_t>(f)] = 1;
    }
    return out;
  }
  const std::vector<bool> in = select_region(cage, parse_region(spec));
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f)
    out[static_cast<std::size_t>(f)] = in[static_cast<std::size_t>(cage.F(f, 0))] &&
                                       in[static_cast<std::size_t>(cage.F(f, 1))] &&
                                       in[static_cast<std::size_t>(cage.F(f, 2))];
  return out;
}

// Per-vertex colours: the texture at valid UVs, magenta at NCZ vertices.
Eigen::MatrixX3d vertex_colours(const Image* tex, const Eigen::MatrixX2d& uv, const std::vector<char>& valid) {
  Eigen::MatrixX3d c(uv.rows(), 3);
  for (Eigen::Index v = 0; v < uv.rows(); ++v) {
    const Eigen::Vector3d col = !valid[static_cast<std::size_t>(v)] ? kMagenta
                                : tex                               ? sample_texture(*tex, uv(v, 0), uv(v, 1))
                                                                    : Eigen::Vector3d(0.85, 0.85, 0.85);
    c.row(v) = col.transpose();
  }
  return c;
}

int make_example(const std::string& dir, bool quiet) {
  const fs::path d(dir);
  // Never over a user's files: the folder must not hold any of the names written.
  for (const char* f : {"cage.obj", "cage.mtl", "texture.png", "target.obj", "segments.txt"})
    if (fs::exists(d / f))
      throw InvalidInput((d / f).string() + " exists: --make-example writes into a folder without these files");
  std::error_code ec;
  fs::create_directories(d, ec);
  if (ec) throw IoError(dir + ": cannot create the folder (" + ec.message() + ")");
  const NczCharacter c = make_ncz_character();
  write_image(d / "texture.png", character_texture(512));
  write_textured_obj(d / "cage.obj", c.cage, d / "texture.png");
  write_mesh(d / "target.obj", c.target);
  std::ostringstream seg;
  seg << "# one segment label per target face: ";
  for (int p = 0; p <= static_cast<int>(CharacterPart::MouthBag); ++p)
    seg << p << " " << character_part_name(static_cast<CharacterPart>(p)) << (p < 6 ? ", " : "\n");
  for (const int l : c.face_part) seg << l << "\n";
  write_file_atomic(d / "segments.txt", seg.str());
  if (!quiet)
    std::fprintf(
        stderr,
        "texturetransfer: wrote %s/{cage.obj, cage.mtl, texture.png, target.obj, segments.txt}: a head with a skull, "
        "eyes, a "
        "mouth bag, teeth and a tongue inside, an accessory outside, and a cage with holes at the mouth and the back\n"
        "  try: texturetransfer --cage %s --target %s -o out/head.obj --preview out/preview\n",
        dir.c_str(), (d / "cage.obj").string().c_str(), (d / "target.obj").string().c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Transfer a textured source cage's UVs onto a target mesh, leaving out non-cosmetic zones: vertices on internal "
      "or "
      "occluded geometry, behind holes in the cage, on artist-excluded parts, and segments seen mostly through holes "
      "(cage-based texture transfer with geometric filtering, Zhou et al. 2026)."};
  std::string cage_path, target_path, output, segments, exclude, preview, ncz_out, report_path, example;
  double threshold = NczOptions{}.threshold;
  int views = 3, size = 384;
  bool naive = false, quiet = false, no_cull = false;
  app.add_option("--cage", cage_path, "the textured source cage (.obj with vt, mtllib and map_Kd)")
      ->check(CLI::ExistingFile);
  app.add_option("--target", target_path, "the target mesh (.obj keeps its own UVs for NCZ vertices; .off .ply .stl)")
      ->check(CLI::ExistingFile);
  app.add_option("-o,--out", output,
                 "the textured target (.obj, with an .mtl beside it pointing at the cage's texture)");
  app.add_option("--threshold", threshold, "τ: cull a segment whose A_cage / A_self is below this")
      ->check(CLI::Range(0.0, 1.0));
  app.add_flag("--no-cull", no_cull, "stop after the per-vertex tests (no segment culling)");
  app.add_option("--segments", segments, "segment labels, one integer per target face (default: connected components)")
      ->check(CLI::ExistingFile);
  app.add_option("--exclude", exclude,
                 "cage faces whose hits count as NCZ: faces:i,j,... | faces:FILE | a region of cage vertices "
                 "(sphere:cx,cy,cz,r | box:x0,y0,z0,x1,y1,z1 | plane:nx,ny,nz,d | indices:...)");
  app.add_flag("--naive", naive, "write the naive transfer (nearest cage point's UV, no filtering) to -o instead");
  app.add_option("--ncz", ncz_out, "the per-vertex NCZ labels as a colour PLY (default: OUT's stem + _ncz.ply)");
  app.add_option("--preview", preview,
                 "render the cage, the naive and the filtered transfer side by side into this folder");
  app.add_option("--views", views, "--preview: views around the target, plus one cutaway")->check(CLI::Range(1, 32));
  app.add_option("--size", size, "--preview: panel size in pixels")->check(CLI::Range(32, 4096));
  app.add_option("--make-example", example,
                 "write the generated character (cage, texture, target, segments) into this folder and stop");
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no progress output");
  return tools::run_tool("texturetransfer", argc, argv, app, [&]() -> int {
    if (!example.empty()) {
      if (!cage_path.empty() || !target_path.empty() || !output.empty())
        throw InvalidInput("--make-example takes no --cage, --target or -o");
      return make_example(example, quiet);
    }
    if (cage_path.empty() || target_path.empty() || output.empty())
      throw InvalidInput("--cage, --target and -o are required");
    if (lower_extension(output) != ".obj") throw InvalidInput(output + ": the textured target is written as .obj");
    const auto t0 = std::chrono::steady_clock::now();
    if (ncz_out.empty())
      ncz_out = (fs::path(output).parent_path() / (fs::path(output).stem().string() + "_ncz.ply")).string();
    if (lower_extension(ncz_out) != ".ply") throw InvalidInput(ncz_out + ": the NCZ labels are written as .ply");
    fs::path mtl_out = output;
    mtl_out.replace_extension(".mtl");
    tools::PathPlan paths;
    paths.read("--cage", cage_path);
    paths.read("--target", target_path);
    paths.read("--segments", segments);
    paths.write("-o", output);
    paths.write("-o's material", mtl_out.string());
    paths.write("--ncz", ncz_out);
    paths.write("--report", report_path);
    if (!preview.empty()) {
      for (int i = 0; i < views; ++i)
        paths.write("--preview", (fs::path(preview) / ("view_" + std::to_string(i) + ".png")).string());
      paths.write("--preview", (fs::path(preview) / "cutaway.png").string());
    }
    paths.check();

    const TexturedMesh cage = tools::doing("reading " + cage_path, [&] { return read_textured_obj(cage_path); });
    if (cage.mesh.F.rows() == 0) throw InvalidInput(cage_path + ": the cage has no faces");
    for (Eigen::Index f = 0; f < cage.mesh.F.rows(); ++f)
      if (!cage.face_textured(f))
        throw InvalidInput(cage_path + ": face " + std::to_string(f) +
                           " has no texture coordinates (every cage face needs vt corners)");
    if (cage.texture.empty() && !quiet)
      std::fprintf(stderr, "texturetransfer: %s names no texture (mtllib/map_Kd); the output will name none\n",
                   cage_path.c_str());
    if (std::error_code ec; !cage.texture.empty() && fs::exists(cage.texture, ec))
      check_input_file(cage.texture);  // a device or folder named by map_Kd is an error, not a texture
    else if (!cage.texture.empty() && !quiet)
      std::fprintf(stderr, "texturetransfer: the texture %s does not exist; the output still points at it\n",
                   cage.texture.string().c_str());
    const bool target_obj = lower_extension(target_path) == ".obj";
    TexturedMesh own;
    if (target_obj)
      own = tools::doing("reading " + target_path, [&] { return read_textured_obj(target_path); });
    else
      own.mesh = tools::doing("reading " + target_path, [&] { return read_mesh(target_path); });
    const Mesh& target = own.mesh;
    if (target.F.rows() == 0) throw InvalidInput(target_path + ": the target has no faces");

    NczOptions o;
    o.threshold = threshold;
    o.cull_segments = !no_cull;
    if (!segments.empty()) o.face_segments = read_face_labels(segments, target.F.rows());
    if (!exclude.empty()) o.excluded_cage_faces = excluded_faces(exclude, cage.mesh);
    const NczCage prepared(cage);
    const NczResult r = prepared.transfer(target, o);
    // The naive baseline only where it is written or shown.
    const auto tn = std::chrono::steady_clock::now();
    const Eigen::MatrixX2d naive_uv = naive || !preview.empty() ? prepared.naive(target) : Eigen::MatrixX2d();
    const double naive_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tn).count();

    std::vector<char> valid(static_cast<std::size_t>(target.V.rows()));
    for (Eigen::Index v = 0; v < target.V.rows(); ++v) valid[static_cast<std::size_t>(v)] = r.valid(v);
    std::vector<char> all(valid.size(), 1);
    std::vector<char> referenced(valid.size(), 0);
    for (Eigen::Index f = 0; f < target.F.rows(); ++f)
      for (int k = 0; k < 3; ++k) referenced[static_cast<std::size_t>(target.F(f, k))] = 1;
    TexturedTargetStats faces;
    const TexturedMesh out = naive ? textured_target(target, naive_uv, referenced, nullptr, &faces)
                                   : textured_target(target, r.uv, valid, target_obj ? &own : nullptr, &faces);
    const bool have_texture = !cage.texture.empty() && fs::exists(cage.texture);
    Image texture;
    if (have_texture)
      texture = tools::doing("reading " + cage.texture.string(), [&] { return read_image(cage.texture); });
    write_textured_obj(output, out, cage.texture);
    {
      VertexAttributes a;
      a.names = {"label"};
      a.values.resize(target.V.rows(), 1);
      for (Eigen::Index v = 0; v < target.V.rows(); ++v)
        a.values(v, 0) = static_cast<double>(r.reason[static_cast<std::size_t>(v)]);
      write_ply_mesh(ncz_out, target, vertex_colours(have_texture ? &texture : nullptr, r.uv, valid), a);
    }

    nlohmann::json rj;
    rj["cage"] = {{"path", cage_path},
                  {"vertices", cage.mesh.V.rows()},
                  {"faces", cage.mesh.F.rows()},
                  {"texture", cage.texture.string()},
                  {"excluded_faces", std::count(o.excluded_cage_faces.begin(), o.excluded_cage_faces.end(), 1)}};
    rj["target"] = {{"path", target_path}, {"vertices", target.V.rows()}, {"faces", target.F.rows()}};
    rj["threshold"] = threshold;
    rj["segments_from"] = segments.empty() ? "connected components" : segments;
    nlohmann::json counts = nlohmann::json::object();
    for (const NczReason why : {NczReason::Valid, NczReason::SelfHit, NczReason::CageMiss, NczReason::Excluded,
                                NczReason::SegmentCulled, NczReason::Unreferenced})
      counts[ncz_reason_name(why)] = r.count(why);
    rj["vertices"] = counts;
    // The written OBJ's faces: border faces have valid and NCZ corners (the NCZ corners take the
    // target's own UVs, else the mean of the face's transferred ones).
    rj["faces"] = {{"transferred", faces.transferred},
                   {"border", faces.border},
                   {"untextured", faces.untextured},
                   {"valid_vertices_without_uv", faces.valid_without_uv}};
    // Stage by stage: what each test removed.
    const std::size_t active = target.V.rows() - r.count(NczReason::Unreferenced);
    rj["stages"] = nlohmann::json::array({
        {{"stage", "self test"}, {"in", active}, {"removed", r.count(NczReason::SelfHit)}},
        {{"stage", "cage test"},
         {"in", active - r.count(NczReason::SelfHit)},
         {"removed", r.count(NczReason::CageMiss) + r.count(NczReason::Excluded)}},
        {{"stage", "segment culling"},
         {"in", r.count(NczReason::Valid) + r.count(NczReason::SegmentCulled)},
         {"removed", r.count(NczReason::SegmentCulled)}},
    });
    nlohmann::json segs = nlohmann::json::array();
    for (const NczSegment& s : r.segments)
      segs.push_back({{"label", s.label},
                      {"faces", s.faces},
                      {"area_self", s.area_self},
                      {"area_cage", s.area_cage},
                      {"ratio", s.ratio},
                      {"culled", s.culled}});
    rj["segments"] = segs;
    rj["seconds"] = {{"cage", prepared.seconds()}, {"index", r.seconds.index},       {"nearest", r.seconds.nearest},
                     {"rays", r.seconds.rays},     {"segments", r.seconds.segments}, {"transfer", r.seconds.total}};
    if (naive_uv.rows()) rj["seconds"]["naive"] = naive_seconds;
    std::vector<int> codes(r.reason.size());
    for (std::size_t v = 0; v < codes.size(); ++v) codes[v] = static_cast<int>(r.reason[v]);
    rj["vertex_labels"] = codes;  // per target vertex, the codes below
    rj["reason_codes"] = {{"0", "valid"},    {"1", "self_hit"},       {"2", "cage_miss"},
                          {"3", "excluded"}, {"4", "segment_culled"}, {"5", "unreferenced"}};
    rj["written"] = {
        {"obj", output}, {"mtl", cage.texture.empty() ? "" : mtl_out.string()}, {"ncz", ncz_out}, {"naive", naive}};

    if (!preview.empty()) {
      std::error_code ec;
      fs::create_directories(preview, ec);
      if (ec) throw IoError(preview + ": cannot create the folder (" + ec.message() + ")");
      const Image* tex = have_texture ? &texture : nullptr;
      MeshShading cage_shading, naive_shading, filtered_shading;
      cage_shading.texture = naive_shading.texture = filtered_shading.texture = tex;
      const TexturedMesh naive_mesh = naive ? out : textured_target(target, naive_uv, referenced, nullptr);
      const TexturedMesh filtered = textured_target(target, r.uv, valid, nullptr);
      naive_shading.vertex_colours = vertex_colours(tex, naive_uv, all);
      filtered_shading.vertex_colours = vertex_colours(tex, r.uv, valid);
      std::vector<MeshView> vs = orbit_mesh_views(target, views, size, size);
      // The cutaway: the half towards the first view's right removed, seen from that side.
      MeshView cut = orbit_mesh_views(target, 4, size, size)[1];
      Eigen::Vector3d lo, hi;
      bounding_box(target, lo, hi);
      cut.clip_normal = (cut.eye - cut.target).normalized();
      cut.clip_offset = cut.clip_normal.dot(0.5 * (lo + hi));
      vs.push_back(cut);
      nlohmann::json files = nlohmann::json::array();
      for (std::size_t i = 0; i < vs.size(); ++i) {
        const bool is_cut = i + 1 == vs.size();
        const Image a = render_mesh(cage, vs[i], cage_shading), b = render_mesh(naive_mesh, vs[i], naive_shading),
                    c = render_mesh(filtered, vs[i], filtered_shading);
        const std::string name = is_cut ? "cutaway.png" : "view_" + std::to_string(i) + ".png";
        write_image(fs::path(preview) / name,
                    side_by_side({a, b, c}, {"source cage", "naive transfer", "NCZ filtered (magenta: NCZ)"}));
        files.push_back(name);
      }
      rj["preview"] = {{"folder", preview}, {"images", files}};
    }
    rj["total_seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!report_path.empty()) tools::write_report(report_path, rj);
    if (!quiet) {
      std::fprintf(stderr,
                   "texturetransfer: %zu of %zu vertices textured; NCZ: %zu self hits, %zu cage misses, %zu excluded, "
                   "%zu culled in %zu of %zu segments (%.2f ms) -> %s\n",
                   r.count(NczReason::Valid), active, r.count(NczReason::SelfHit), r.count(NczReason::CageMiss),
                   r.count(NczReason::Excluded), r.count(NczReason::SegmentCulled),
                   static_cast<std::size_t>(std::count_if(r.segments.begin(), r.segments.end(),
                                                          [](const NczSegment& s) { return s.culled; })),
                   r.segments.size(), 1e3 * r.seconds.total, output.c_str());
    }
    return 0;
  });
}

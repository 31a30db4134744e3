// cageedit: scripted cage edits (translate, rotate, scale, bend, twist of a region), keeping the
// vertex order and faces so the result is a valid splatdeform --target.
#include <sd/core/cage/edit.h>
#include <sd/core/cage/region.h>
#include <sd/core/error.h>
#include <sd/core/mesh/io.h>

#include <cmath>
#include <cstdio>
#include <tuple>

#include "support/cli.h"
#include "support/paths.h"

namespace fs = std::filesystem;
using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{
      "Edit a cage by script: move the vertices of a region, keeping vertex order and faces.\n"
      "  cageedit cage.obj --op bend --region box:0.4,1.1,-1,2,3,1 --axis z --along 0.5,0.85,0 --center 0.45,1.15,0 "
      "--angle -50 -o edit.obj\n"
      "Regions (repeat --region to intersect): all, sphere:cx,cy,cz,r, box:x0,y0,z0,x1,y1,z1,\n"
      "plane:nx,ny,nz,d (n·v >= d), indices:3,8,12 (0-based) or indices:FILE."};
  std::string input, out, op, by = "0,0,0", axis = "z", along = "y", factor = "1", center, report_path, frame = "file",
                              euler;
  std::vector<std::string> regions;
  double angle = 0;
  bool quiet = false;
  app.add_option("cage", input, "cage mesh (OBJ, PLY, OFF)")->required()->check(CLI::ExistingFile);
  app.add_option("--op", op, "translate, rotate, scale, bend or twist")
      ->required()
      ->check(CLI::IsMember({"translate", "rotate", "scale", "bend", "twist"}));
  app.add_option("--region", regions, "vertices to move (default all); repeat to intersect");
  app.add_option("--by", by, "translate: offset x,y,z");
  app.add_option("--axis", axis, "rotate/bend/twist: axis x|y|z|-x|-y|-z or x,y,z");
  app.add_option("--angle", angle, "rotate/bend/twist: angle in degrees (bend/twist: at the far end of the region)");
  app.add_option("--euler", euler,
                 "rotate: Euler angles x,y,z in degrees, Rz(z)·Ry(y)·Rx(x) (SuperSplat's rotation fields), instead of "
                 "--axis/--angle");
  app.add_option(
         "--frame", frame,
         "the frame the numbers are typed in: file (the cage's own) or playcanvas (SuperSplat / splat-transform: "
         "the file's (-x, -y, z))")
      ->check(CLI::IsMember({"file", "ply", "playcanvas", "supersplat"}));
  app.add_option("--factor", factor, "scale: one factor or sx,sy,sz");
  app.add_option("--along", along, "bend: direction the bend grows along, from --center");
  app.add_option("--center", center, "pivot x,y,z (default: centroid of the region)");
  app.add_option("-o,--out", out, "edited cage (OBJ keeps the order for Blender and splatdeform)")->required();
  app.add_option("--report", report_path, "write a JSON report here");
  app.add_flag("-q,--quiet", quiet, "no summary line");
  return tools::run_tool("cageedit", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    paths.read("input cage", input);
    for (const auto& r : regions)
      if (std::error_code ec; r.rfind("indices:", 0) == 0 && fs::exists(r.substr(8), ec))
        paths.read("--region file", r.substr(8));
    paths.write("-o", out);
    paths.write("--report", report_path);
    paths.check();
    // Each op's own parameter is required, the others' refused (a silent no-op helps nobody).
    const bool rotates = op == "rotate" || op == "bend" || op == "twist";
    const std::string needs = op == "translate"                        ? "--by"
                              : op == "scale"                          ? "--factor"
                              : op == "rotate" && app.count("--euler") ? "--euler"
                                                                       : "--angle";
    if (app.count("--euler") && op != "rotate") throw InvalidInput("--euler does not apply to --op " + op);
    if (app.count("--euler") && (app.count("--angle") || app.count("--axis")))
      throw InvalidInput("give --euler or --axis/--angle, not both");
    if (app.count(needs) == 0)
      throw InvalidInput("--op " + op + " needs " + needs +
                         (needs == "--by"       ? " x,y,z"
                          : needs == "--factor" ? " F or sx,sy,sz"
                                                : " DEGREES"));
    for (const char* flag : {"--by", "--factor", "--angle", "--axis", "--along"}) {
      const std::string f = flag;
      const bool belongs =
          f == needs || (f == "--axis" && rotates && needs != "--euler") || (f == "--along" && op == "bend");
      if (!belongs && app.count(f) > 0) throw InvalidInput(f + " does not apply to --op " + op);
    }
    if (!std::isfinite(angle))
      throw InvalidInput("--angle " + std::to_string(angle) + ": not a finite number of degrees");
    const Mesh cage = tools::doing("reading " + input, [&] { return read_mesh(input); });
    // (A lattice exported by splatdeform --export-lattice has nodes and lines but no faces: its
    // nodes are edited all the same.)
    if (cage.V.rows() == 0) throw InvalidInput(input + ": no vertices");
    std::vector<bool> sel(static_cast<std::size_t>(cage.V.rows()), true);
    const EditFrame ef = parse_edit_frame(frame, "--frame");
    for (const auto& r : regions) {
      const std::vector<bool> s = select_region(cage, region_to_file(parse_region(r), ef));
      for (std::size_t i = 0; i < sel.size(); ++i) sel[i] = sel[i] && s[i];
    }
    CageEdit e;
    e.op = parse_edit_op(op);
    e.by = tools::parse_vec3(by, "--by");
    e.axis = tools::parse_vec3(axis, "--axis");
    e.along = tools::parse_vec3(along, "--along");
    e.factors = tools::parse_vec3(factor, "--factor", true);
    e.angle_deg = angle;
    if (!center.empty()) e.center = tools::parse_vec3(center, "--center");
    if (!euler.empty()) std::tie(e.axis, e.angle_deg) = euler_to_axis_angle(tools::parse_vec3(euler, "--euler"));
    const EditedCage result = edit_cage(cage, sel, edit_to_file(e, ef));
    const Mesh& edited = result.cage;
    const CageEditStats& st = result.stats;
    write_mesh(out, edited);
    if (!quiet)
      std::fprintf(stderr, "cageedit: %s moved %zu of %lld vertices (max %.4g) -> %s\n", op.c_str(), st.selected,
                   static_cast<long long>(cage.V.rows()), st.max_move, out.c_str());
    if (!report_path.empty())
      tools::write_report(report_path, {{"input", input},
                                        {"output", out},
                                        {"op", op},
                                        {"frame", ef == EditFrame::PlayCanvas ? "playcanvas" : "file"},
                                        {"regions", regions},
                                        {"selected", st.selected},
                                        {"vertices", cage.V.rows()},
                                        {"max_move", st.max_move},
                                        {"center", {st.center.x(), st.center.y(), st.center.z()}}});
    return 0;
  });
}

// cagefit: cages fitted to masks of scenes and fields, and its errors.
#include <sd/core/coords/nested.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/cage_deformer.h>
#include <sd/splat/camera.h>
#include <sd/splat/rasterizer.h>
#include <sd/splat/scene_io.h>

#include <Eigen/Geometry>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "fixtures.h"
#include "support/paths.h"
#include "tool_test.h"

using namespace sd;
namespace fs = std::filesystem;
using test::limb_scene;
using test::Run;
using test::run;

TEST_CASE("cagefit fits a cage to masks of a moved scene, and to one sketch; its errors", "[tools][fit]") {
  test::TempDir d;
  // A small scene in front of three cameras, its box cage, and masks of the scene deformed by the
  // box moved (a translation): what cagefit should give back.
  test::RandomSceneOptions so;
  so.count = 120, so.sh_degree = 0, so.spread = 0.08, so.depth_lo = 3.6, so.depth_hi = 4.4;
  so.log_scale_mean = -1.9, so.log_scale_sd = 0.2, so.seed = 9;
  Gaussians g = test::random_scene(so);
  g.opacity_logits.setConstant(4.0f);  // opaque, as a trained object's Gaussians: alpha near 1 inside its outline
  write_gaussians(d / "scene.ply", g);
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
  write_mesh(d / "cage.obj", cage);
  Mesh truth = cage;
  truth.V.rowwise() += Eigen::RowVector3d(0.06, -0.04, 0.05);
  Gaussians moved = g;
  CageDeformer def(cage);
  def.bind(moved);
  def.deform(truth, moved);
  std::vector<Camera> cams;
  fs::create_directories(d / "masks");
  int k = 0;
  for (double deg : {0.0, 40.0, -50.0}) {
    Camera c = test::front_camera(160, 144, 240);  // masks at 4× the fit's 40-pixel views
    const Eigen::Matrix3d R = Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
    c.set_pose(Eigen::Vector3d(0, 0, 4) - R * Eigen::Vector3d(0, 0, 4), R);
    c.name = "view" + std::to_string(k++);
    const RenderResult r = render(moved, c);
    Image m(c.width, c.height, 1);
    for (std::size_t p = 0; p < r.alpha.size(); ++p) m.data[p] = r.alpha[p] >= 0.5f ? 1.0f : 0.0f;
    write_image(d / "masks" / (c.name + ".png"), m);
    cams.push_back(c);
  }
  write_cameras_json(d / "cameras.json", cams);
  const std::string base = (d / "scene.ply").string() + " --cage " + (d / "cage.obj").string() + " --cameras " +
                           (d / "cameras.json").string();
  const test::ToolRun fit =
      run("cagefit " + base + " --masks " + (d / "masks").string() + " --resolution 40 -o " + (d / "fit.obj").string() +
              " --deformed " + (d / "fit.ply").string() + " --report " + (d / "fit.json").string() + " --render-dir " +
              (d / "sheets").string(),
          d.path());
  INFO(fit.err);
  REQUIRE(fit.code == 0);
  CHECK_THAT(fit.err, Catch::Contains("cagefit: level 1/1 (40 px), round 4/4, iteration 1,"));
  const Mesh fitted = read_mesh(d / "fit.obj");
  REQUIRE(fitted.V.rows() == cage.V.rows());
  CHECK(fitted.F == cage.F);
  // The scene is what the masks see (the cage's far corners are free to wander a little): the
  // fitted scene's centres against the moved ones, RMS, beside the rest scene's.
  const Gaussians fitted_scene = read_gaussians(d / "fit.ply");
  REQUIRE(fitted_scene.size() == g.size());
  auto rms = [&](const Gaussians& a) {
    return std::sqrt((a.means - moved.means).cast<double>().rowwise().squaredNorm().mean());
  };
  INFO("centres RMS to the truth: fitted " << rms(fitted_scene) << ", rest " << rms(g));
  CHECK(rms(fitted_scene) < 0.2 * rms(g));  // (0.013 against 0.088 here: a fifth of a fit pixel)
  const nlohmann::json rep = nlohmann::json::parse(test::read_bytes(d / "fit.json"));
  CHECK(rep["mean_iou_after"].get<double>() > rep["mean_iou_before"].get<double>());
  CHECK(rep["mean_iou_after"].get<double>() >= 0.97);
  CHECK(rep["views"].size() == 3);
  CHECK(rep["det_j_min"].get<double>() > 0.2);  // no fold, no flattening for a translation
  CHECK(rep["levels"].size() == 4);             // one level (the object is small), four rounds
  CHECK(rep["levels"][0]["rim_points"].get<int>() > 0);
  // Sheets: rest | mask | fitted per view, at least 256 pixels tall, three panels wide.
  REQUIRE(rep["sheets"].size() == 3);
  for (int v = 0; v < 3; ++v) {
    const Image sheet = read_image(d / "sheets" / ("sheet_view" + std::to_string(v) + ".png"));
    CHECK(sheet.height >= 256);
    CHECK(sheet.width >= 3 * 256);
  }
  // One sketch: the front view's mask alone.
  REQUIRE(run("cagefit " + base + " --sketch " + (d / "masks" / "view0.png").string() +
                  " --view view0 --resolution 40 -o " + (d / "sketch.obj").string() + " --quiet --report " +
                  (d / "sketch.json").string(),
              d.path())
              .code == 0);
  const nlohmann::json sk = nlohmann::json::parse(test::read_bytes(d / "sketch.json"));
  CHECK(sk["mode"] == "sketch");
  CHECK(sk["views"][0]["iou_after"].get<double>() >= 0.97);
  {  // The same through a nested-cage edit file: the cage as its inner cage, a larger outer box,
     // the fit's start an identity edit; the fitted edit file's scene is the truth's.
    auto vec = [](double x, double y, double z) { return nlohmann::json::array({x, y, z}); };
    const nlohmann::json e = {{"splatdeform_edit", 1},
                              {"scene", "scene.ply"},
                              {"edits",
                               {{{"inner", "cage.obj"},
                                 {"outer", {{"box", {vec(-2, -2, 2), vec(2, 2, 6)}}}},
                                 {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0, 0, 0)}}}}}},
                                 {"mode", "discrete"}}}}};
    write_file_atomic(d / "edit.json", e.dump());
    const test::ToolRun ef =
        run("cagefit " + (d / "scene.ply").string() + " --edit " + (d / "edit.json").string() + " --cameras " +
                (d / "cameras.json").string() + " --masks " + (d / "masks").string() + " --resolution 40 -o " +
                (d / "fitted_edit.json").string() + " --deformed " + (d / "fit_edit.ply").string() + " --report " +
                (d / "edit_rep.json").string() + " --quiet",
            d.path());
    INFO(ef.err);
    REQUIRE(ef.code == 0);
    const Gaussians via_edit = read_gaussians(d / "fit_edit.ply");
    INFO("centres RMS to the truth through the edit: " << rms(via_edit));
    CHECK(rms(via_edit) < 0.2 * rms(g));
    const nlohmann::json er = nlohmann::json::parse(test::read_bytes(d / "edit_rep.json"));
    CHECK(er["scene_kind"] == "splats");
    CHECK(er["mean_iou_after"].get<double>() >= 0.97);
    // The fitted edit file names the scene and its cages relative to itself, and splatdeform
    // applies it: the same scene as --deformed wrote.
    const nlohmann::json fe = nlohmann::json::parse(test::read_bytes(d / "fitted_edit.json"));
    CHECK(fe["scene"] == "scene.ply");
    CHECK(fe["edits"][0]["target"] == "fitted_edit.edit0.target.obj");
    CHECK(fe["edits"][0]["mode"] == "discrete");
    const test::ToolRun sd =
        run("splatdeform " + (d / "scene.ply").string() + " --edit " + (d / "fitted_edit.json").string() + " -o " +
                (d / "applied.ply").string() + " --quiet",
            d.path());
    INFO(sd.err);
    REQUIRE(sd.code == 0);
    CHECK((read_gaussians(d / "applied.ply").means - via_edit.means).cwiseAbs().maxCoeff() < 1e-5f);
  }
  // Errors, one line each, nothing written.
  auto fails = [&](const std::string& args, const std::string& says) {
    const test::ToolRun r = run("cagefit " + base + " " + args + " -o " + (d / "bad.obj").string(), d.path());
    INFO(args << " -> " << r.err);
    CHECK(r.code != 0);
    CHECK_THAT(r.err, Catch::Contains(says));
    CHECK(!fs::exists(d / "bad.obj"));
  };
  fails("", "give either --masks DIR or --sketch FILE --view NAME");
  fails("--masks " + (d / "masks").string() + " --sketch " + (d / "masks" / "view0.png").string() + " --view view0",
        "give either");
  fails("--sketch " + (d / "masks" / "view0.png").string(), "--sketch needs --view");
  fails("--sketch " + (d / "masks" / "view0.png").string() + " --view nope", "--view nope: no such camera");
  fs::create_directories(d / "few");
  fs::copy_file(d / "masks" / "view0.png", d / "few" / "view0.png");
  fails("--masks " + (d / "few").string(), "no mask for camera 'view1'");
  {  // an unreadable mask: named, nothing written
    fs::create_directories(d / "broken");
    for (const char* n : {"view0.png", "view1.png"}) fs::copy_file(d / "masks" / n, d / "broken" / n);
    std::FILE* f = std::fopen((d / "broken" / "view2.png").string().c_str(), "wb");
    std::fputs("not a png", f);
    std::fclose(f);
    fails("--masks " + (d / "broken").string(), "view2.png");
  }
  write_image(d / "empty.png", Image(160, 144, 1, 0.0f));
  fails("--sketch " + (d / "empty.png").string() + " --view view0", "mask of camera 'view0': empty");
  write_image(d / "full.png", Image(160, 144, 1, 1.0f));
  fails("--sketch " + (d / "full.png").string() + " --view view0", "mask of camera 'view0': full");
  fails("--masks " + (d / "masks").string() + " --fixed box:9,9,9,10,10,10x", "box");
  fails("--masks " + (d / "masks").string() + " --huber 0.1 --cauchy 0.1", "excludes");
  {  // an output onto an input (a mask) is refused before any work, the mask left as it was
    const std::string before = test::read_bytes(d / "masks" / "view2.png");
    const test::ToolRun r =
        run("cagefit " + base + " --masks " + (d / "masks").string() + " -o " + (d / "masks" / "view2.png").string(),
            d.path());
    CHECK(r.code != 0);
    CHECK_THAT(r.err, Catch::Contains("view2.png"));
    CHECK(test::read_bytes(d / "masks" / "view2.png") == before);
  }
  // splatrender --format mask writes the same masks from the same cameras.
  REQUIRE(run("splatrender " + (d / "scene.ply").string() + " --cameras " + (d / "cameras.json").string() +
                  " --format mask --out " + (d / "own").string() + " --quiet",
              d.path())
              .code == 0);
  const Image own = read_image(d / "own" / "view1.png");
  const RenderResult r1 = render(g, cams[1]);
  REQUIRE(own.width == cams[1].width);
  int differ = 0, inside = 0, grey = 0;
  for (std::size_t p = 0; p < r1.alpha.size(); ++p) {
    const float v = own.data[p * static_cast<std::size_t>(own.channels)];
    inside += v > 0.5f;
    differ += (v > 0.5f) != (r1.alpha[p] >= 0.5f);
    grey += v != 0.0f && v != 1.0f;
  }
  CHECK(differ == 0);
  CHECK(grey == 0);
  CHECK(inside > 500);
}

TEST_CASE("cagefit --edit fits the inner cage of an edit to masks of a radiance field; its errors",
          "[tools][fit][radiance]") {
  test::TempDir d;
  write_gaussians(d / "limb.ply", limb_scene());
  const std::string data = (d / "data").string();
  Run r =
      run("nerfdata " + (d / "limb.ply").string() + " -o " + data + " --train 16 --val 1 --test 4 --size 32 --quiet",
          d.path());
  REQUIRE(r.code == 0);
  r = run("nerftrain " + data + "/transforms_train.json -o " + (d / "m.ngp").string() +
              " --steps 300 --batch-rays 512 --levels 6 --log2-table 14 --march-steps 96 "
              "--box=-1.3,-0.6,-0.6,1.3,0.6,0.6 --quiet",
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  // The limb (a rod along x, radius 0.18) with its right end lifted: the inner box holds x > 0.35,
  // the outer box the whole limb and room around it, inside the field's scene box (content moved
  // out of it would not be drawn). The truth moves the end up by 0.12; the fit starts from an
  // identity edit (translate by 0).
  auto vec = [](double x, double y, double z) { return nlohmann::json::array({x, y, z}); };
  auto edit = [&](double lift) {
    return nlohmann::json{{"splatdeform_edit", 1},
                          {"scene", "m.ngp"},
                          {"edits",
                           {{{"name", "lift the end"},
                             {"inner", {{"box", {vec(0.35, -0.3, -0.3), vec(1.15, 0.3, 0.3)}}}},
                             {"outer", {{"box", {vec(-1.25, -0.55, -0.55), vec(1.25, 0.55, 0.55)}}}},
                             {"target", {{"ops", {{{"op", "translate"}, {"by", vec(0, lift, 0)}}}}}},
                             {"mode", "continuous"}}}},
                          {"render", {{"cameras", {{"orbit", 2}, {"width", 32}, {"height", 32}}}}}};
  };
  write_file_atomic(d / "truth.json", edit(0.12).dump());
  write_file_atomic(d / "start.json", edit(0).dump());
  // Masks of the edited field (its own renders through the warp) from the four test views at 64 px.
  std::vector<Camera> cams = read_camera_file(fs::path(data) / "transforms_test.json");
  for (Camera& c : cams) {
    const double s = 64.0 / c.width;
    c.width = 64, c.height = 64, c.fx *= s, c.fy *= s, c.cx *= s, c.cy *= s;
  }
  write_cameras_json(d / "cameras.json", cams);
  const NerfModel model = NerfModel::load(d / "m.ngp");
  const Mesh inner = box_mesh(Eigen::Vector3d(0.35, -0.3, -0.3), Eigen::Vector3d(1.15, 0.3, 0.3));
  const Mesh outer = box_mesh(Eigen::Vector3d(-1.25, -0.55, -0.55), Eigen::Vector3d(1.25, 0.55, 0.55));
  Eigen::MatrixX3d truth = inner.V;
  truth.col(1).array() += 0.12;
  std::vector<NestedCageMap> maps;
  maps.emplace_back(inner, truth, outer);
  const FieldWarp warp(std::move(maps));
  const OccupancyGrid occ = edited_occupancy(model, warp);
  fs::create_directories(d / "masks");
  const std::vector<std::string> names = tools::unique_frame_names(cams);
  double moved_pixels = 0;
  for (std::size_t v = 0; v < cams.size(); ++v) {
    const NerfModel::Render edited = model.render(cams[v], {0, 0, 0}, 0, &warp, &occ),
                            rest = model.render(cams[v], {0, 0, 0});
    Image m(cams[v].width, cams[v].height, 1);
    for (std::size_t p = 0; p < edited.alpha.size(); ++p) {
      m.data[p] = edited.alpha[p] >= 0.5f ? 1.0f : 0.0f;
      moved_pixels += (edited.alpha[p] >= 0.5f) != (rest.alpha[p] >= 0.5f);
    }
    write_image(d / "masks" / (names[v] + ".png"), m);
  }
  REQUIRE(moved_pixels > 20);  // the edit shows in the masks
  // nerfrender --format mask writes the rest field's own masks (to paint over): α ≥ ½, as here.
  r = run("nerfrender " + (d / "m.ngp").string() + " --cameras " + (d / "cameras.json").string() +
              " --format mask --out " + (d / "rest_masks").string() + " --quiet",
          d.path());
  REQUIRE(r.code == 0);
  {
    const Image own = read_image(d / "rest_masks" / (names[1] + ".png"));
    const NerfModel::Render rest = model.render(cams[1], {0, 0, 0});
    REQUIRE(own.width == cams[1].width);
    int differ = 0, inside = 0;
    for (std::size_t p = 0; p < rest.alpha.size(); ++p) {
      const bool in = own.data[p * static_cast<std::size_t>(own.channels)] > 0.5f;
      inside += in, differ += in != (rest.alpha[p] >= 0.5f);
    }
    CHECK(differ == 0);
    CHECK(inside > 50);
  }
  const std::string base = (d / "m.ngp").string() + " --edit " + (d / "start.json").string() + " --cameras " +
                           (d / "cameras.json").string() + " --masks " + (d / "masks").string() + " --resolution 64";
  r = run("cagefit " + base + " -o " + (d / "fit.json").string() + " --report " + (d / "rep.json").string() +
              " --render-dir " + (d / "sheets").string(),
          d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK_THAT(r.err, Catch::Contains("(the field's renders)"));
  const nlohmann::json rep = nlohmann::json::parse(test::read_bytes(d / "rep.json"));
  CHECK(rep["scene_kind"] == "radiance field");
  CHECK(rep["fitted_edit"] == "edits[0]");
  INFO(rep.dump(1));
  // The field's own renders through the fitted edit (not the Gaussians the fit worked on) match
  // the masks, far better than the start.
  CHECK(rep["mean_iou_after"].get<double>() >= 0.9);
  CHECK(rep["mean_iou_after"].get<double>() > rep["mean_iou_before"].get<double>() + 0.05);
  for (const auto& v : rep["views"]) CHECK(v.contains("gaussians_iou_after"));
  // The fitted target lifts the end: its mean vertex motion is the truth's within a fifth.
  const Mesh target = read_mesh(d / "fit.edit0.target.obj");
  REQUIRE(target.V.rows() == inner.V.rows());
  const Eigen::RowVector3d mean_move = (target.V - inner.V).colwise().mean();
  INFO("mean motion of the fitted inner cage " << mean_move);
  CHECK(std::abs(mean_move.y() - 0.12) < 0.025);
  CHECK(std::abs(mean_move.x()) < 0.03);
  // The fitted edit file is an edit nerfedit renders.
  r = run("nerfedit " + (d / "fit.json").string() + " -o " + (d / "render").string() + " --quiet", d.path());
  INFO(r.err);
  CHECK(r.code == 0);
  CHECK(fs::exists(d / "sheets" / ("sheet_" + names[0] + ".png")));
  // Errors, each before any work and with nothing written.
  auto fails = [&](const std::string& args, const std::string& says) {
    const test::ToolRun e = run("cagefit " + args, d.path());
    INFO(args << " -> " << e.err);
    CHECK(e.code != 0);
    CHECK_THAT(e.err, Catch::Contains(says));
    CHECK(!fs::exists(d / "bad.json"));
    CHECK(!fs::exists(d / "bad.obj"));
  };
  const std::string cm = " --cameras " + (d / "cameras.json").string() + " --masks " + (d / "masks").string();
  fails((d / "m.ngp").string() + cm + " --cage " + (d / "fit.edit0.inner.obj").string() + " -o " +
            (d / "bad.obj").string(),
        "a radiance field is fitted through a nested-cage edit");
  fails(base + " -o " + (d / "bad.obj").string(), "with --edit the output is the fitted edit file (.json)");
  fails(base + " --deformed " + (d / "x.ply").string() + " -o " + (d / "bad.json").string(),
        "--deformed writes a splat scene");
  fails(base + " --cage " + (d / "fit.edit0.inner.obj").string() + " -o " + (d / "bad.json").string(),
        "give either --cage FILE or --edit FILE");
  // The fitted edit refits (its cages are files now), under another name; an output whose cage
  // files would replace the edit file's own cages is refused before any work.
  r = run("cagefit " + (d / "m.ngp").string() + " --edit " + (d / "fit.json").string() + cm + " --resolution 64 -o " +
              (d / "fit2.json").string() + " --quiet --iterations 4 --rounds 1",
          d.path());
  CHECK(r.code == 0);
  const std::string target_before = test::read_bytes(d / "fit.edit0.target.obj");
  r = run("cagefit " + (d / "m.ngp").string() + " --edit " + (d / "fit.json").string() + cm + " -o " +
              (d / "fit.json").string() + " --quiet",
          d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("fit.json"));
  CHECK(test::read_bytes(d / "fit.edit0.target.obj") == target_before);
}

// splatdeform --html: the offline before/after page. Its content is checked directly; where
// node, the npm packages (scripts/install-deps.sh --with-node-tools) and Debian's chromium are
// installed (else the test is reported skipped), a real headless browser opens it from file://
// (tests/html/check_page.cjs) and the 3D views must draw, with no console or page errors and no network request.
#include <sd/core/image/image.h>
#include <sd/core/mesh/io.h>
#include <sd/core/mesh/mesh.h>
#include <sd/splat/scene_io.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "fixtures.h"

using namespace sd;
namespace fs = std::filesystem;

namespace {
std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}
// The page of a sheared box cage over a small random scene: writes the inputs into `d`, runs
// splatdeform --render-dir --html d/page.html --report d/r.json and returns the run; `base` is
// the command without --html.
test::ToolRun write_page(const test::TempDir& d, std::string& base) {
  test::RandomSceneOptions o;
  o.count = 1500;
  o.sh_degree = 0;
  o.depth_lo = 3.5, o.depth_hi = 4.5, o.spread = 0.12;
  o.log_scale_mean = -3.5;
  write_gaussians(d / "s.ply", test::random_scene(o));
  const Mesh cage = box_mesh(Eigen::Vector3d(-1, -1, 3), Eigen::Vector3d(1, 1, 5));
  Mesh target = cage;
  target.V.col(0).array() += 0.3 * (target.V.col(1).array() + 1);  // a shear
  write_mesh(d / "c.obj", cage);
  write_mesh(d / "t.obj", target);
  base = "splatdeform " + (d / "s.ply").string() + " --cage " + (d / "c.obj").string() + " --target " +
         (d / "t.obj").string() + " -o " + (d / "out.ply").string() + " --render-dir " + (d / "rd").string() +
         " --orbit 2 --width 96 --height 96 ";
  return test::run_tool(base + "--html " + (d / "page.html").string() + " --report " + (d / "r.json").string(),
                        d.path());
}
}  // namespace

TEST_CASE("splatdeform --html writes one offline page: sliders, figures, both scenes and the cage in 3D",
          "[tools][html]") {
  test::TempDir d;
  std::string base;
  test::ToolRun r = write_page(d, base);
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string page = test::read_bytes(d / "page.html");
  CHECK(page.rfind("<!DOCTYPE html>", 0) == 0);
  CHECK(count(page, "class=\"sd-compare\"") == 2);  // one slider per rendered view
  CHECK(count(page, "src=\"data:image/png;base64,") == 4);
  CHECK(page.find("<td>det_j.min</td>") != std::string::npos);  // the report's figures
  // Nothing loaded from elsewhere: no external script, stylesheet or image (the browser check
  // below also refuses every network request).
  CHECK(page.find("<script src") == std::string::npos);
  CHECK(page.find("<link") == std::string::npos);
  CHECK(page.find("src=\"http") == std::string::npos);
  // The data block: the box cage's 18 edges (12 sides and 6 diagonals) on both sides, the camera.
  const std::string open = "<script type=\"application/json\" id=\"sd-data\">";
  const std::size_t a = page.find(open);
  REQUIRE(a != std::string::npos);
  const std::size_t b = page.find("</script>", a);
  const nlohmann::json data = nlohmann::json::parse(page.substr(a + open.size(), b - a - open.size()));
  const bool bundled = page.find("id=\"sd-scene-before\"") != std::string::npos;
  if (bundled) {
    CHECK(data["cages"]["before"]["edges"].size() == 18);
    CHECK(data["cages"]["after"]["vertices"][7][0].get<double>() == Approx(1.6));
    CHECK(data["camera"]["position"].size() == 3);
    CHECK(data["stride"] == 1);
    CHECK(r.err.find("before/after page") != std::string::npos);
  } else {
    WARN("the viewer bundle is not installed: the page has no 3D view (scripts/install-deps.sh --with-node-tools)");
    CHECK(r.err.find("no 3D view in the page") != std::string::npos);
  }

  // Without a viewer the page keeps its images and figures and says how to get the 3D view.
  ::setenv("SD_VIEWER_BUNDLE", "/nonexistent", 1);
  r = test::run_tool(base + "--html " + (d / "plain.html").string(), d.path());
  ::unsetenv("SD_VIEWER_BUNDLE");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string plain = test::read_bytes(d / "plain.html");
  CHECK(plain.find("id=\"sd-scene-before\"") == std::string::npos);
  CHECK(plain.find("--with-node-tools") != std::string::npos);
  CHECK(count(plain, "class=\"sd-compare\"") == 2);
  CHECK_THAT(r.err, Catch::Contains("no 3D view in the page"));
  // Refusals.
  r = test::run_tool("splatdeform " + (d / "s.ply").string() + " --cage " + (d / "c.obj").string() + " --target " +
                         (d / "t.obj").string() + " -o " + (d / "x.ply").string() + " --html " +
                         (d / "x.html").string(),
                     d.path());
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("--html shows the before/after renders: give --render-dir DIR"));
  CHECK(!fs::exists(d / "x.ply"));
}

TEST_CASE("the --html page opens offline in a real headless browser and its 3D views draw",
          "[tools][html][chromium][peer]") {
  const fs::path tools = fs::path(SD_SOURCE_DIR) / ".node-tools" / "node_modules";
  if (!fs::exists(tools / "playwright-core") ||
      !fs::exists(fs::path(SD_SOURCE_DIR) / ".node-tools" / "viewer.bundle.js") ||
      std::system("chromium --version > /dev/null 2>&1") != 0)
    return test::skip(
        "the browser check needs the npm packages and chromium (scripts/install-deps.sh --with-node-tools "
        "--with-chromium)");
  test::TempDir d;
  std::string base;
  const test::ToolRun r = write_page(d, base);
  INFO(r.err);
  REQUIRE(r.code == 0);
  REQUIRE(test::read_bytes(d / "page.html").find("id=\"sd-scene-before\"") != std::string::npos);
  const std::string cmd = "NODE_PATH=" + tools.string() + " node " +
                          (fs::path(SD_SOURCE_DIR) / "tests/html/check_page.cjs").string() + " " +
                          (d / "page.html").string() + " " + (d / "shot.png").string() + " > " +
                          (d / "check.json").string() + " 2> " + (d / "check.err").string();
  const int rc = std::system(cmd.c_str());
  INFO(test::read_bytes(d / "check.err"));
  INFO(test::read_bytes(d / "check.json"));
  REQUIRE(rc == 0);
  const nlohmann::json res = nlohmann::json::parse(test::read_bytes(d / "check.json"));
  CHECK(res["status"] == "drawn");
  CHECK(res["console_errors"].empty());
  CHECK(res["page_errors"].empty());
  CHECK(res["requests"].empty());
  // The screenshot: the two 3D views hold coloured (non-white, non-grey) pixels.
  const Image shot = read_image(d / "shot.png");
  std::size_t coloured = 0;
  for (int y = 0; y < shot.height; ++y)
    for (int x = 0; x < shot.width; ++x) {
      const float r0 = shot.at(x, y, 0), g0 = shot.at(x, y, 1), b0 = shot.at(x, y, 2);
      coloured += std::max({r0, g0, b0}) - std::min({r0, g0, b0}) > 0.15f;
    }
  CHECK(coloured > 2000);
}

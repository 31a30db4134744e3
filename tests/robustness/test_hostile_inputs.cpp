// The robustness campaign, part two (issue "nothing wrong, nothing hung, nothing lost"): devices,
// FIFOs and folders named as inputs, size claims that would cost memory before they are checked,
// names from files that would become paths they should not, and the smaller faults the outside
// probe found. Each case is a real tool run that must end in bounded time (and, where the input
// lied about sizes, bounded memory) with one line naming the file, a non-zero exit, nothing
// written and no temporary left. The crafted SOG inputs are kept in tests/data/hostile
// (make_hostile.py says how they were made); the others are made here.
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/image/image.h>
#include <sd/core/mesh/implicit.h>
#include <sd/core/mesh/io.h>
#include <sd/core/rng.h>
#include <sd/splat/scene_io.h>
#include <sys/mount.h>
#include <sys/stat.h>

#include <cstdio>
#include <fstream>

#include "campaign.h"

using namespace sd;
using namespace campaign;
namespace fs = std::filesystem;

namespace {

const fs::path kHostile = fs::path(SD_SOURCE_DIR) / "tests" / "data" / "hostile";

// A workspace with good inputs: a ball cage and its moved copy, a scene inside it, an image, one
// camera and its mask, a textured cage.
struct Workspace {
  test::TempDir d;
  std::string D = d.path().string() + "/";
  Workspace() {
    const Mesh ball = mesh_implicit([](const Eigen::Vector3d& p) { return p.norm() - 0.8; },
                                    Eigen::Vector3d::Constant(-1), Eigen::Vector3d::Constant(1), 0.3);
    write_mesh(d / "cage.obj", ball);
    Mesh moved = ball;
    moved.V.col(0).array() += 0.1;
    write_mesh(d / "edit.obj", moved);
    Rng rng(5);
    Gaussians g = test::random_gaussians(80, 1, rng);
    g.means *= 0.3f;
    write_gaussians(d / "scene.ply", g);
    write_image(d / "a.png", Image(8, 8, 3, 0.5f));
    test::write_text(d / "cams.json", camera("v"));
    fs::create_directories(d / "masks");
    Image mask(32, 32, 1, 0.0f);
    for (int y = 8; y < 24; ++y)
      for (int x = 8; x < 24; ++x) mask.at(x, y, 0) = 1.0f;
    write_image(d / "masks" / "v.png", mask);
    fs::create_symlink("/dev/zero", d / "zero.json");
    fs::create_symlink("/dev/zero", d / "zero.obj");
    fs::create_symlink("/dev/zero", d / "zero.csv");
    fs::create_symlink("/dev/zero", d / "zero.png");
    fs::create_directories(d / "folder.ply");
    fs::create_directories(d / "folder.json");
    REQUIRE(::mkfifo((d / "fifo.json").c_str(), 0600) == 0);
  }
  static std::string camera(const std::string& name, int width = 32, int height = 32) {
    return R"([{"id": 0, "img_name": ")" + name + R"(", "width": )" + std::to_string(width) + R"(, "height": )" +
           std::to_string(height) + R"(, "position": [0, 0, -3], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
             "fx": 40, "fy": 40}])";
  }
  fs::path operator/(const std::string& p) const { return d / p; }
};

std::string edit_json(const std::string& extra_target = R"({"ops": [{"op": "translate", "by": [0.1, 0, 0]}]})") {
  return R"({"splatdeform_edit": 1, "scene": "scene.ply", "edits": [{"inner": "cage.obj",
    "outer": {"box": [[-1.5,-1.5,-1.5],[1.5,1.5,1.5]]}, "target": )" +
         extra_target + "}]}";
}

// A PNG file is whole when it ends with its IEND chunk.
bool whole_png(const fs::path& p) {
  const std::string b = test::read_bytes(p);
  return b.size() > 12 && b.compare(b.size() - 8, 4, "IEND") == 0;
}

}  // namespace

TEST_CASE("devices, FIFOs and folders named as inputs are refused at once, with one line",
          "[tools][robustness][hostile]") {
  Workspace w;
  const std::string D = w.D;
  test::write_text(w / "zero_mtl.obj", "mtllib /dev/zero\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n");
  test::write_text(w / "kd.mtl", "newmtl m\nmap_Kd /dev/zero\n");
  test::write_text(w / "zero_kd.obj", "mtllib kd.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n");
  fs::create_directories(w / "zmasks");
  fs::create_symlink("/dev/zero", w / "zmasks" / "v.png");
  const std::string deform =
      "splatdeform " + D + "scene.ply --cage " + D + "cage.obj --target " + D + "edit.obj -o " + D + "out.ply --quiet";
  const std::string not_regular = "is not a regular file (a character device)";
  const std::vector<Case> cases = {
      {"splatrender /dev/zero --orbit 1 --out " + D + "r --quiet", {"/dev/zero", not_regular}, {"r"}},
      {"splatrender " + D + "folder.ply --orbit 1 --out " + D + "r --quiet", {"folder.ply", "is a directory"}, {"r"}},
      {"splatrender " + D + "scene.ply --cameras " + D + "zero.json --out " + D + "r --quiet",
       {"zero.json", not_regular},
       {"r"}},
      {"splatrender " + D + "scene.ply --cameras " + D + "fifo.json --out " + D + "r --quiet",
       {"fifo.json", "is not a regular file (a FIFO)"},
       {"r"}},
      {"splatdeform " + D + "scene.ply --cage " + D + "zero.obj --target " + D + "edit.obj -o " + D + "out.ply --quiet",
       {"zero.obj", not_regular},
       {"out.ply"}},
      {"splatdeform --edit " + D + "zero.json -o " + D + "out.ply --quiet", {"zero.json", not_regular}, {"out.ply"}},
      {"splatdeform --edit " + D + "fifo.json -o " + D + "out.ply --quiet", {"fifo.json", "a FIFO"}, {"out.ply"}},
      {"nerfedit " + D + "zero.json -o " + D + "ne --quiet", {"zero.json", not_regular}, {"ne"}},
      {"cagebuild " + D + "cage.obj --vertices 20 --region indices:" + D + "zero.csv -o " + D + "c.obj --quiet",
       {"zero.csv", not_regular},
       {"c.obj"}},
      {"cagetransfer --cage " + D + "cage.obj --signal " + D + "zero.csv --target " + D + "edit.obj -o " + D +
           "t.ply --quiet",
       {"zero.csv", not_regular},
       {"t.ply"}},
      {"splatsheet " + D + "zero.png " + D + "a.png -o " + D + "sheet.png", {"zero.png", not_regular}, {"sheet.png"}},
      {"cagefit " + D + "scene.ply --cage " + D + "cage.obj --cameras " + D + "cams.json --masks " + D + "zmasks -o " +
           D + "fit.obj --quiet",
       {"v.png", not_regular},
       {"fit.obj"}},
      {"texturetransfer --cage " + D + "zero_mtl.obj --target " + D + "edit.obj -o " + D + "tt.obj --quiet",
       {"/dev/zero", not_regular},
       {"tt.obj"}},
      {"texturetransfer --cage " + D + "zero_kd.obj --target " + D + "edit.obj -o " + D + "tt.obj --quiet",
       {"/dev/zero", not_regular},
       {"tt.obj"}},
      {"makescene " + D + "zero.json -o " + D + "m.ply --quiet", {"zero.json", not_regular}, {"m.ply"}},
  };
  run_cases(w.d, cases);
}

TEST_CASE("size claims cost no memory before they are checked; an enormous scene is refused up front",
          "[tools][robustness][hostile]") {
  Workspace w;
  const std::string D = w.D;
  // SPZ v4, 1 MiB: a header claiming 116M Gaussians (as many as 1 MiB may hold at deflate's
  // ratio), a table of contents agreeing with it, and streams of garbage after a valid zstd frame
  // header without a content size. Before: 1 GB allocated and zero-filled before zstd failed.
  {
    std::vector<unsigned char> b;
    auto put32 = [&](std::uint32_t v) {
      for (int k = 0; k < 4; ++k) b.push_back(static_cast<unsigned char>(v >> (8 * k)));
    };
    const std::uint64_t n = 116000000, file = 1 << 20;
    put32(0x5053474e), put32(4), put32(static_cast<std::uint32_t>(n));
    b.insert(b.end(), {0, 12, 0, 5});  // SH degree 0, 12 fractional bits, no flags, 5 streams
    put32(32);                         // the table of contents
    b.resize(32, 0);
    const std::uint64_t usize[5] = {9 * n, n, 3 * n, 3 * n, 4 * n};
    const std::uint64_t each = (file - 32 - 5 * 16) / 5;
    for (int k = 0; k < 5; ++k)
      put32(static_cast<std::uint32_t>(each)), put32(0), put32(static_cast<std::uint32_t>(usize[k])),
          put32(static_cast<std::uint32_t>(usize[k] >> 32));
    std::uint32_t lcg = 12345;
    for (int k = 0; k < 5; ++k) {
      const std::size_t start = b.size();
      b.insert(b.end(), {0x28, 0xb5, 0x2f, 0xfd, 0x00, 0x58});  // zstd magic, no content size, 2 MiB window
      while (b.size() < start + each) b.push_back(static_cast<unsigned char>((lcg = lcg * 1103515245u + 12345u) >> 24));
    }
    std::ofstream(w / "claims.spz", std::ios::binary)
        .write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
  }
  // A compressed PLY (splat-transform's) whose header claims 2 billion packed vertices.
  {
    std::string ply = test::read_bytes(fs::path(SD_SOURCE_DIR) / "tests/data/formats/source.compressed.ply");
    const auto at = ply.find("element vertex 520\n");
    REQUIRE(at != std::string::npos);
    ply.replace(at, 19, "element vertex 2000000000\n");
    test::write_text(w / "claims.compressed.ply", ply);
  }
  const long kBound = 64 * 1024;  // KiB: the issue's bound on peak resident memory
  std::vector<Case> cases = {
      {"splatrender " + D + "claims.spz --orbit 1 --out " + D + "r --quiet", {"claims.spz"}, {"r"}, 1, kBound},
      {"splatrender " + D + "claims.compressed.ply --orbit 1 --out " + D + "r --quiet",
       {"claims.compressed.ply"},
       {"r"},
       1,
       kBound},
      {"splatrender " + (kHostile / "claims_2gib_meta.sog").string() + " --orbit 1 --out " + D + "r --quiet",
       {"claims_2gib_meta.sog", "'meta.json' is implausibly large"},
       {"r"},
       1,
       kBound},
      {"splatrender " + (kHostile / "claims_2gib_image.sog").string() + " --orbit 1 --out " + D + "r --quiet",
       {"claims_2gib_image.sog", "'means_l.webp' claims 2147483646 bytes from", "more than its compression can give"},
       {"r"},
       1,
       kBound},
  };
  run_cases(w.d, cases);
  // A valid-looking SOG of 2^28 Gaussians over five 16384² images (2.2 KB zipped): refused against
  // the memory available (here a 4 GB address-space limit), both sizes in the message, before any
  // image decodes.
  const BoundedRun r =
      run_bounded("splatrender " + (kHostile / "enormous.sog").string() + " --orbit 1 --out " + D + "r --quiet",
                  w.d.path(), 60, 4000000);
  INFO(r.err);
  CHECK(r.code == 1);
  CHECK(r.err.find("enormous.sog: a scene of 268435456 Gaussians: needs about 19.0 GiB, more than the ") !=
        std::string::npos);
  CHECK(r.err.find(" GiB of memory available") != std::string::npos);
  CHECK(r.peak_rss_kb < kBound);
  CHECK_FALSE(fs::exists(w / "r"));
}

TEST_CASE("names from files never become paths they should not; echoed input is capped",
          "[tools][robustness][hostile]") {
  Workspace w;
  const std::string D = w.D;
  fs::create_directories(w / "n3" / "out");
  test::write_text(w / "n3" / "out" / ".bashrc", "the user's own");
  test::write_text(w / "nul.json", Workspace::camera(".bashrc\\u0000"));
  test::write_text(w / "dot.json", Workspace::camera(".bashrc"));
  test::write_text(w / "ctrl.json", Workspace::camera("a\\u001bb"));
  // An edit file naming "scene.ply\u0000.other": before, the path was cut at the NUL.
  test::write_text(w / "nul_edit.json", R"({"splatdeform_edit": 1, "scene": "scene.ply\u0000.other", "edits": []})");
  // 15,000 vertex indices inline (about 105 KB; one argument may hold 128 KiB): a list, not a file
  // name; the message is capped.
  std::string list;
  for (int k = 0; k < 15000; ++k) {
    if (k) list += ',';
    list += std::to_string(100000 + k);
  }
  const std::vector<Case> cases = {
      {"splatrender " + D + "scene.ply --cameras " + D + "nul.json --out " + D + "n3/out --quiet",
       {"nul.json", "camera 0", "NUL or control character"},
       {}},
      {"splatrender " + D + "scene.ply --cameras " + D + "ctrl.json --out " + D + "n3/out --quiet",
       {"ctrl.json", "camera 0", "a?b"},
       {}},
      {"splatrender " + D + "scene.ply --cameras " + D + "dot.json --out " + D + "n3/out --quiet",
       {"camera 0", "'.bashrc'", "hidden file"},
       {}},
      {"splatdeform --edit " + D + "nul_edit.json -o " + D + "out.ply --quiet",
       {"nul_edit.json", "scene: 'scene.ply?.other' holds a NUL or control character"},
       {"out.ply"}},
      {"cagebuild " + D + "cage.obj --vertices 20 --region indices:" + list + " -o " + D + "c.obj --quiet",
       {"100000", "characters)"},
       {"c.obj"}},
  };
  run_cases(w.d, cases);
  CHECK(test::read_bytes(w / "n3" / "out" / ".bashrc") == "the user's own");
  // The capped echo: the whole line stays short.
  const BoundedRun r = run_bounded(cases.back().args, w.d.path());
  CHECK(r.err.size() < 600);
  CHECK(r.err.find("File name too long") == std::string::npos);
}

TEST_CASE("JSON inputs: repeated keys refused; edit files bounded, their indices files found beside them",
          "[tools][robustness][hostile]") {
  Workspace w;
  const std::string D = w.D;
  test::write_text(w / "dup_edit.json", R"({"splatdeform_edit": 1, "scene": "scene.ply", "scene": "other.ply",
    "edits": []})");
  test::write_text(w / "dup_cams.json", R"([{"id": 0, "img_name": "v", "width": 32, "width": 64, "height": 32,
    "position": [0, 0, -3], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "fx": 40, "fy": 40}])");
  std::string many = R"({"splatdeform_edit": 1, "scene": "scene.ply", "edits": [)";
  for (int k = 0; k < 20000; ++k)
    many += std::string(k ? "," : "") + R"({"inner": "cage.obj", "outer": {"box": [[-1.5,-1.5,-1.5],[1.5,1.5,1.5]]},
      "target": {"ops": [{"op": "translate", "by": [0.1, 0, 0]}]}})";
  test::write_text(w / "many.json", many + "]}");
  const std::vector<Case> cases = {
      {"splatdeform --edit " + D + "dup_edit.json -o " + D + "out.ply --quiet",
       {"dup_edit.json", "duplicate key 'scene' in the object at /"},
       {"out.ply"}},
      {"splatrender " + D + "scene.ply --cameras " + D + "dup_cams.json --out " + D + "r --quiet",
       {"dup_cams.json", "duplicate key 'width' in the object at /0"},
       {"r"}},
      {"splatdeform --edit " + D + "many.json -o " + D + "out.ply --quiet",
       {"many.json", "holds 20000 edits, more than the 256"},
       {"out.ply"}},
  };
  run_cases(w.d, cases);

  // indices:FILE in an edit file is read from the edit file's folder, wherever the tool runs.
  fs::create_directories(w / "edits");
  fs::copy_file(w / "cage.obj", w / "edits" / "cage.obj");
  fs::copy_file(w / "scene.ply", w / "edits" / "scene.ply");
  const Mesh cage = read_mesh(w / "cage.obj");
  std::string top;
  for (Eigen::Index v = 0; v < cage.V.rows(); ++v)
    if (cage.V(v, 1) > 0.3) top += std::to_string(v) + "\n";
  test::write_text(w / "edits" / "top.txt", top);
  test::write_text(w / "edits" / "e.json",
                   edit_json(R"({"ops": [{"op": "translate", "by": [0, 0.1, 0], "region": "indices:top.txt"}]})"));
  const test::ToolRun ok =
      test::run_tool("splatdeform --edit " + D + "edits/e.json -o " + D + "edits/out.ply --quiet", "/");
  INFO(ok.err);
  CHECK(ok.code == 0);
  CHECK(fs::exists(w / "edits" / "out.ply"));
}

TEST_CASE("checks run before the first output: a render that cannot fit, a report of a non-UTF-8 name",
          "[tools][robustness][hostile]") {
  Workspace w;
  const std::string D = w.D;
  test::write_text(w / "big.json", edit_json().substr(0, edit_json().size() - 1) +
                                       R"(, "render": {"cameras": {"orbit": 1, "width": 16384, "height": 16384}}})");
  const std::vector<Case> cases = {
      {"splatdeform --edit " + D + "big.json -o " + D + "out.ply --render-dir " + D + "rd --quiet",
       {"big.json", "16384x16384", "GiB"},
       {"out.ply", "rd"},
       1,
       0,
       4000000},  // a 4 GB address space, as on a small machine
  };
  run_cases(w.d, cases);
  // A scene whose name is not UTF-8: the report is written (the name with U+FFFD in it), after
  // the scene, and the run succeeds.
  const std::string odd = D + "sc\xff" + "ene.ply";
  fs::copy_file(w / "scene.ply", odd);
  const test::ToolRun r = test::run_tool("splatdeform '" + odd + "' --cage " + D + "cage.obj --target " + D +
                                             "edit.obj -o " + D + "o.ply --report " + D + "r.json --quiet",
                                         w.d.path());
  INFO(r.err);
  CHECK(r.code == 0);
  REQUIRE(fs::exists(w / "r.json"));
  const std::string report = test::read_bytes(w / "r.json");
  CHECK(report.find("sc\xef\xbf\xbd"
                    "ene.ply") != std::string::npos);
}

TEST_CASE("a mask of another shape than its camera is refused; a signal's names are written once each",
          "[tools][robustness][hostile]") {
  Workspace w;
  const std::string D = w.D;
  fs::create_directories(w / "wide");
  write_image(w / "wide" / "v.png", Image(64, 32, 1, 1.0f));
  // A signal with columns 'x' and 'signal_x': the cage's PLY already has x, so the first becomes
  // signal_x, which the second holds; before, both were written as signal_x, which the tool's own
  // reader then refused.
  const Mesh cage = read_mesh(w / "cage.obj");
  std::string csv = "x,signal_x\n";
  for (Eigen::Index v = 0; v < cage.V.rows(); ++v) csv += std::to_string(cage.V(v, 0)) + ",1\n";
  test::write_text(w / "sig.csv", csv);
  test::write_text(w / "dupnames.csv", "a,a\n1,2\n");
  const std::vector<Case> cases = {
      {"cagefit " + D + "scene.ply --cage " + D + "cage.obj --cameras " + D + "cams.json --masks " + D + "wide -o " +
           D + "fit.obj --quiet",
       {"v.png", "64x32", "32x32", "another aspect ratio"},
       {"fit.obj"}},
      {"cagetransfer --cage " + D + "cage.obj --signal " + D + "dupnames.csv --target " + D + "edit.obj -o " + D +
           "t.ply --quiet",
       {"dupnames.csv", "column name 'a' appears twice"},
       {"t.ply"}},
  };
  run_cases(w.d, cases);
  const test::ToolRun r = test::run_tool("cagetransfer --cage " + D + "cage.obj --signal " + D + "sig.csv --target " +
                                             D + "edit.obj -o " + D + "t.ply --quiet",
                                         w.d.path());
  INFO(r.err);
  REQUIRE(r.code == 0);
  VertexAttributes a;
  read_ply_mesh(w / "t.ply", a);
  CHECK(std::count(a.names.begin(), a.names.end(), "signal_x") == 1);
  CHECK(std::count(a.names.begin(), a.names.end(), "signal_x_2") == 1);
  // And it reads back as a signal of two columns.
  const test::ToolRun back = test::run_tool("cagetransfer --cage " + D + "edit.obj --signal " + D + "t.ply --target " +
                                                D + "cage.obj -o " + D + "t2.ply --quiet",
                                            w.d.path());
  INFO(back.err);
  CHECK(back.code == 0);
}

TEST_CASE("a full disk fails the run naming the file, and leaves no cut file: PLY, SPZ, PNG, EXR, JSON, OBJ",
          "[tools][robustness][hostile][disk]") {
  Workspace w;
  const std::string D = w.D;
  const fs::path full = w / "full";
  fs::create_directories(full);
  if (::geteuid() != 0 || ::mount("tmpfs", full.c_str(), "tmpfs", 0, "size=64k") != 0)
    return test::skip("a small tmpfs needs root (mount -t tmpfs)");
  struct Unmount {
    fs::path p;
    ~Unmount() { ::umount2(p.c_str(), MNT_DETACH); }
  } unmount{full};
  const std::string F = full.string() + "/";
  // Several frames where one fits: the first PNG is whole, the run fails at the next, naming it.
  {
    const BoundedRun r = run_bounded(
        "splatrender " + D + "scene.ply --orbit 8 --width 200 --height 200 --out " + F + "frames", w.d.path());
    INFO(r.err);
    CHECK(r.code == 1);
    CHECK(r.err.find("write failed") != std::string::npos);
    for (const auto& e : fs::directory_iterator(full / "frames")) {
      INFO(e.path());
      if (e.path().extension() == ".png") CHECK(whole_png(e.path()));
    }
    CHECK(temp_files(full).empty());
    fs::remove_all(full / "frames");
  }
  // Fill the disk: then every output is refused by its first write.
  {
    std::ofstream filler(full / "filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), static_cast<std::streamsize>(block.size()))) {
    }
  }
  const std::vector<std::pair<std::string, std::string>> runs = {
      {"splatdeform " + D + "scene.ply --cage " + D + "cage.obj --target " + D + "edit.obj -o " + F + "o.ply --quiet",
       "o.ply"},
      {"splatdeform " + D + "scene.ply --cage " + D + "cage.obj --target " + D + "edit.obj -o " + F + "o.spz --quiet",
       "o.spz"},
      {"splatrender " + D + "scene.ply --orbit 1 --width 64 --height 64 --out " + F + "png --quiet",
       "png/orbit_000.png"},
      {"splatrender " + D + "scene.ply --orbit 1 --width 64 --height 64 --format exr --out " + F + "exr --quiet",
       "exr/orbit_000.exr"},
      {"cageedit " + D + "cage.obj --op translate --by 1,0,0 -o " + F + "e.obj --quiet", "e.obj"},
      {"cageedit " + D + "cage.obj --op translate --by 1,0,0 -o " + D + "e.obj --report " + F + "r.json --quiet",
       "r.json"},
  };
  for (const auto& [args, out] : runs) {
    INFO(args);
    const BoundedRun r = run_bounded(args, w.d.path());
    INFO(r.err);
    CHECK(r.code == 1);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(r.err.find(out.substr(out.find('/') + 1)) != std::string::npos);
    CHECK_FALSE(fs::exists(full / out));
    CHECK(temp_files(full).empty());
  }
}

#include "support/html_report.h"

#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/splat/scene_io.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace sd::tools {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string base64(const unsigned char* p, std::size_t n) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const unsigned v = p[i] << 16 | (i + 1 < n ? p[i + 1] << 8 : 0) | (i + 2 < n ? p[i + 2] : 0);
    out += k[v >> 18 & 63];
    out += k[v >> 12 & 63];
    out += i + 1 < n ? k[v >> 6 & 63] : '=';
    out += i + 2 < n ? k[v & 63] : '=';
  }
  return out;
}

std::string file_base64(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw IoError(p.string() + ": cannot read the image for the page");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return base64(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size());
}

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else if (c == '"')
      out += "&quot;";
    else
      out += c;
  }
  return out;
}

// JSON inside <script>: "</" could close the element.
std::string script_json(const json& j) {
  std::string s = j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    out += s[i];
    if (s[i] == '<' && i + 1 < s.size() && s[i + 1] == '/') out += "\\";
  }
  return out;
}

// The report's figures as rows "a.b.c  value" (scalars only; long lists left out).
void figure_rows(const json& j, const std::string& prefix, std::ostringstream& o, int depth) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object() && depth < 3)
      figure_rows(*it, key, o, depth + 1);
    else if (it->is_primitive())
      o << "<tr><td>" << escape(key) << "</td><td>"
        << escape(it->is_string() ? it->get<std::string>()
                                  : it->dump(-1, ' ', false, nlohmann::json::error_handler_t::replace))
        << "</td></tr>\n";
  }
}

json cage_json(const Mesh& m) {
  json v = json::array(), e = json::array();
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) v.push_back({m.V(i, 0), m.V(i, 1), m.V(i, 2)});
  for (const auto& [a, b] : mesh_edges(m)) e.push_back({a, b});
  return {{"vertices", v}, {"edges", e}};
}

// One wireframe for several cages (vertex indices offset).
json cages_json(const std::vector<Mesh>& cages) {
  if (cages.empty()) return nullptr;
  json all = {{"vertices", json::array()}, {"edges", json::array()}};
  for (const Mesh& m : cages) {
    const int base = static_cast<int>(all["vertices"].size());
    const json c = cage_json(m);
    for (const auto& v : c["vertices"]) all["vertices"].push_back(v);
    for (const auto& e : c["edges"]) all["edges"].push_back({e[0].get<int>() + base, e[1].get<int>() + base});
  }
  return all;
}

Gaussians thinned(const Gaussians& g, long max_gaussians, long& stride) {
  stride = max_gaussians > 0 && g.size() > max_gaussians ? (g.size() + max_gaussians - 1) / max_gaussians : 1;
  if (stride == 1) return g;
  std::vector<bool> keep(static_cast<std::size_t>(g.size()), false);
  for (Eigen::Index i = 0; i < g.size(); i += stride) keep[static_cast<std::size_t>(i)] = true;
  Gaussians out = g;
  out.filter(keep);
  return out;
}

}  // namespace

fs::path viewer_bundle() {
  if (const char* e = std::getenv("SD_VIEWER_BUNDLE"); e && *e) return fs::exists(e) ? fs::path(e) : fs::path();
#ifdef SD_VIEWER_BUNDLE_BUILD
  if (fs::exists(SD_VIEWER_BUNDLE_BUILD)) return SD_VIEWER_BUNDLE_BUILD;
#endif
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "splatdeform" / "viewer.bundle.js";
    if (fs::exists(installed)) return installed;
  }
  return {};
}

std::uintmax_t write_html_page(const fs::path& path, const HtmlPage& page, std::string& note) {
  note.clear();
  const fs::path bundle = viewer_bundle();
  std::string script;
  if (!bundle.empty()) {
    std::ifstream in(bundle, std::ios::binary);
    script.assign((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (script.find("</script") != std::string::npos)
      throw IoError(bundle.string() + ": the viewer bundle contains </script>");
  }
  std::ostringstream o;
  o << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n<title>" << escape(page.title)
    << "</title>\n"
    << "<style>\n"
       "body{font-family:sans-serif;margin:1.5em;background:#fafafa;color:#222}\n"
       ".sd-views3d{display:flex;gap:12px;flex-wrap:wrap}\n"
       ".sd-view{position:relative;width:480px;height:360px;background:#fff;border:1px solid #ccc}\n"
       ".sd-view .sd-label{position:absolute;left:6px;top:4px;z-index:2;font-size:13px;color:#555}\n"
       ".sd-compare{position:relative;display:inline-block;margin:6px 12px 6px 0;vertical-align:top}\n"
       ".sd-compare img{display:block;max-width:480px}\n"
       ".sd-compare .sd-after{position:absolute;left:0;top:0}\n"
       ".sd-compare input{width:100%}\n"
       "table{border-collapse:collapse;font-size:13px}td{border-bottom:1px solid #ddd;padding:2px 10px}\n"
       "#sd-errors{color:#b00;white-space:pre-wrap}\n"
       "</style></head>\n<body data-viewer=\"static\">\n"
    << "<h1>" << escape(page.title) << "</h1>\n<div id=\"sd-errors\"></div>\n";

  // The 3D views.
  json data = {{"views", json::array()}, {"up", {0, 1, 0}}};
  long stride = 1;
  if (!bundle.empty() && page.before && page.after) {
    o << "<h2>3D view</h2>\n<p>Drag to orbit, scroll to zoom; the two views move together. "
         "<label><input type=\"checkbox\" id=\"sd-show-cage\" checked> cage</label></p>\n"
         "<div class=\"sd-views3d\"><div class=\"sd-view\" id=\"sd-view-before\"><span "
         "class=\"sd-label\">before</span></div>"
         "<div class=\"sd-view\" id=\"sd-view-after\"><span class=\"sd-label\">after</span></div></div>\n";
  } else if (!page.before || !page.after) {
    if (!page.no_3d_reason.empty()) o << "<p><em>No 3D view: " << escape(page.no_3d_reason) << ".</em></p>\n";
  } else {
    note = "no 3D view in the page: the viewer is not installed (bash scripts/install-deps.sh --with-node-tools)";
    o << "<p><em>" << escape(note) << ".</em></p>\n";
  }

  // Before/after images under sliders.
  if (page.views.is_array() && !page.views.empty()) {
    o << "<h2>Before / after</h2>\n<p>Drag the slider: after on the left of it, before on the right.</p>\n";
    for (const auto& v : page.views) {
      const std::string name = v.value("name", std::string());
      o << "<div class=\"sd-compare\"><div style=\"position:relative\">"
        << "<img class=\"sd-before\" alt=\"before " << escape(name) << "\" src=\"data:image/png;base64,"
        << file_base64(v.at("before").get<std::string>()) << "\">"
        << "<img class=\"sd-after\" alt=\"after " << escape(name) << "\" src=\"data:image/png;base64,"
        << file_base64(v.at("after").get<std::string>()) << "\"></div>"
        << "<input type=\"range\" min=\"0\" max=\"100\" value=\"50\" aria-label=\"" << escape(name) << "\"><div>"
        << escape(name) << "</div></div>\n";
    }
  }

  o << "<h2>Figures</h2>\n<table>\n";
  std::ostringstream rows;
  figure_rows(page.figures, "", rows, 0);
  o << rows.str() << "</table>\n";

  if (!bundle.empty() && page.before && page.after) {
    const Gaussians b = thinned(*page.before, page.max_gaussians, stride);
    long stride_after = 1;
    const Gaussians a = thinned(*page.after, page.max_gaussians, stride_after);
    if (stride > 1) {
      note = "the 3D view shows every " + std::to_string(stride) + "th Gaussian (" + std::to_string(b.size()) + " of " +
             std::to_string(page.before->size()) + ")";
      o << "<p><em>" << escape(note) << ".</em></p>\n";
    }
    if (!page.camera) {  // no render view: look at the scene's centre from +z
      const Eigen::Vector3d lo = b.means.cast<double>().colwise().minCoeff().transpose(),
                            hi = b.means.cast<double>().colwise().maxCoeff().transpose(), mid = 0.5 * (lo + hi);
      const double r = std::max(1e-3, 0.5 * (hi - lo).norm());
      data["camera"] = {
          {"position", {mid.x(), mid.y(), mid.z() + 2.5 * r}}, {"target", {mid.x(), mid.y(), mid.z()}}, {"fov", 50.0}};
    } else {
      const Camera& c = *page.camera;
      const Eigen::Vector3d pos = c.centre(), fwd = c.R.row(2).transpose(), up = -c.R.row(1).transpose();
      Eigen::Vector3d centre =
          b.size() ? Eigen::Vector3d(b.means.cast<double>().colwise().mean().transpose()) : pos + fwd;
      const double dist = std::max(1e-6, (centre - pos).dot(fwd));
      const Eigen::Vector3d target = pos + dist * fwd;
      data["camera"] = {{"position", {pos.x(), pos.y(), pos.z()}},
                        {"target", {target.x(), target.y(), target.z()}},
                        {"fov", 2.0 * std::atan(0.5 * c.height / c.fy) * 180.0 / M_PI}};
      data["up"] = {up.x(), up.y(), up.z()};
    }
    data["cages"] = {{"before", cages_json(page.cages_before)}, {"after", cages_json(page.cages_after)}};
    data["stride"] = stride;
    const std::vector<unsigned char> sb = splat_bytes(b), sa = splat_bytes(a);
    o << "<script type=\"application/octet-stream\" id=\"sd-scene-before\">" << base64(sb.data(), sb.size())
      << "</script>\n"
      << "<script type=\"application/octet-stream\" id=\"sd-scene-after\">" << base64(sa.data(), sa.size())
      << "</script>\n";
  }
  o << "<script type=\"application/json\" id=\"sd-data\">" << script_json(data) << "</script>\n";
  // The sliders: the after image clipped to the left of the handle (no viewer needed).
  o << "<script>\nfor (const box of document.querySelectorAll('.sd-compare')) {\n"
       "  const after = box.querySelector('.sd-after'), range = box.querySelector('input[type=range]');\n"
       "  const update = () => { after.style.clipPath = 'inset(0 ' + (100 - Number(range.value)) + '% 0 0)'; };\n"
       "  range.addEventListener('input', update);\n  update();\n}\n</script>\n";
  if (!script.empty()) o << "<script>\n" << script << "\n</script>\n";
  o << "</body></html>\n";
  const std::string text = o.str();
  write_file_atomic(path, text);
  return text.size();
}

}  // namespace sd::tools

#pragma once
// --antialiased / --no-antialiased and the choice of mip-splatting opacity they take part in.
#include <sd/splat/gaussians.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace sd::tools {

/// Mip-splatting's antialiased opacity (RasterOptions::antialiased), from the first source that
/// says: the command line (--antialiased / --no-antialiased), an edit file's "render":
/// {"antialiased": …}, the scene's `comment SplatRenderMode: mip`, else the tool's default.
struct AntialiasFlags {
  bool on = false, off = false;
};
struct AntialiasChoice {
  bool antialiased = false;
  std::string source;  ///< "command line", "edit file", "scene comment" or "default"
  nlohmann::json json() const { return {{"antialiased", antialiased}, {"decided_by", source}}; }
};
/// Declares --antialiased and --no-antialiased (each excluding the other).
void add_antialias_options(CLI::App& app, AntialiasFlags& flags);
AntialiasChoice choose_antialiasing(const AntialiasFlags& flags, std::optional<bool> from_edit, const Gaussians& scene,
                                    bool fallback = false);

}  // namespace sd::tools

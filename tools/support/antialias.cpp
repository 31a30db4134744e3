#include "support/antialias.h"

#include <sd/splat/scene_io.h>

namespace sd::tools {

void add_antialias_options(CLI::App& app, AntialiasFlags& flags) {
  CLI::Option* on =
      app.add_flag("--antialiased", flags.on,
                   "mip-splatting opacity compensation (default: as the scene's 'SplatRenderMode: mip' comment says)");
  app.add_flag("--no-antialiased", flags.off, "no opacity compensation, even for a scene marked mip")->excludes(on);
}

AntialiasChoice choose_antialiasing(const AntialiasFlags& flags, std::optional<bool> from_edit, const Gaussians& scene,
                                    bool fallback) {
  if (flags.on || flags.off) return {flags.on, "command line"};
  if (from_edit) return {*from_edit, "edit file"};
  if (marked_mip_splatting(scene)) return {true, "scene comment"};
  return {fallback, "default"};
}

}  // namespace sd::tools

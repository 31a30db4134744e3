#include <sd/radiance/edit.h>
#include <sd/splat/edit/apply.h>

namespace sd {

Gaussians field_content(const NerfModel& model, const Region& region) {
  return gaussians_in(occupied_gaussians(model), region);
}

FieldWarp edit_warp(const EditFile& edit, double t) { return FieldWarp(edit_maps(edit, t)); }

}  // namespace sd

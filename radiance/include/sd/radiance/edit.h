#pragma once
/// \file Edit files (sd/splat/edit/edit_file.h) on radiance fields: the field's content that auto
/// inner cages are built around, and the warp of sample positions an edit file describes.
#include <sd/core/cage/region.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/warp.h>
#include <sd/splat/edit/edit_file.h>
#include <sd/splat/gaussians.h>

namespace sd {

/// The field's occupied cells inside `region` as small round Gaussians (occupied_gaussians): what
/// an edit file's {"auto": …} inner cage of a field is built around (SceneContent).
Gaussians field_content(const NerfModel& model, const Region& region);

/// The warp of every nested-cage edit of the file at animation time t (1: the file's edit): the
/// exact inverse of the splats' forward maps. Throws InvalidInput as edit_maps (apply.h), a
/// lattice edit included.
FieldWarp edit_warp(const EditFile& edit, double t = 1);

}  // namespace sd

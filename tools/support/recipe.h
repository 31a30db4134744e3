#pragma once
// The training recipe's flags, the same in nerftrain and nerfbench (so a setting measured with
// nerfbench is given to nerftrain as it is).
#include <sd/radiance/nerf.h>

#include "support/cli.h"

namespace sd::tools {

inline void add_recipe_options(CLI::App& app, TrainOptions& o) {
  app.add_option("--steps", o.steps, "training steps")->check(CLI::Range(0, 10000000));
  app.add_option("--batch-rays", o.batch_rays, "rays per step")->check(CLI::Range(1, 1 << 20));
  app.add_option("--levels", o.field.grid.levels, "hash grid levels")->check(CLI::Range(1, 32));
  app.add_option("--log2-table", o.field.grid.log2_table, "log2 of the entries per level")->check(CLI::Range(4, 24));
  app.add_option("--max-resolution", o.field.grid.max_resolution, "finest grid resolution")
      ->check(CLI::Range(2, 1 << 20));
  app.add_option("--march-steps", o.march_steps, "marching steps across the scene box diagonal")
      ->check(CLI::Range(8, 16384));
  app.add_option("--lr", o.lr, "initial learning rate")->check(positive_number());
  app.add_option("--lr-final", o.lr_final, "final learning rate (exponential decay from --lr over the run)")
      ->check(positive_number());
  app.add_option("--occupancy", o.occupancy.resolution, "occupancy grid resolution")->check(CLI::Range(1, 512));
}

}  // namespace sd::tools

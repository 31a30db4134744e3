#pragma once
/// \file Generated scenes that behave like real captures, for tests and benchmarks.
#include <sd/splat/gaussians.h>

#include <cstdint>

namespace sd {

/// A flat capture: a garden tile as a phone capture of one looks after training — a bumpy ground
/// of flat Gaussians over `size` × `size` (x, y in [0, size], ground near z = 0.4), grass blades
/// rising up to `max_height` (mostly short, a few tall, bent), flower heads on some tall blades,
/// a fringe of large soft Gaussians around the border (a log-normal tail of sizes, low opacity),
/// and sparse floaters above the scene. Scales are log-normal, opacities spread over (0, 1).
struct FlatCaptureOptions {
  double size = 4.0;
  double max_height = 2.0;  ///< the tallest blades (half the width by default)
  int ground = 6000;        ///< Gaussians of the ground
  int blades = 160;         ///< grass blades, 24 Gaussians each
  int flowers = 40;         ///< flower heads (on the tallest blades), 30 Gaussians each
  int fringe = 600;         ///< large soft border Gaussians
  int floaters = 60;        ///< sparse Gaussians in the air, anywhere over the tile
  std::uint64_t seed = 1;
};

/// Index ranges of what flat_capture made, in order: ground, blades, flowers, fringe, floaters.
struct FlatCaptureParts {
  Eigen::Index ground_end = 0, blades_end = 0, flowers_end = 0, fringe_end = 0, floaters_end = 0;
};

/// The scene (SH degree 0), deterministic for a seed; `parts` receives the index ranges.
Gaussians flat_capture(const FlatCaptureOptions& options, FlatCaptureParts* parts = nullptr);

}  // namespace sd

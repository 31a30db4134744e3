#pragma once
/// \file A trained radiance field with its scene box and occupancy grid: ray marching and
/// rendering, training from posed images, and checkpoints.
///
/// Rays: pixel (u, v) looks through its centre, x/z = (u + 0.5 − cx)/fx, y/z = (v + 0.5 − cy)/fy
/// in the camera frame (x right, y down, z forward), the convention of the rasterizer. The scene
/// box [lo, hi] maps to the unit cube; rays are clipped to it and marched with a fixed step of
/// |hi − lo| / march_steps (Instant-NGP: √3/1024 of the unit cube for 1024 steps), skipping
/// unoccupied cells; compositing stops below transmittance 1e-4.
#include <sd/core/image/image.h>
#include <sd/core/image/metrics.h>
#include <sd/radiance/bounds.h>
#include <sd/radiance/field.h>
#include <sd/radiance/occupancy.h>
#include <sd/splat/camera.h>

#include <array>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

namespace sd {

/// Training views: cameras, images (RGB or RGBA) and the scene box the field covers.
struct Dataset {
  std::vector<Camera> cameras;
  std::vector<Image> images;  ///< RGB or RGBA in [0, 1], one per camera, of that camera's size
  std::array<float, 3> box_lo{-1.5f, -1.5f, -1.5f}, box_hi{1.5f, 1.5f, 1.5f};
  SceneBox bounds;  ///< how the box was chosen (read_nerf_dataset fills it)
};

/// Reads the images of `frames` (RGBA PNGs keep alpha; RGB images such as JPEGs are opaque, their
/// background is what they show), optionally downscaled by an integer factor (box filter;
/// intrinsics scaled). `where` names the transforms file in errors: a missing image, an image
/// whose size is not the frame's w×h, no frames. The box is left as it is.
Dataset read_frames(const std::vector<NerfFrame>& frames, const std::string& where, int downscale = 1);

/// Reads a transforms file and its images (read_frames) with the scene box chosen by
/// choose_scene_box(…, source). Throws InvalidInput / IoError naming the file.
Dataset read_nerf_dataset(const std::filesystem::path& transforms, int downscale = 1,
                          BoxSource source = BoxSource::Auto);

/// The LLFF / mip-NeRF 360 split of one transforms file: frames sorted by file_path, every
/// `every`-th (0, every, 2·every, …) held out for testing. Throws InvalidInput when a split
/// would be empty.
struct FrameSplit {
  std::vector<NerfFrame> train, test;
};
FrameSplit holdout_split(const std::vector<NerfFrame>& frames, int every, const std::string& where);

/// Everything a training run takes (defaults: the recipe that meets the bundled scene's target).
struct TrainOptions {
  FieldConfig field;
  OccupancyOptions occupancy;
  int steps = 2000;
  int batch_rays = 4096;
  int march_steps = 512;
  int max_samples_per_ray = 512;
  float lr = 1e-2f;
  float lr_final = 1e-3f;  ///< exponential decay from lr to this over the run
  float l2 = 1e-6f;        ///< on MLP weights only
  /// Occupancy-grid updates every `occupancy_interval` steps from step `occupancy_warmup` on
  /// (Instant-NGP: from step 0, every 16), every cell for the first 256 steps, then a random half.
  int occupancy_interval = 16, occupancy_warmup = 0;
  std::uint64_t seed = 1;
  int threads = 0;
  /// Background the RGBA images are composited on while training: a fixed colour, or (empty, the
  /// default, as Instant-NGP) a random colour per ray so that transparency is learnt as such.
  std::optional<std::array<float, 3>> background;
  /// Called after every step (serially) with the step just done.
  std::function<void(int step, double loss, double psnr, std::size_t samples)> progress;
  /// Called every `inspect_interval` steps (and after the last) with the model as it is then.
  std::function<void(int step, const class NerfModel& model)> inspect;
  int inspect_interval = 0;
  /// The outer region for unbounded scenes (see NerfModel): on, off, or (empty) as the dataset's
  /// box asks (SceneBox::wants_outer).
  std::optional<bool> outer;
  /// Where the time went (seconds, summed over the run) and where the samples fell, when given.
  struct Stats {
    double occupancy = 0;                         ///< occupancy-grid updates
    double rays = 0;                              ///< drawing pixels and marching their rays
    double forward = 0;                           ///< encoding and networks, forward
    double composite = 0;                         ///< compositing, the loss and its gradient along the rays
    double backward = 0;                          ///< networks and encoding, backward
    double optimizer = 0;                         ///< Adam
    std::size_t samples = 0, samples_in_box = 0;  ///< training samples, and those inside the scene box
  };
  Stats* stats = nullptr;
};

/// nerftrain's CPU recipe ([instant-ngp] suggests T = 2^15–2^17 and fewer levels for small
/// images): 12 levels × 2 features, 2^16 entries, N_min 16, N_max 512, 4000 steps of 2048 rays,
/// 256 marching steps across the box diagonal, a 64³ occupancy grid. Chosen with nerfbench on
/// bulba (docs/benchmarks.md: more steps were the best use of CPU time; larger tables or batches, finer
/// steps and other learning rates were not).
TrainOptions cpu_train_options();

/// Memory train_nerf needs for a configuration, estimated from the sizes it allocates (without
/// allocating them): the hash grid and networks with their gradients and Adam moments, one
/// batch's samples at the most a ray can hold (forward activations and their gradients), the
/// occupancy grid and the training images (`image_pixels` RGBA pixels in all, as floats).
struct TrainingMemory {
  double model = 0, batch = 0, images = 0;
  double total() const { return model + batch + images; }
};
/// Throws InvalidInput for a configuration out of range (as the model's constructors do).
TrainingMemory training_memory(const TrainOptions& options, double image_pixels);

/// A trained field with its box and occupancy grid: render, save and load (versioned checkpoints).
///
/// With the outer region on (unbounded scenes), world points are mapped to the field's unit cube
/// through the scene contraction of mip-NeRF 360 in the L∞ norm (as nerfstudio's hash-grid
/// fields): y = (p − centre) / half-size is kept where ‖y‖∞ ≤ 1 and becomes
/// (2 − 1/‖y‖∞)·y/‖y‖∞ beyond, so all space fits [−2, 2]³, and u = y/4 + ½. The box then fills
/// the central half of the unit cube. Rays march the box with the fixed step and beyond it with
/// steps growing as ‖y‖∞² (even steps in the contracted space), out to ‖y‖∞ = kOuterReach.
class NerfModel {
 public:
  static constexpr float kOuterReach = 64;  ///< how far the outer region reaches, in box half-sizes
  NerfModel(const FieldConfig& field, const OccupancyOptions& occupancy, const std::array<float, 3>& lo,
            const std::array<float, 3>& hi, int march_steps, std::uint64_t seed, bool outer = false);
  RadianceField& field() { return *field_; }
  const RadianceField& field() const { return *field_; }
  OccupancyGrid& occupancy() { return occupancy_; }
  const OccupancyGrid& occupancy() const { return occupancy_; }
  std::array<float, 3> box_lo() const { return lo_; }
  std::array<float, 3> box_hi() const { return hi_; }
  int march_steps() const { return march_steps_; }
  /// The factor from a unit-cube length to the σ·dt of compositing (1, or the world-length
  /// density of checkpoints before version 3).
  float density_scale() const { return density_scale_; }
  bool outer() const { return outer_; }
  /// Marching step in unit-cube units.
  float unit_step() const;
  /// The unit-cube position of a world point (contracted when the outer region is on).
  void to_unit(const float p[3], float u[3]) const;
  /// Whether a unit-cube position lies in the scene box (always, without the outer region).
  bool in_box(const float u[3]) const;
  /// The world box the unit cube maps to linearly where it covers the scene box (u ↦ lo + u·ext):
  /// the scene box itself, or with the outer region the box twice its size whose middle half
  /// (u in [¼, ¾]) is the scene box (beyond it the contraction bends).
  void unit_frame(Eigen::Vector3d& lo, Eigen::Vector3d& ext) const;
  /// Per occupancy cell, the world marching step there over the step in the box (1 without the
  /// outer region): the occupancy threshold is an optical thickness per step actually taken.
  const std::vector<float>& cell_step_scale() const { return cell_scale_; }
  /// Updates the occupancy grid with the field (see OccupancyGrid::update).
  void update_occupancy(double fraction, std::uint64_t seed, int threads = 0);

  /// Samples of one ray (world origin o, unit direction d): unit-cube positions, t, dt.
  /// `jitter` ∈ [0, 1) offsets the first sample. Returns the number of samples written (≤ max).
  /// Empty space is skipped by the model's occupancy grid, or by `occupancy` when given.
  int march(const float o[3], const float d[3], float jitter, int max_samples, float* x, float* t, float* dt,
            const OccupancyGrid* occupancy = nullptr) const;

  struct Render {
    Image rgb;                        ///< W×H×3
    std::vector<float> alpha, depth;  ///< W·H
    std::size_t samples = 0;
  };
  /// Renders a view. With `warp` (warp.h), the edited field: samples marched through `occupancy`
  /// (edited_occupancy), each looked up at its pulled-back position and direction.
  Render render(const Camera& camera, const std::array<float, 3>& background, int threads = 0,
                const class FieldWarp* warp = nullptr, const OccupancyGrid* occupancy = nullptr) const;

  /// Checkpoints: versioned binary, validated on load (magic, version, sizes against the file
  /// size before anything is allocated). Throws InvalidInput naming the file.
  void save(const std::filesystem::path& path) const;
  static NerfModel load(const std::filesystem::path& path);

 private:
  std::unique_ptr<RadianceField> field_;
  OccupancyGrid occupancy_;
  std::array<float, 3> lo_, hi_;
  int march_steps_;
  bool outer_ = false;
  std::vector<float> cell_scale_;
  float density_scale_ = 1;  ///< σ·dt factor: 1, or the world-length density of checkpoints before version 3
};

/// Trains a model on `data`. Deterministic for a given seed, whatever the thread count (fixed
/// blocks of rows in the MLPs, threads by whole levels in the hash grid).
NerfModel train_nerf(const Dataset& data, const TrainOptions& options);

/// The box of `data` refined from where density accumulates (--box-from data): a small, fast
/// field is trained for `steps` steps in data's box, and the extent of the occupancy cells that
/// then hold density (their 0.5–99.5 % quantiles per axis, so that a few floaters do not count)
/// grown by two cells and 5 % a side, within the first box, is returned (rule "data").
/// `progress` (optional) is called after each warm-up step.
SceneBox refine_box_from_density(const Dataset& data, const TrainOptions& options, int steps,
                                 const std::function<void(int)>& progress = {});

/// Ray of pixel (u, v) of `camera` in world space (unit direction).
void camera_ray(const Camera& camera, double u, double v, float origin[3], float direction[3]);

}  // namespace sd

#pragma once
/// \file Simple polygons (2D models and cages): a closed loop of vertices, counter-clockwise.
/// Read from OBJ (`v x y [z]` + one `l` loop, or the vertices in order when there is no `l`) or a
/// plain text list of `x y` lines; outlines of binary mask images by marching squares; written as
/// OBJ (`v x y 0`, one closed `l`) or `x y` text; drawn as SVG overlays.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

namespace sd {

/// A closed polygon: vertices in order (#V×2), counter-clockwise after reading.
struct Polygon2 {
  Eigen::MatrixX2d V;  ///< vertices in order; the edge V(n−1) → V(0) closes the loop
  Eigen::Index size() const { return V.rows(); }
};

/// Signed area (positive for counter-clockwise loops).
double signed_area(const Polygon2& p);

/// Reads .obj, or .txt/.xy/.csv/.dat (one "x y" or "x,y" per line, '#' comments). Throws
/// InvalidInput naming the file for fewer than 3 vertices, non-finite or malformed numbers, an `l`
/// element with bad indices, or repeated consecutive vertices. Orientation is made CCW.
Polygon2 read_polygon(const std::filesystem::path& path);

/// What kind of 2D input a path holds, by extension and (for .obj) content: a mask image (.png,
/// .jpg, .jpeg, .tif, .tiff, .bmp, .exr: polygon_from_mask), a polygon (.txt, .xy, .csv, .dat, or an
/// OBJ with `l` and no `f` records: read_polygon), or neither (a mesh or something else). Reads
/// .obj files; throws IoError when one cannot be read.
enum class PlanarInput { None, Polygon, Mask };
PlanarInput planar_input_kind(const std::filesystem::path& path);

/// Writes by extension (.obj, else x y text), atomically.
void write_polygon(const std::filesystem::path& path, const Polygon2& p);

/// What polygon_from_mask found in the image.
struct MaskOutlineStats {
  int width = 0, height = 0;
  std::size_t loops = 0;  ///< closed outlines found (outer boundaries and holes)
  bool inverted = false;  ///< true when the foreground was taken as the dark pixels
};

/// Outer outline of the largest foreground region of a mask image, by marching squares on the
/// pixel centres (threshold ½ of the luminance). The foreground is the side the image border is
/// not (so black-on-white and white-on-black both work). Coordinates: x = column, y = height − 1 −
/// row (y up), in pixels. Throws InvalidInput when no region is found.
struct MaskOutline {
  Polygon2 outline;
  MaskOutlineStats stats;
};
MaskOutline polygon_from_mask(const std::filesystem::path& path);

/// Distance from p to the segment [a, b] (a point when a == b).
double point_segment_distance(const Eigen::Vector2d& p, const Eigen::Vector2d& a, const Eigen::Vector2d& b);

/// Metro-like distances between two polygon outlines: `samples` points spread by length over each
/// outline plus all its vertices, each measured to the other outline. Fields as SurfaceDistances:
/// one-sided maxima, means and RMS; `diagonal` is the bounding-box diagonal of `a`.
struct PolygonDistances {
  double max_ab = 0, mean_ab = 0, rms_ab = 0, max_ba = 0, mean_ba = 0, rms_ba = 0, diagonal = 1;
  double hausdorff() const { return max_ab > max_ba ? max_ab : max_ba; }
  double mean() const { return mean_ab > mean_ba ? mean_ab : mean_ba; }
  double rms() const { return rms_ab > rms_ba ? rms_ab : rms_ba; }
};
/// Computes the distances above.
PolygonDistances polygon_distances(const Polygon2& a, const Polygon2& b, std::size_t samples = 20000);

/// True when no two edges meet except consecutive ones at their shared vertex (floating point,
/// O(n²); exact checks live in polygon/cage2d.h).
bool is_simple_polygon(const Polygon2& p);

/// An SVG picture of polygons (filled model, outlined cages), y pointing up, fitted to `size` px.
struct SvgLayer {
  const Polygon2* polygon;
  std::string stroke, fill;  ///< CSS colours ("none" for no fill)
  double width = 1.5;        ///< stroke width in px
  bool dots = false;         ///< mark the vertices
};
/// Writes the layers (first drawn first) as an SVG file, atomically.
void write_svg(const std::filesystem::path& path, const std::vector<SvgLayer>& layers, int size = 800);

}  // namespace sd

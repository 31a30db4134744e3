#pragma once
/// \file Binding points to a cage once, deforming them for any target cage by a matrix product.
///
/// A binding stores, per point, the cage coordinates c_j(x) and their gradients ∇c_j(x) over a
/// basis b_j of the cage: its vertices for mean value coordinates (exact gradients), its vertices
/// then its face normals for Green coordinates (gradients by central differences at 1e-5 of the
/// cage size). For a target cage whose basis moved by Δ_j (target − rest; for Green's face terms
/// s_j n'_j − n_j), the point and the local Jacobian of the cage map are
///     x' = x + Σ_j c_j Δ_j,      J = I + Σ_j Δ_j ∇c_jᵀ,
/// the displacement form: an unchanged cage leaves every point exactly where it was, and the
/// float storage only rounds the displacement (affine edits stay exact to ~1e-7 relative).
///
/// Storage is dense, 16 bytes per point and basis element plus 4 per point (1M points and a
/// 500-vertex cage: 8 GB). Truncating to the largest weights was measured and rejected: mean
/// value coordinates are not local (keeping 400 of 608 terms, re-projected so affine maps stay
/// exact, still moved points by 1 % of the cage on a twist). So memory is bounded by chunking
/// instead: a binding covers a range of points, callers bind and deform chunk by chunk when the
/// whole does not fit (`chunk_points`), and a saved binding can be written and read back a chunk
/// at a time (BindingWriter / BindingReader).
///
/// Saved bindings are versioned and carry fingerprints of the points and cage they were made for;
/// reading checks magic, version, byte order, sizes against the file size, and fingerprints.
#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace sd {

/// A large float array: allocated uninitialized (no zeroing pass over gigabytes that are written
/// next, transparent huge pages where Linux allows), or a read-only mapping of part of a file
/// (a cached binding is used straight from the page cache, without a copy).
class FloatArray {
 public:
  FloatArray() = default;
  FloatArray(FloatArray&& o) noexcept { *this = std::move(o); }
  FloatArray& operator=(FloatArray&& o) noexcept;
  FloatArray(const FloatArray&) = delete;
  FloatArray& operator=(const FloatArray&) = delete;
  ~FloatArray() { release(); }
  void allocate(std::size_t n);
  /// Maps `n` floats of file `fd` from byte `offset`. Returns false when mapping fails.
  bool map(int fd, std::uint64_t offset, std::size_t n);
  std::size_t size() const { return n_; }
  float* data() { return p_; }
  const float* data() const { return p_; }

 private:
  void release();
  float* p_ = nullptr;
  std::size_t n_ = 0;
  void* map_base_ = nullptr;  // non-null: p_ points into a mapping of map_len_ bytes
  std::size_t map_len_ = 0;
};

/// Coordinates and their gradients of many points with respect to one cage (see the file comment).
class CageBinding {
 public:
  static constexpr std::uint32_t kVersion = 2;  ///< 2: a CRC-32 per 4 MiB block of the data, checked as it is read

  /// Bytes one bound point takes for a basis of `basis` elements.
  static std::size_t bytes_per_point(std::size_t basis) { return 16 * basis + 4; }
  /// Points per chunk so that one chunk stays within `memory_limit` bytes (at least 1).
  static std::size_t chunk_points(std::size_t memory_limit, std::size_t basis);

  /// Binds the rows of `points` (N×3) to the cage of `mvc`, in parallel. `progress(done, total)`
  /// is called now and then from a worker thread (serialized), may be empty.
  static CageBinding bind(const MvcEvaluator& mvc, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                          const std::function<void(std::size_t, std::size_t)>& progress = {});
  /// The same with Green coordinates (basis: #V vertices then #F face normals).
  static CageBinding bind(const GreenEvaluator& green, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                          const std::function<void(std::size_t, std::size_t)>& progress = {});
  /// Coordinates from any evaluator over a basis of `basis` elements: eval(x, w, g) writes c_j(x)
  /// to w[j] and ∇c_j(x) to g[3j, 3j + 3) and returns the inside flag (1, 0 or ½). Called from
  /// several threads at once (keep scratch thread-local). E.g. NestedCageMap::bind.
  using Evaluator = std::function<double(const Eigen::Vector3d& x, double* w, double* g)>;
  static CageBinding bind(std::size_t basis, const Eigen::Ref<const Eigen::MatrixX3d>& points, const Evaluator& eval,
                          const std::function<void(std::size_t, std::size_t)>& progress = {});

  Eigen::Index points() const { return n_; }
  Eigen::Index basis() const { return nv_; }
  std::size_t bytes() const { return static_cast<std::size_t>(n_) * bytes_per_point(static_cast<std::size_t>(nv_)); }
  /// 1 inside the rest cage at point i, 0 outside, ½ on it.
  float inside(Eigen::Index i) const { return data_.data()[record(i) + 4 * static_cast<std::size_t>(nv_)]; }

  /// Point i's coordinates and their gradients: basis element j's (c_j, ∂c_j/∂x, ∂c_j/∂y,
  /// ∂c_j/∂z) at [4j, 4j + 4).
  const float* coefficients(Eigen::Index i) const { return data_.data() + record(i); }

  /// Adds basis element j's term of point i's map to `sums`: the displacement Σ c_j Δ_j (3) and
  /// its Jacobian Σ Δ_j ∇c_jᵀ (9, row-major), for Δ_j = (ax, ay, az). map() is these sums over every
  /// element; GridBinding keeps them per target and adds a drag's changed elements.
  void add_term(Eigen::Index i, Eigen::Index j, double ax, double ay, double az, double sums[12]) const {
    const float* k = data_.data() + record(i) + 4 * static_cast<std::size_t>(j);
    const double c = k[0], gx = k[1], gy = k[2], gz = k[3];
    sums[0] += c * ax, sums[1] += c * ay, sums[2] += c * az;
    sums[3] += ax * gx, sums[4] += ax * gy, sums[5] += ax * gz;
    sums[6] += ay * gx, sums[7] += ay * gy, sums[8] += ay * gz;
    sums[9] += az * gx, sums[10] += az * gy, sums[11] += az * gz;
  }

  /// x' (given the rest position x) and, when J is not null, the Jacobian at point i, for the
  /// basis displacement `delta` (#basis×3, target − rest).
  void map(Eigen::Index i, const Eigen::Vector3d& x, const Eigen::MatrixX3d& delta, Eigen::Vector3d& out,
           Eigen::Matrix3d* J) const;

 private:
  friend class BindingReader;
  friend class BindingWriter;
  friend class GridBinding;  // its cache file holds the exact points' records
  std::size_t record(Eigen::Index i) const {
    return static_cast<std::size_t>(i) * (4 * static_cast<std::size_t>(nv_) + 1);
  }
  Eigen::Index n_ = 0, nv_ = 0;
  template <class Eval>
  static CageBinding bind_with(std::size_t basis, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                               const std::function<void(std::size_t, std::size_t)>& progress, const Eval& eval);
  FloatArray data_;  // per point: (c_j, ∂x c_j, ∂y c_j, ∂z c_j) for each basis element j, then inside
};

/// What a saved binding was made for.
struct BindingKey {
  std::uint64_t points = 0;  ///< count of points
  std::uint64_t basis = 0;   ///< basis elements (cage vertices, + faces for Green coordinates)
  std::uint64_t points_fingerprint = 0, cage_fingerprint = 0;
};

/// Writes a binding file chunk by chunk (atomically: nothing appears until commit).
class BindingWriter {
 public:
  BindingWriter(const std::filesystem::path& path, const BindingKey& key);
  ~BindingWriter();
  void append(const CageBinding& chunk);
  /// Checks that every point was written and renames the file into place. Throws IoError.
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Reads a binding file, whole or chunk by chunk. The constructor validates the header against
/// the file size, its checksum and `expect` (fingerprints compared when non-zero); each 4 MiB block
/// of the data is checked against its CRC-32 the first time a read touches it. Throws
/// InvalidInput naming the file and the mismatch, IoError when unreadable.
class BindingReader {
 public:
  BindingReader(const std::filesystem::path& path, const BindingKey& expect = {});
  const BindingKey& key() const { return key_; }
  /// Points [first, first + count) as a binding.
  CageBinding read(std::size_t first, std::size_t count);

 private:
  std::string name_;
  std::ifstream in_;
  int fd_ = -1;
  BindingKey key_;
  std::vector<std::uint32_t> crcs_;  // per block of the data
  std::vector<char> verified_;
  std::uint64_t data_bytes_ = 0;
  void verify(std::uint64_t offset, std::uint64_t bytes);  // the blocks of data bytes [offset, offset + bytes)

 public:
  ~BindingReader();
  BindingReader(const BindingReader&) = delete;
  BindingReader& operator=(const BindingReader&) = delete;
};

/// 64-bit FNV-1a over raw bytes (for fingerprints).
std::uint64_t fingerprint(const void* data, std::size_t bytes, std::uint64_t seed = 1469598103934665603ull);
/// Fingerprint of a cage (vertex coordinates and faces).
std::uint64_t cage_fingerprint(const Mesh& cage);

}  // namespace sd

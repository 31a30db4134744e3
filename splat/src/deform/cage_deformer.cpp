#include <sd/core/coords/binding.h>
#include <sd/core/coords/check.h>
#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/splat/cage_deformer.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <fstream>
#include <mutex>
#include <optional>
#include <vector>

#include "deform_internal.h"

namespace sd {
namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Transports Gaussians [first, first + n) of `g` through `map` (tasks of 1024), with Outside handling.
void transport_through(Gaussians& g, std::size_t first, std::size_t n, const CentreMap& map, Outside outside,
                       std::vector<char>& keep, DeformStats& st) {
  TransportOptions o;
  o.outside = outside;
  o.grain = 1024;
  detail::transport_range(
      g, first, n, static_cast<std::size_t>(g.size()), [&] { return map; }, o, keep, st);
}

// Deforms Gaussians [first, first + b.points()) of `g` for the basis displacement `delta`;
// inside/outside from the binding (the rest cage). Marks Gaussians to drop in `keep`.
// (js, when not null: J_i Σ_i of each point, Σ_i its covariance before the move; Σ_i where it stays.)
void apply_binding(Gaussians& g, std::size_t first, const CageBinding& b, const Eigen::MatrixX3d& delta,
                   Outside outside, std::vector<char>& keep, DeformStats& st,
                   std::vector<Eigen::Matrix3d>* js = nullptr) {
  const CentreMap map = [&](Eigen::Index i, const Eigen::Vector3d& x, Eigen::Vector3d& mu, Eigen::Matrix3d& J) {
    const Eigen::Index t = i - static_cast<Eigen::Index>(first);
    const bool inside = b.inside(t) >= 0.5f;
    if (!inside && outside != Outside::Deform) {
      if (js) (*js)[static_cast<std::size_t>(i)] = covariance(g, i).cast<double>();
      return false;
    }
    b.map(t, x, delta, mu, &J);
    if (js) (*js)[static_cast<std::size_t>(i)] = J * covariance(g, i).cast<double>();
    return inside;
  };
  transport_through(g, first, static_cast<std::size_t>(b.points()), map, outside, keep, st);
}

// The same through a grid binding of the whole scene, prepared for the target: a batch map, the
// interpolated points in batches (GridBinding::map_batch).
void apply_grid(const Gaussians* from, Gaussians& g, const GridBinding& b, const GridBinding::Prepared& p,
                Outside outside, std::vector<char>& keep, DeformStats& st) {
  const BatchCentreMap map = [&](const Eigen::Index* idx, std::size_t n, const Eigen::Vector3d* x, Eigen::Vector3d* y,
                                 Eigen::Matrix3d* J, char* inside) {
    // The Gaussians to map, gathered (a batch holds up to 32), mapped together, scattered back.
    constexpr std::size_t kMax = 32;
    Eigen::Index sub[kMax];
    Eigen::Vector3d sx[kMax], sy[kMax];
    Eigen::Matrix3d sj[kMax];
    std::size_t slot[kMax], m = 0;
    auto flush = [&] {
      b.map_batch(p, sub, m, sx, sy, sj);
      for (std::size_t u = 0; u < m; ++u) y[slot[u]] = sy[u], J[slot[u]] = sj[u];
      m = 0;
    };
    if (n) b.prefetch(p, idx[n - 1] + 1, n);  // the next batch's cells, while this one is mapped
    bool all = true;
    for (std::size_t k = 0; k < n; ++k) {
      inside[k] = b.inside(idx[k]) >= 0.5f ? 1 : 0;
      all = all && (inside[k] || outside == Outside::Deform);
    }
    if (all) {  // the usual batch: every Gaussian mapped, straight into the loop's arrays
      b.map_batch(p, idx, n, x, y, J);
      return;
    }
    for (std::size_t k = 0; k < n; ++k) {
      if (!inside[k] && outside != Outside::Deform) continue;
      sub[m] = idx[k], sx[m] = x[k], slot[m] = k, ++m;
      if (m == kMax) flush();
    }
    if (m) flush();
  };
  TransportOptions o;
  o.outside = outside;
  o.grain = 1024;
  detail::transport_range(
      g, 0, static_cast<std::size_t>(b.points()), static_cast<std::size_t>(g.size()), [&] { return map; }, o, keep, st,
      from);
}
bool same_shape(const Gaussians& a, const Gaussians& b) {
  auto same = [](const auto& x, const auto& y) { return x.rows() == y.rows() && x.cols() == y.cols(); };
  return same(a.means, b.means) && same(a.rotations, b.rotations) && same(a.log_scales, b.log_scales) &&
         same(a.opacity_logits, b.opacity_logits) && same(a.sh, b.sh);
}
// Copies floats in parallel blocks.
void parallel_copy(const float* from, float* to, std::size_t count) {
  constexpr std::size_t kBlock = 1 << 16;
  tbb::parallel_for(std::size_t(0), (count + kBlock - 1) / kBlock, [&](std::size_t b) {
    const std::size_t first = b * kBlock;
    std::copy_n(from + first, std::min(kBlock, count - first), to + first);
  });
}
// What a transport from rest into out (of rest's shape) leaves to copy: opacities, the SH degree,
// extras, comments and the source format.
void copy_rest(const Gaussians& rest, Gaussians& out) {
  parallel_copy(rest.opacity_logits.data(), out.opacity_logits.data(),
                static_cast<std::size_t>(rest.opacity_logits.size()));
  out.sh_degree = rest.sh_degree;
  out.extras = rest.extras;
  out.comments = rest.comments;
  out.source_format = rest.source_format;
}
// out = rest, the large arrays copied in parallel blocks when out has their shape already.
void copy_scene(const Gaussians& rest, Gaussians& out) {
  if (!same_shape(rest, out)) {
    out = rest;
    return;
  }
  parallel_copy(rest.means.data(), out.means.data(), static_cast<std::size_t>(rest.means.size()));
  parallel_copy(rest.rotations.data(), out.rotations.data(), static_cast<std::size_t>(rest.rotations.size()));
  parallel_copy(rest.log_scales.data(), out.log_scales.data(), static_cast<std::size_t>(rest.log_scales.size()));
  parallel_copy(rest.sh.data(), out.sh.data(), static_cast<std::size_t>(rest.sh.size()));
  copy_rest(rest, out);
}

// Whether `path` exists and is an exact binding's cache (written when a grid binding declined: a
// scene too small for its grid, bound exactly in chunks).
bool is_exact_cache(const std::filesystem::path& path) {
  if (path.empty() || !std::filesystem::is_regular_file(path)) return false;
  std::ifstream in(path, std::ios::binary);
  char magic[8] = {};
  return in.read(magic, 8) && std::memcmp(magic, "SDCAGEB", 8) == 0;
}
}  // namespace

struct CageDeformer::Impl {
  Mesh rest;
  CageDeformerOptions o;
  std::optional<MvcEvaluator> mvc;
  std::optional<GreenEvaluator> green;
  // After bind():
  bool bound = false;
  BindStats stats;
  BindingKey key;
  std::uint64_t centres = 0;                      // detail::centres_check of the bound scene
  std::size_t chunk = 0;                          // points per chunk
  std::optional<CageBinding> whole;               // the binding, when it fits the memory limit
  std::optional<GridBinding> grid;                // a grid binding (BindingKind::Grid)
  std::optional<GridBinding::Prepared> prepared;  // its state for the last target
  std::optional<Mesh> last_target;                // of deform or update
  bool write_cache_on_deform = false;             // chunked, cache file asked for and not there yet
  bool grid_declined = false;  // a grid binding with no grid and an exact binding over the memory limit

  CageBinding bind_points(const Gaussians& g, std::size_t first, std::size_t count, std::size_t total) const {
    std::function<void(std::size_t, std::size_t)> report;
    if (o.progress) report = [&](std::size_t done, std::size_t) { o.progress(first + done, total); };
    const Eigen::MatrixX3d x = detail::centres(g, first, count);
    return mvc ? CageBinding::bind(*mvc, x, report) : CageBinding::bind(*green, x, report);
  }

  GridBinding bind_grid(const Gaussians& g) const {
    const Eigen::MatrixX3d x = detail::centres(g, 0, static_cast<std::size_t>(g.size()));
    const std::size_t nv = static_cast<std::size_t>(rest.V.rows());
    const std::size_t nb = nv + (green ? static_cast<std::size_t>(rest.F.rows()) : 0);
    const GridBinding::Values values = [this, nv](const Eigen::Vector3d& p, double* w) -> double {
      if (mvc) {
        thread_local MvcEvaluator::Scratch s;
        return mvc->evaluate(p, w, nullptr, s, true);
      }
      thread_local GreenEvaluator::Scratch s;
      return green->evaluate(p, w, w + nv, s) >= 0.5 ? 1.0 : 0.0;
    };
    const GridBinding::Exact exact = [this](const Eigen::Ref<const Eigen::MatrixX3d>& p) {
      return mvc ? CageBinding::bind(*mvc, p) : CageBinding::bind(*green, p);
    };
    const Coords c = o.coords;
    const Mesh& cage = rest;
    const auto probe = [&cage, c](const Eigen::MatrixX3d& moved) {
      Mesh t = cage;
      t.V = moved;
      return detail::basis_displacement(cage, t, c);
    };
    if (o.progress) o.progress(0, static_cast<std::size_t>(g.size()));
    GridBindingOptions go = o.grid;
    go.exact_memory_limit = o.memory_limit;
    GridBinding b = GridBinding::bind(rest.V, nb, x, values, exact, probe, go);
    if (o.progress) o.progress(static_cast<std::size_t>(g.size()), static_cast<std::size_t>(g.size()));
    return b;
  }
};

CageDeformer::CageDeformer(const Mesh& rest_cage, const CageDeformerOptions& options)
    : impl_(std::make_unique<Impl>()) {
  if (options.coords == Coords::Green && options.outside == Outside::Deform)
    throw InvalidInput("Green coordinates are defined inside the cage only: use outside keep or drop with them");
  impl_->rest = rest_cage;
  impl_->o = options;
  // The evaluators check the cage (closed, manifold, outward): the only check of the rest cage.
  if (options.coords == Coords::Mvc)
    impl_->mvc.emplace(rest_cage, options.cage_name);
  else
    impl_->green.emplace(rest_cage, options.cage_name);
}

CageDeformer::~CageDeformer() = default;
CageDeformer::CageDeformer(CageDeformer&&) noexcept = default;
CageDeformer& CageDeformer::operator=(CageDeformer&&) noexcept = default;

const Mesh& CageDeformer::rest_cage() const { return impl_->rest; }
const CageDeformerOptions& CageDeformer::options() const { return impl_->o; }
bool CageDeformer::bound() const { return impl_->bound; }
const BindStats& CageDeformer::bind_stats() const { return impl_->stats; }
const CageBinding* CageDeformer::binding() const { return impl_->whole ? &*impl_->whole : nullptr; }

void CageDeformer::check_target(const Mesh& target, const std::string& target_name) const {
  check_cage_target(impl_->rest, target, impl_->o.cage_name, target_name);
}

const BindStats& CageDeformer::bind(const Gaussians& g) {
  Impl& m = *impl_;
  const auto t0 = Clock::now();
  const std::size_t n = static_cast<std::size_t>(g.size());
  const std::size_t nb =
      static_cast<std::size_t>(m.rest.V.rows() + (m.o.coords == Coords::Green ? m.rest.F.rows() : 0));
  m.whole.reset();
  m.grid.reset();
  m.prepared.reset();
  m.last_target.reset();
  m.bound = false;
  m.stats = {};
  m.stats.gaussians = n;
  m.stats.basis = nb;
  m.stats.bytes = n * CageBinding::bytes_per_point(nb);
  m.key = detail::binding_key(g, m.rest, m.o.coords);
  m.centres = detail::centres_check(g);
  m.chunk = CageBinding::chunk_points(m.o.memory_limit, nb);
  m.stats.chunked = m.chunk < n;
  if (m.o.binding == BindingKind::Grid && !m.grid_declined && !is_exact_cache(m.o.bind_cache)) {
    // The cache file: read when it exists (made for this scene, cage, coordinates and grid
    // options), else bound and written.
    if (!m.o.bind_cache.empty() && std::filesystem::exists(m.o.bind_cache)) {
      m.grid = GridBinding::load(m.o.bind_cache, m.key, m.o.grid);
      m.stats.cache_read = true;
    } else {
      m.grid = m.bind_grid(g);
      if (m.grid->stats().declined) {
        // No grid for this scene and its exact binding exceeds the memory limit: the exact
        // binding's own way (chunks, its cache file) instead.
        m.grid.reset();
        m.grid_declined = true;
        const BindStats& exact = bind(g);
        m.grid_declined = false;
        return exact;
      }
      if (!m.o.bind_cache.empty()) {
        m.grid->save(m.o.bind_cache, m.key, m.o.grid);
        m.stats.cache_written = true;
      }
    }
    m.stats.grid = true;
    m.stats.grid_stats = m.grid->stats();
    m.stats.bytes = m.grid->stats().bytes;
    m.stats.chunked = false;
    m.bound = true;
    m.stats.seconds = since(t0);
    return m.stats;
  }
  const bool have_cache = !m.o.bind_cache.empty() && std::filesystem::exists(m.o.bind_cache);
  m.write_cache_on_deform = false;
  if (have_cache) {
    BindingReader reader(m.o.bind_cache, m.key);  // validates the header against this scene and cage
    if (!m.stats.chunked) {
      m.whole = reader.read(0, n);
      if (m.o.progress) m.o.progress(n, n);
    }
    m.stats.cache_read = true;
  } else if (!m.stats.chunked) {
    m.whole = m.bind_points(g, 0, n, n);
    if (!m.o.bind_cache.empty()) {
      BindingWriter writer(m.o.bind_cache, m.key);
      writer.append(*m.whole);
      writer.commit();
      m.stats.cache_written = true;
    }
  } else {
    // Too large to hold: bound (and the cache written) chunk by chunk in deform().
    m.write_cache_on_deform = !m.o.bind_cache.empty();
  }
  m.bound = true;
  m.stats.seconds = since(t0);
  return m.stats;
}

const BindStats& CageDeformer::adopt(const Gaussians& g, CageBinding binding) {
  Impl& m = *impl_;
  const auto t0 = Clock::now();
  if (!m.mvc) throw InvalidInput("CageDeformer::adopt: a binding from elsewhere needs a mean value deformer");
  if (binding.points() != g.size() || binding.basis() != m.rest.V.rows())
    throw InvalidInput("CageDeformer::adopt: a binding of " + std::to_string(binding.points()) + " points over " +
                       std::to_string(binding.basis()) + " basis elements for " + std::to_string(g.size()) +
                       " Gaussians and a cage of " + std::to_string(m.rest.V.rows()) + " vertices");
  const std::size_t n = static_cast<std::size_t>(g.size()), nb = static_cast<std::size_t>(binding.basis());
  m.stats = {};
  m.stats.gaussians = n;
  m.stats.basis = nb;
  m.stats.bytes = binding.bytes();
  m.key = detail::binding_key(g, m.rest, m.o.coords);
  m.centres = detail::centres_check(g);
  m.chunk = n;
  m.write_cache_on_deform = false;
  m.whole = std::move(binding);
  m.bound = true;
  m.stats.seconds = since(t0);
  return m.stats;
}

DeformStats CageDeformer::deform(const Mesh& target, Gaussians& g, std::vector<Eigen::Matrix3d>& js) {
  check_gradient_use("deform (with J Σ)");
  js.resize(static_cast<std::size_t>(g.size()));
  return deform_impl(target, nullptr, g, "target", &js);
}

DeformStats CageDeformer::deform(const Mesh& target, Gaussians& g, const std::string& target_name) {
  return deform_impl(target, nullptr, g, target_name, nullptr);
}

DeformStats CageDeformer::deform_impl(const Mesh& target, const Gaussians* from, Gaussians& g,
                                      const std::string& target_name, std::vector<Eigen::Matrix3d>* js) {
  Impl& m = *impl_;
  const auto t0 = Clock::now();
  if (!m.bound) throw InvalidInput("CageDeformer::deform: bind a scene first");
  check_target(target, target_name);
  const Gaussians& bound = from ? *from : g;  // (g is from's copy to be, or the scene itself)
  const std::size_t n = static_cast<std::size_t>(bound.size());
  if (n != m.stats.gaussians || detail::centres_check(bound) != m.centres)
    throw InvalidInput("CageDeformer::deform: the scene is not the one bound (" + std::to_string(n) + " Gaussians, " +
                       std::to_string(m.stats.gaussians) +
                       " bound, or moved centres): deform a copy of the rest scene");
  const Eigen::MatrixX3d delta = detail::basis_displacement(m.rest, target, m.o.coords);
  DeformStats st;
  st.binding_bytes = m.stats.bytes;
  st.grid = m.stats.grid;
  st.grid_stats = m.stats.grid_stats;
  std::vector<char> keep(n, 1);
  if (m.grid) {
    if (m.prepared) {
      st.rows_changed = m.grid->update(*m.prepared, delta);
      st.incremental = m.prepared->incremental;
    } else {
      m.prepared = m.grid->prepare(delta);
      st.rows_changed = static_cast<std::size_t>(delta.rows());
    }
    if (from && !same_shape(*from, g)) {
      copy_scene(*from, g);
      from = nullptr;
    }
    if (from) {  // rest into out: what the transport does not write, copied
      copy_rest(*from, g);
      apply_grid(from, g, *m.grid, *m.prepared, m.o.outside, keep, st);
    } else {
      apply_grid(nullptr, g, *m.grid, *m.prepared, m.o.outside, keep, st);
    }
    st.chunks = 1;
    st.cache_read = m.stats.cache_read;
    st.cache_written = m.stats.cache_written;
  } else if (m.whole) {
    if (from) copy_scene(*from, g);
    apply_binding(g, 0, *m.whole, delta, m.o.outside, keep, st, js);
    st.chunks = 1;
    st.cache_read = m.stats.cache_read;
    st.cache_written = m.stats.cache_written;
  } else {
    if (from) copy_scene(*from, g);
    std::optional<BindingReader> reader;
    std::optional<BindingWriter> writer;
    if (m.write_cache_on_deform)
      writer.emplace(m.o.bind_cache, m.key);
    else if (!m.o.bind_cache.empty())
      reader.emplace(m.o.bind_cache, m.key);
    for (std::size_t first = 0; first < n; first += m.chunk) {
      const std::size_t count = std::min(m.chunk, n - first);
      const auto tb = Clock::now();
      CageBinding b;
      if (reader) {
        b = reader->read(first, count);
        if (m.o.progress) m.o.progress(first + count, n);
      } else {
        b = m.bind_points(g, first, count, n);
        if (writer) writer->append(b);
      }
      st.bind_seconds += since(tb);
      apply_binding(g, first, b, delta, m.o.outside, keep, st);
      ++st.chunks;
    }
    st.cache_read = reader.has_value();
    if (writer) {
      writer->commit();
      st.cache_written = true;
      m.write_cache_on_deform = false;  // later deforms read it
    }
  }
  detail::count_and_drop(g, keep, st);
  m.last_target = target;
  st.seconds = since(t0);
  return st;
}

DeformStats CageDeformer::deform(const Mesh& target, const Gaussians& rest, Gaussians& out,
                                 const std::string& target_name) {
  if (&rest == &out) return deform(target, out, target_name);
  return deform_impl(target, &rest, out, target_name, nullptr);
}

DeformStats CageDeformer::update(const std::vector<int>& moved, const Eigen::MatrixX3d& positions,
                                 const Gaussians& rest, Gaussians& out) {
  Impl& m = *impl_;
  if (!m.last_target) throw InvalidInput("CageDeformer::update: deform to a target first");
  if (positions.rows() != static_cast<Eigen::Index>(moved.size()))
    throw InvalidInput("CageDeformer::update: " + std::to_string(moved.size()) + " vertices moved, " +
                       std::to_string(positions.rows()) + " positions");
  Mesh target = *m.last_target;
  for (std::size_t k = 0; k < moved.size(); ++k) {
    if (moved[k] < 0 || moved[k] >= target.V.rows())
      throw InvalidInput("CageDeformer::update: vertex " + std::to_string(moved[k]) + " of a cage of " +
                         std::to_string(target.V.rows()));
    if (!positions.row(static_cast<Eigen::Index>(k)).allFinite())
      throw InvalidInput("CageDeformer::update: vertex " + std::to_string(moved[k]) +
                         " moved to a non-finite position");
    target.V.row(moved[k]) = positions.row(static_cast<Eigen::Index>(k));
  }
  return deform(target, rest, out);
}

const Mesh& CageDeformer::last_target() const {
  if (!impl_->last_target) throw InvalidInput("CageDeformer::last_target: no deform yet");
  return *impl_->last_target;
}

namespace {
// J of the binding at point i for the displacement delta.
Eigen::Matrix3d binding_jacobian(const float* k, const Eigen::MatrixX3d& delta) {
  Eigen::Matrix3d J = Eigen::Matrix3d::Identity();
  for (Eigen::Index j = 0; j < delta.rows(); ++j)
    J += delta.row(j).transpose() * Eigen::RowVector3d(k[4 * j + 1], k[4 * j + 2], k[4 * j + 3]);
  return J;
}
// The symmetric matrix of a six-entry covariance gradient (off-diagonal entries split in two).
Eigen::Matrix3d symmetric_gradient(const double* gc) {
  Eigen::Matrix3d G;
  G << gc[0], gc[1] / 2, gc[2] / 2, gc[1] / 2, gc[3], gc[4] / 2, gc[2] / 2, gc[4] / 2, gc[5];
  return G;
}
}  // namespace

void CageDeformer::check_gradient_use(const char* what) const {
  const Impl& m = *impl_;
  const std::string w = std::string("CageDeformer::") + what;
  if (m.o.coords != Coords::Mvc) throw InvalidInput(w + ": mean value coordinates only");
  if (m.o.outside == Outside::Drop)
    throw InvalidInput(w + ": with outside drop the deformed scene's Gaussians are not the bound ones");
  if (m.grid) throw InvalidInput(w + ": the exact binding only (BindingKind::Exact)");
  if (!m.whole) throw InvalidInput(w + ": bind a scene within the memory limit first");
}

std::vector<Eigen::Matrix3d> CageDeformer::jacobian_times_covariance(const Gaussians& rest, const Mesh& target) const {
  const Impl& m = *impl_;
  check_gradient_use("jacobian_times_covariance");
  check_target(target);
  if (rest.size() != m.whole->points())
    throw InvalidInput("CageDeformer::jacobian_times_covariance: " + std::to_string(rest.size()) + " Gaussians, " +
                       std::to_string(m.whole->points()) + " bound");
  const Eigen::MatrixX3d delta = detail::basis_displacement(m.rest, target, m.o.coords);
  const CageBinding& b = *m.whole;
  std::vector<Eigen::Matrix3d> js(static_cast<std::size_t>(rest.size()));
  tbb::parallel_for(Eigen::Index(0), rest.size(), [&](Eigen::Index i) {
    js[static_cast<std::size_t>(i)] = binding_jacobian(b.coefficients(i), delta) * covariance(rest, i).cast<double>();
  });
  return js;
}

Eigen::MatrixXd CageDeformer::vertex_jacobian(const Gaussians& rest, const Mesh& target, const Gaussians& deformed,
                                              const Camera& cam, const RasterOptions& o,
                                              const PixelJacobians& pj) const {
  return vertex_jacobian(rest, target, deformed, cam, o, pj, {});
}

Eigen::MatrixXd CageDeformer::vertex_jacobian(const Gaussians& rest, const Mesh& target, const Gaussians& deformed,
                                              const Camera& cam, const RasterOptions& o, const PixelJacobians& pj,
                                              const std::vector<Eigen::Matrix3d>& js) const {
  const Impl& m = *impl_;
  check_gradient_use("vertex_jacobian");
  check_target(target);
  const Eigen::Index n = rest.size(), V = m.rest.V.rows();
  if (n != m.whole->points() || deformed.size() != n)
    throw InvalidInput("CageDeformer::vertex_jacobian: the scenes are not the bound one (" +
                       std::to_string(deformed.size()) + " Gaussians, " + std::to_string(m.whole->points()) +
                       " bound)");
  const Eigen::MatrixX3d delta = detail::basis_displacement(m.rest, target, m.o.coords);
  const CageBinding& b = *m.whole;
  // Per Gaussian that appears: its projection Jacobian and J Σ (rest Σ), computed once.
  // (Marked in parallel, then numbered in Gaussian order: the entries are millions, a serial
  // pass over them waited on memory for a fifth of a fit.)
  std::vector<std::uint8_t> seen(static_cast<std::size_t>(n), 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pj.gaussian.size(), 1 << 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t e = r.begin(); e != r.end(); ++e)
                        std::atomic_ref<std::uint8_t>(seen[pj.gaussian[e]]).store(1, std::memory_order_relaxed);
                    });
  std::vector<std::int32_t> slot(static_cast<std::size_t>(n), -1);
  std::vector<std::uint32_t> used;
  for (std::size_t i = 0; i < seen.size(); ++i)
    if (seen[i]) slot[i] = static_cast<std::int32_t>(used.size()), used.push_back(static_cast<std::uint32_t>(i));
  std::vector<ProjectionJacobian> P(used.size());
  std::vector<Eigen::Matrix3d> JS(used.size());
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, used.size(), 256), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t u = r.begin(); u != r.end(); ++u) {
          if (u + 8 < r.end()) {  // (the used Gaussians are scattered: fetch ahead what each reads)
            const Eigen::Index a = used[u + 8];
            __builtin_prefetch(deformed.means.row(a).data());
            __builtin_prefetch(deformed.rotations.row(a).data());
            __builtin_prefetch(deformed.log_scales.row(a).data());
            if (!js.empty())
              __builtin_prefetch(js[static_cast<std::size_t>(a)].data()),
                  __builtin_prefetch(js[static_cast<std::size_t>(a)].data() + 8);
          }
          const Eigen::Index i = used[u];
          P[u] = projection_jacobian(deformed, i, cam, o);
          JS[u] = js.empty()
                      ? Eigen::Matrix3d(binding_jacobian(b.coefficients(i), delta) * covariance(rest, i).cast<double>())
                      : js[static_cast<std::size_t>(i)];
        }
      });
  const std::size_t rows = pj.start.empty() ? 0 : pj.start.size() - 1;
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(rows), 3 * V);
  // Row r: Σ over its entries of (c_j gm + A ∇c_j) for every vertex j, i.e. the entry's matrix
  // W = [gm | A] (3×4) times vertex j's record (c_j, ∇c_j). Written over all vertices at once,
  // three rows of accumulators (one per axis) and each record's four coefficients as four
  // strided streams, so the compiler runs it a register of vertices at a time (a 4×4 product
  // per vertex spent its time in shuffles); the records (16 bytes per vertex, the whole binding
  // hundreds of MB) are fetched an entry ahead. Both: 61 → 47 ms per call on the creature's fit.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rows, 16), [&](const tbb::blocked_range<std::size_t>& range) {
    std::vector<double> acc(static_cast<std::size_t>(3 * V));
    for (std::size_t r = range.begin(); r != range.end(); ++r) {
      std::fill(acc.begin(), acc.end(), 0.0);
      double* __restrict a0 = acc.data();
      double* __restrict a1 = a0 + V;
      double* __restrict a2 = a1 + V;
      for (std::size_t e = pj.start[r]; e < pj.start[r + 1]; ++e) {
        if (e + 1 < pj.gaussian.size()) {  // the next entry's record, while this one runs
          const char* next = reinterpret_cast<const char*>(b.coefficients(pj.gaussian[e + 1]));
          for (Eigen::Index off = 0; off < 16 * V + 4; off += 64) __builtin_prefetch(next + off);
        }
        if (e + 2 < pj.gaussian.size()) {  // and two entries ahead, its projection Jacobian and J Σ
          const std::size_t u2 = static_cast<std::size_t>(slot[pj.gaussian[e + 2]]);
          const char* pp = reinterpret_cast<const char*>(&P[u2]);
          for (int off = 0; off < int(sizeof(ProjectionJacobian)); off += 64) __builtin_prefetch(pp + off);
          __builtin_prefetch(JS[u2].data()), __builtin_prefetch(JS[u2].data() + 8);
        }
        // (The inside flag ends the record: read here, with it, it costs nothing; read for
        // every Gaussian beforehand it was a cache miss each, a fifth of the call.)
        if (b.inside(pj.gaussian[e]) < 0.5f && m.o.outside != Outside::Deform) continue;
        const std::size_t u = static_cast<std::size_t>(slot[pj.gaussian[e]]);
        const Eigen::Matrix<double, 1, 9> g9 = Eigen::Map<const Eigen::Matrix<double, 1, 6>>(pj.d[e].data()) * P[u];
        const Eigen::Matrix3d A = 2 * symmetric_gradient(g9.data() + 3) * JS[u];
        const double w00 = g9(0), w01 = A(0, 0), w02 = A(0, 1), w03 = A(0, 2);
        const double w10 = g9(1), w11 = A(1, 0), w12 = A(1, 1), w13 = A(1, 2);
        const double w20 = g9(2), w21 = A(2, 0), w22 = A(2, 1), w23 = A(2, 2);
        const float* __restrict k = b.coefficients(pj.gaussian[e]);
        for (Eigen::Index j = 0; j < V; ++j) {
          const double c = k[4 * j], g0 = k[4 * j + 1], g1 = k[4 * j + 2], g2 = k[4 * j + 3];
          a0[j] += w00 * c + w01 * g0 + w02 * g1 + w03 * g2;
          a1[j] += w10 * c + w11 * g0 + w12 * g1 + w13 * g2;
          a2[j] += w20 * c + w21 * g0 + w22 * g1 + w23 * g2;
        }
      }
      for (Eigen::Index j = 0; j < V; ++j) {
        out(static_cast<Eigen::Index>(r), 3 * j) = a0[j];
        out(static_cast<Eigen::Index>(r), 3 * j + 1) = a1[j];
        out(static_cast<Eigen::Index>(r), 3 * j + 2) = a2[j];
      }
    }
  });
  return out;
}

Eigen::MatrixX3d CageDeformer::vertex_gradient(const Gaussians& rest, const Mesh& target,
                                               const SilhouetteGradients& grads) const {
  const Impl& m = *impl_;
  check_gradient_use("vertex_gradient");
  check_target(target);
  const Eigen::Index n = rest.size(), V = m.rest.V.rows();
  if (n != m.whole->points() || grads.mean.rows() != n || grads.cov.rows() != n)
    throw InvalidInput("CageDeformer::vertex_gradient: " + std::to_string(grads.mean.rows()) + " gradients for " +
                       std::to_string(n) + " Gaussians, " + std::to_string(m.whole->points()) + " bound");
  const Eigen::MatrixX3d delta = detail::basis_displacement(m.rest, target, m.o.coords);
  // Fixed chunks summed in order: the result does not depend on the thread count.
  constexpr Eigen::Index kChunk = 2048;
  const Eigen::Index chunks = (n + kChunk - 1) / kChunk;
  std::vector<Eigen::MatrixX3d> part(static_cast<std::size_t>(chunks));
  const CageBinding& b = *m.whole;
  tbb::parallel_for(Eigen::Index(0), chunks, [&](Eigen::Index c) {
    Eigen::MatrixX3d acc = Eigen::MatrixX3d::Zero(V, 3);
    for (Eigen::Index i = c * kChunk; i < std::min(n, (c + 1) * kChunk); ++i) {
      if (b.inside(i) < 0.5f && m.o.outside != Outside::Deform) continue;  // kept where it was
      const Eigen::Vector3d gm = grads.mean.row(i).transpose();
      const auto& gc = grads.cov.row(i);
      if (gm.isZero(0) && gc.isZero(0)) continue;
      const float* k = b.coefficients(i);
      const Eigen::Matrix<double, 1, 6> gcv = gc;
      const Eigen::Matrix3d A =
          2 * symmetric_gradient(gcv.data()) * binding_jacobian(k, delta) * covariance(rest, i).cast<double>();
      for (Eigen::Index j = 0; j < V; ++j) {
        const Eigen::Vector3d grad_c(k[4 * j + 1], k[4 * j + 2], k[4 * j + 3]);
        acc.row(j) += (double(k[4 * j]) * gm + A * grad_c).transpose();
      }
    }
    part[static_cast<std::size_t>(c)] = std::move(acc);
  });
  Eigen::MatrixX3d out = Eigen::MatrixX3d::Zero(V, 3);
  for (const Eigen::MatrixX3d& p : part) out += p;
  return out;
}

void CageDeformer::save(const std::filesystem::path& path) const {
  const Impl& m = *impl_;
  if (m.grid) {
    m.grid->save(path, m.key, m.o.grid);
    return;
  }
  if (!m.whole)
    throw InvalidInput(path.string() +
                       ": no binding held in memory to save (bind a scene within the memory limit first)");
  BindingWriter writer(path, m.key);
  writer.append(*m.whole);
  writer.commit();
}

}  // namespace sd

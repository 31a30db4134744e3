#include <sd/core/coords/check.h>
#include <sd/core/coords/green.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/splat/deform.h>
#include <sd/splat/transport.h>

#include <Eigen/Geometry>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <optional>
#include <chrono>
#include <cmath>
#include <vector>

namespace sd {

void check_cage_pair(const Mesh& cage, const Mesh& target, const std::string& cage_name, const std::string& target_name) {
  check_cage(cage, cage_name);
  if (target.V.rows() != cage.V.rows())
    throw InvalidInput(target_name + " has " + std::to_string(target.V.rows()) + " vertices, " + cage_name + " has " +
                       std::to_string(cage.V.rows()));
  if (target.F.rows() != cage.F.rows() || target.F != cage.F)
    throw InvalidInput(target_name + " does not have the faces of " + cage_name + " (" + std::to_string(target.F.rows()) + " vs " +
                       std::to_string(cage.F.rows()) + " faces, or a different order): export it keeping the vertex order");
  if (!target.V.allFinite()) throw InvalidInput(target_name + ": non-finite vertex coordinates");
}

std::uint64_t gaussians_fingerprint(const Gaussians& g) {
  const std::uint64_t n = static_cast<std::uint64_t>(g.size());
  return fingerprint(g.means.data(), sizeof(float) * static_cast<std::size_t>(g.means.size()), fingerprint(&n, sizeof n));
}

BindingKey binding_key(const Gaussians& g, const Mesh& cage, Coords coords) {
  const std::uint64_t basis = static_cast<std::uint64_t>(cage.V.rows() + (coords == Coords::Green ? cage.F.rows() : 0));
  const std::uint64_t kind = coords == Coords::Green ? 2 : 1;
  return {static_cast<std::uint64_t>(g.size()), basis, gaussians_fingerprint(g), fingerprint(&kind, sizeof kind, cage_fingerprint(cage))};
}

Eigen::MatrixX3d basis_displacement(const Mesh& cage, const Mesh& target, Coords coords) {
  if (coords == Coords::Mvc) return target.V - cage.V;
  const Eigen::Index nv = cage.V.rows(), nf = cage.F.rows();
  Eigen::MatrixX3d d(nv + nf, 3);
  d.topRows(nv) = target.V - cage.V;
  const Eigen::VectorXd s = GreenEvaluator::stretch(cage, target);
  d.bottomRows(nf) = (GreenEvaluator::normals(target).array().colwise() * s.array()).matrix() - GreenEvaluator::normals(cage);
  return d;
}

namespace {
Eigen::MatrixX3d centres(const Gaussians& g, std::size_t first, std::size_t count) {
  return g.means.middleRows(static_cast<Eigen::Index>(first), static_cast<Eigen::Index>(count)).cast<double>();
}

// Per-range statistics of moved Gaussians, merged under a lock.
struct MoveStats {
  std::size_t moved = 0, inverted = 0, inside = 0;
  double det_min = 1e300, det_max = -1e300, disp_max = 0, disp_sum = 0;
  void add(const Eigen::Matrix3d& J, const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
    const double d = J.determinant();
    ++moved;
    inverted += !(d > 0);
    det_min = std::min(det_min, d), det_max = std::max(det_max, d);
    const double m = (to - from).norm();
    disp_max = std::max(disp_max, m);
    disp_sum += m;
  }
  void merge(const MoveStats& o) {
    moved += o.moved, inverted += o.inverted, inside += o.inside;
    det_min = std::min(det_min, o.det_min), det_max = std::max(det_max, o.det_max);
    disp_max = std::max(disp_max, o.disp_max), disp_sum += o.disp_sum;
  }
  // Adds to `st` (called once per chunk; the mean is over every chunk's moved Gaussians).
  void into(DeformStats& st, std::size_t& moved_before) const {
    if (moved) {
      const bool first = moved_before == 0;
      st.det_min = first ? det_min : std::min(st.det_min, det_min);
      st.det_max = first ? det_max : std::max(st.det_max, det_max);
      st.displacement_mean = (st.displacement_mean * static_cast<double>(moved_before) + disp_sum) / static_cast<double>(moved_before + moved);
      st.displacement_max = std::max(st.displacement_max, disp_max);
      moved_before += moved;
    }
    st.inverted += inverted;
  }
};

void count_and_drop(Gaussians& g, const std::vector<char>& keep, DeformStats& st) {
  std::size_t dropped = 0;
  for (char k : keep) dropped += !k;
  st.dropped = dropped;
  if (dropped) g.filter(std::vector<bool>(keep.begin(), keep.end()));
}
}  // namespace

CageBinding bind_gaussians(const Gaussians& g, const MvcEvaluator& mvc, const std::function<void(std::size_t, std::size_t)>& progress) {
  return CageBinding::bind(mvc, centres(g, 0, static_cast<std::size_t>(g.size())), progress);
}

void apply_binding(Gaussians& g, std::size_t first, const CageBinding& b, const Eigen::MatrixX3d& delta, const DeformOptions& o,
                   std::vector<char>& keep, DeformStats& st) {
  if (b.basis() != delta.rows() || first + static_cast<std::size_t>(b.points()) > static_cast<std::size_t>(g.size()) ||
      keep.size() != static_cast<std::size_t>(g.size()))
    throw InvalidInput("deform_gaussians: the binding does not match the scene and cage");
  const std::size_t n = static_cast<std::size_t>(b.points());
  MoveStats all;
  std::mutex lock;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const tbb::blocked_range<std::size_t>& r) {
    MoveStats ms;
    for (std::size_t t = r.begin(); t != r.end(); ++t) {
      const Eigen::Index ii = static_cast<Eigen::Index>(first + t);
      const bool is_in = b.inside(static_cast<Eigen::Index>(t)) >= 0.5f;
      ms.inside += is_in;
      if (!is_in && o.outside != Outside::Deform) {
        keep[first + t] = o.outside == Outside::Keep;
        continue;
      }
      const Eigen::Vector3d x = g.means.row(ii).cast<double>().transpose();
      Eigen::Vector3d mu;
      Eigen::Matrix3d J;
      b.map(static_cast<Eigen::Index>(t), x, delta, mu, &J);
      transport_gaussian(g, ii, mu, J);
      ms.add(J, x, mu);
    }
    const std::lock_guard<std::mutex> guard(lock);
    all.merge(ms);
  });
  st.gaussians += n;
  st.inside += all.inside;
  if (o.outside == Outside::Keep) st.outside_kept += n - all.inside;
  if (o.outside == Outside::Deform) st.outside_deformed += n - all.inside;
  all.into(st, st.moved);
}

void deform_gaussians(Gaussians& g, const Mesh& cage, const Mesh& target, const DeformOptions& o, DeformStats* stats) {
  const auto t0 = std::chrono::steady_clock::now();
  check_cage_pair(cage, target);
  if (o.coords == Coords::Green && o.outside == Outside::Deform)
    throw InvalidInput("Green coordinates are defined inside the cage only: use outside keep or drop with them");
  std::optional<MvcEvaluator> mvc;
  std::optional<GreenEvaluator> green;
  if (o.coords == Coords::Mvc) mvc.emplace(cage);
  else green.emplace(cage);
  const Eigen::MatrixX3d delta = basis_displacement(cage, target, o.coords);
  DeformStats st;
  const std::size_t n = static_cast<std::size_t>(g.size()), nb = static_cast<std::size_t>(delta.rows());
  std::vector<char> keep(n, 1);
  auto seconds = [](std::chrono::steady_clock::time_point a) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count();
  };
  if (o.jacobian == JacobianMode::Exact) {
    const std::size_t chunk = CageBinding::chunk_points(o.memory_limit, nb);
    const BindingKey key = binding_key(g, cage, o.coords);
    st.binding_bytes = n * CageBinding::bytes_per_point(nb);
    std::optional<BindingReader> reader;
    std::optional<BindingWriter> writer;
    if (!o.bind_cache.empty()) {
      if (std::filesystem::exists(o.bind_cache)) {
        reader.emplace(o.bind_cache, key);
        st.cache_read = true;
      } else {
        writer.emplace(o.bind_cache, key);
      }
    }
    for (std::size_t first = 0; first < n; first += chunk) {
      const std::size_t count = std::min(chunk, n - first);
      const auto tb = std::chrono::steady_clock::now();
      CageBinding b;
      if (reader) {
        b = reader->read(first, count);
        if (o.progress) o.progress(first + count, n);
      } else {
        std::function<void(std::size_t, std::size_t)> report;
        if (o.progress) report = [&](std::size_t done, std::size_t) { o.progress(first + done, n); };
        b = mvc ? CageBinding::bind(*mvc, centres(g, first, count), report) : CageBinding::bind(*green, centres(g, first, count), report);
        if (writer) writer->append(b);
      }
      st.bind_seconds += seconds(tb);
      apply_binding(g, first, b, delta, o, keep, st);
      ++st.chunks;
    }
    if (writer) {
      writer->commit();
      st.cache_written = true;
    }
    count_and_drop(g, keep, st);
    st.seconds = seconds(t0);
    if (stats) *stats = st;
    return;
  }
  if (!(o.axis_step > 0)) throw InvalidInput("deform_gaussians: axis_step must be positive");
  std::vector<char> inside(n);
  MoveStats all;
  std::mutex lock, progress_lock;
  std::atomic<std::size_t> done{0};
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 32), [&](const tbb::blocked_range<std::size_t>& r) {
    MvcEvaluator::Scratch s;
    GreenEvaluator::Scratch gs;
    Eigen::VectorXd w0(static_cast<Eigen::Index>(nb)), wp(w0.size()), wm(w0.size());
    // The coordinates at x (φ then ψ for Green); returns the inside test.
    auto coords = [&](const Eigen::Vector3d& x, Eigen::VectorXd& w) {
      return mvc ? mvc->evaluate(x, w.data(), nullptr, s, true) : green->evaluate(x, w.data(), w.data() + cage.V.rows(), gs);
    };
    MoveStats ms;
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Eigen::Index ii = static_cast<Eigen::Index>(i);
      const Eigen::Vector3d mu = g.means.row(ii).cast<double>().transpose();
      inside[i] = coords(mu, w0) >= 0.5;
      if (!inside[i] && o.outside != Outside::Deform) {
        keep[i] = o.outside == Outside::Keep;
        continue;
      }
      Eigen::Quaterniond q(g.rotations(ii, 0), g.rotations(ii, 1), g.rotations(ii, 2), g.rotations(ii, 3));
      const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
      // Displacement form: an unchanged cage leaves the Gaussian exactly where it is.
      const Eigen::Vector3d mu2 = mu + (w0.transpose() * delta).transpose();
      // J·(R e_k) by central differences along axis k, offset axis_step·σ_k.
      Eigen::Matrix3d JR;
      for (int k = 0; k < 3; ++k) {
        const double h = o.axis_step * std::exp(static_cast<double>(g.log_scales(ii, k)));
        const Eigen::Vector3d a = h * R.col(k);
        coords(mu + a, wp);
        coords(mu - a, wm);
        JR.col(k) = R.col(k) + ((wp - wm).transpose() * delta).transpose() / (2 * h);
      }
      const Eigen::Matrix3d J = JR * R.transpose();
      transport_gaussian(g, ii, mu2, J);
      ms.add(J, mu, mu2);
    }
    {
      const std::lock_guard<std::mutex> guard(lock);
      all.merge(ms);
    }
    const std::size_t now = done.fetch_add(r.size()) + r.size();
    if (o.progress) {
      std::unique_lock<std::mutex> report(progress_lock, std::try_to_lock);
      if (report.owns_lock()) o.progress(now, n);
    }
  });
  if (o.progress) o.progress(n, n);
  st.gaussians = n;
  for (char c : inside) st.inside += c;
  if (o.outside == Outside::Keep) st.outside_kept = n - st.inside;
  if (o.outside == Outside::Deform) st.outside_deformed = n - st.inside;
  all.into(st, st.moved);
  count_and_drop(g, keep, st);
  st.seconds = seconds(t0);
  if (stats) *stats = st;
}

}  // namespace sd

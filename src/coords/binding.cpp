#include <fcntl.h>
#include <sd/core/checksum.h>
#include <sd/core/coords/binding.h>
#include <sd/core/coords/mean_value.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sys/mman.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <mutex>

namespace sd {

std::uint64_t fingerprint(const void* data, std::size_t bytes, std::uint64_t h) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < bytes; ++i) h = (h ^ p[i]) * 1099511628211ull;
  return h;
}

std::uint64_t cage_fingerprint(const Mesh& cage) {
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> V = cage.V;
  const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> F = cage.F;
  const std::uint64_t h = fingerprint(V.data(), sizeof(double) * static_cast<std::size_t>(V.size()));
  return fingerprint(F.data(), sizeof(int) * static_cast<std::size_t>(F.size()), h);
}

FloatArray& FloatArray::operator=(FloatArray&& o) noexcept {
  if (this != &o) {
    release();
    p_ = o.p_, n_ = o.n_, map_base_ = o.map_base_, map_len_ = o.map_len_;
    o.p_ = nullptr, o.n_ = 0, o.map_base_ = nullptr, o.map_len_ = 0;
  }
  return *this;
}

void FloatArray::release() {
  if (map_base_)
    ::munmap(map_base_, map_len_);
  else
    delete[] p_;
  p_ = nullptr, n_ = 0, map_base_ = nullptr, map_len_ = 0;
}

void FloatArray::allocate(std::size_t n) {
  release();
  p_ = n ? new float[n] : nullptr;  // default-initialized: no zeroing
  n_ = n;
  const std::size_t bytes = n * sizeof(float);
  if (bytes >= (std::size_t(8) << 20)) {
    constexpr std::uintptr_t kHuge = std::uintptr_t(1) << 21;
    const auto b = (reinterpret_cast<std::uintptr_t>(p_) + kHuge - 1) & ~(kHuge - 1);
    const auto e = (reinterpret_cast<std::uintptr_t>(p_) + bytes) & ~(kHuge - 1);
    if (e > b) ::madvise(reinterpret_cast<void*>(b), e - b, MADV_HUGEPAGE);
  }
}

bool FloatArray::map(int fd, std::uint64_t offset, std::size_t n) {
  release();
  if (n == 0) return true;
  const std::uint64_t page = static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
  const std::uint64_t start = offset / page * page, skip = offset - start;
  const std::size_t len = static_cast<std::size_t>(skip + n * sizeof(float));
  void* base = ::mmap(nullptr, len, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, static_cast<off_t>(start));
  if (base == MAP_FAILED) return false;
  ::madvise(base, len, MADV_SEQUENTIAL);
  map_base_ = base, map_len_ = len;
  p_ = reinterpret_cast<float*>(static_cast<char*>(base) + skip);
  n_ = n;
  return true;
}

std::size_t CageBinding::chunk_points(std::size_t memory_limit, std::size_t basis) {
  return std::max<std::size_t>(1, memory_limit / bytes_per_point(basis));
}

template <class Eval>
CageBinding CageBinding::bind_with(std::size_t nb, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                                   const std::function<void(std::size_t, std::size_t)>& progress, const Eval& eval) {
  const std::size_t n = static_cast<std::size_t>(points.rows());
  CageBinding b;
  b.n_ = static_cast<Eigen::Index>(n);
  b.nv_ = static_cast<Eigen::Index>(nb);
  b.data_.allocate(n * (4 * nb + 1));
  std::atomic<std::size_t> done{0};
  std::mutex report;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 256), [&](const tbb::blocked_range<std::size_t>& r) {
    typename Eval::Work work;
    std::vector<double> w(nb), g(3 * nb);
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      float* rec = b.data_.data() + b.record(static_cast<Eigen::Index>(i));
      rec[4 * nb] =
          static_cast<float>(eval(points.row(static_cast<Eigen::Index>(i)).transpose(), w.data(), g.data(), work));
      for (std::size_t j = 0; j < nb; ++j) {
        rec[4 * j] = static_cast<float>(w[j]);
        for (int a = 0; a < 3; ++a) rec[4 * j + 1 + a] = static_cast<float>(g[3 * j + a]);
      }
    }
    const std::size_t now = done.fetch_add(r.size()) + r.size();
    if (progress) {
      std::unique_lock<std::mutex> lock(report, std::try_to_lock);
      if (lock.owns_lock()) progress(now, n);
    }
  });
  if (progress) progress(n, n);
  return b;
}

namespace {
struct MvcEval {
  const MvcEvaluator& mvc;
  using Work = MvcEvaluator::Scratch;
  double operator()(const Eigen::Vector3d& x, double* w, double* g, Work& s) const {
    return mvc.evaluate(x, w, g, s, true);
  }
};
// Green coordinates (φ then ψ) and their gradients by central differences.
struct GreenEval {
  const GreenEvaluator& green;
  struct Work {
    GreenEvaluator::Scratch s;
    std::vector<double> p, m;
  };
  double operator()(const Eigen::Vector3d& x, double* w, double* g, Work& k) const {
    const std::size_t nv = static_cast<std::size_t>(green.vertices()),
                      nb = nv + static_cast<std::size_t>(green.faces());
    k.p.resize(nb), k.m.resize(nb);
    const double inside = green.evaluate(x, w, w + nv, k.s);
    const double h = 1e-5 * green.scale();
    for (int a = 0; a < 3; ++a) {
      Eigen::Vector3d xp = x, xm = x;
      xp(a) += h, xm(a) -= h;
      green.evaluate(xp, k.p.data(), k.p.data() + nv, k.s);
      green.evaluate(xm, k.m.data(), k.m.data() + nv, k.s);
      for (std::size_t j = 0; j < nb; ++j) g[3 * j + a] = (k.p[j] - k.m[j]) / (2 * h);
    }
    return inside >= 0.5 ? 1.0 : 0.0;
  }
};
}  // namespace

CageBinding CageBinding::bind(const MvcEvaluator& mvc, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                              const std::function<void(std::size_t, std::size_t)>& progress) {
  return bind_with(static_cast<std::size_t>(mvc.vertices()), points, progress, MvcEval{mvc});
}

CageBinding CageBinding::bind(const GreenEvaluator& green, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                              const std::function<void(std::size_t, std::size_t)>& progress) {
  return bind_with(static_cast<std::size_t>(green.vertices() + green.faces()), points, progress, GreenEval{green});
}

namespace {
struct FunctionEval {
  const CageBinding::Evaluator& eval;
  struct Work {};
  double operator()(const Eigen::Vector3d& x, double* w, double* g, Work&) const { return eval(x, w, g); }
};
}  // namespace

CageBinding CageBinding::bind(std::size_t basis, const Eigen::Ref<const Eigen::MatrixX3d>& points,
                              const Evaluator& eval, const std::function<void(std::size_t, std::size_t)>& progress) {
  return bind_with(basis, points, progress, FunctionEval{eval});
}

void CageBinding::map(Eigen::Index i, const Eigen::Vector3d& x, const Eigen::MatrixX3d& delta, Eigen::Vector3d& out,
                      Eigen::Matrix3d* J) const {
  const std::size_t nv = static_cast<std::size_t>(nv_);
  const double* dx = delta.data();  // column-major: x, then y, then z columns
  const double* dy = dx + nv;
  const double* dz = dy + nv;
  if (J) {
    double e[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (std::size_t t = 0; t < nv; ++t) add_term(i, static_cast<Eigen::Index>(t), dx[t], dy[t], dz[t], e);
    *J << 1 + e[3], e[4], e[5], e[6], 1 + e[7], e[8], e[9], e[10], 1 + e[11];
    out = x + Eigen::Vector3d(e[0], e[1], e[2]);
    return;
  }
  const float* rec = data_.data() + record(i);
  double p0 = 0, p1 = 0, p2 = 0;
  for (std::size_t t = 0; t < nv; ++t) {
    const double c = rec[4 * t];
    p0 += c * dx[t], p1 += c * dy[t], p2 += c * dz[t];
  }
  out = x + Eigen::Vector3d(p0, p1, p2);
}

namespace {
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
constexpr bool kCompareCrcs = false;  // fuzzing: mutations must reach the code behind the checksums
#else
constexpr bool kCompareCrcs = true;
#endif
constexpr char kMagic[8] = {'S', 'D', 'C', 'A', 'G', 'E', 'B', '\0'};
constexpr std::uint32_t kEndian = 0x01020304u;
struct Header {
  char magic[8];
  std::uint32_t version, endian;
  std::uint64_t n, basis;
  std::uint64_t points_fp, cage_fp;
  std::uint64_t reserved[2];
};
static_assert(sizeof(Header) == 64);
// After the data: a CRC-32 per block of kBlock bytes of it, the header's CRC-32, and this magic.
constexpr std::uint64_t kBlock = 4u << 20;
constexpr char kTrailerMagic[4] = {'C', 'R', 'C', '1'};
std::uint64_t block_count(std::uint64_t data_bytes) { return (data_bytes + kBlock - 1) / kBlock; }
}  // namespace

struct BindingWriter::Impl {
  AtomicFile file;
  BindingKey key;
  std::uint64_t written = 0;
  Header header{};
  std::vector<std::uint32_t> crcs;
  std::uint32_t crc = 0;       // of the block being filled
  std::uint64_t in_block = 0;  // its bytes so far
  explicit Impl(const std::filesystem::path& p) : file(p) {}
  void add(const char* p, std::uint64_t n) {
    while (n > 0) {
      const std::uint64_t take = std::min(n, kBlock - in_block);
      crc = crc32(p, take, crc);
      in_block += take, p += take, n -= take;
      if (in_block == kBlock) crcs.push_back(crc), crc = 0, in_block = 0;
    }
  }
};

BindingWriter::BindingWriter(const std::filesystem::path& path, const BindingKey& key)
    : impl_(std::make_unique<Impl>(path)) {
  impl_->key = key;
  Header h{};
  std::memcpy(h.magic, kMagic, 8);
  h.version = CageBinding::kVersion, h.endian = kEndian;
  h.n = key.points, h.basis = key.basis, h.points_fp = key.points_fingerprint, h.cage_fp = key.cage_fingerprint;
  impl_->header = h;
  impl_->file.stream().write(reinterpret_cast<const char*>(&h), sizeof h);
}

BindingWriter::~BindingWriter() = default;

void BindingWriter::append(const CageBinding& chunk) {
  if (static_cast<std::uint64_t>(chunk.basis()) != impl_->key.basis ||
      impl_->written + static_cast<std::uint64_t>(chunk.points()) > impl_->key.points)
    throw Error("BindingWriter: chunk does not fit the declared binding");
  const char* bytes = reinterpret_cast<const char*>(chunk.data_.data());
  impl_->file.stream().write(bytes, static_cast<std::streamsize>(chunk.bytes()));
  impl_->add(bytes, chunk.bytes());
  impl_->written += static_cast<std::uint64_t>(chunk.points());
}

void BindingWriter::commit() {
  Impl& m = *impl_;
  if (m.written != m.key.points) throw Error("BindingWriter: not every point was written");
  if (m.in_block > 0) m.crcs.push_back(m.crc), m.crc = 0, m.in_block = 0;
  std::vector<std::uint32_t> trailer = m.crcs;
  trailer.push_back(crc32(&m.header, sizeof m.header));
  std::uint32_t magic;
  std::memcpy(&magic, kTrailerMagic, 4);
  trailer.push_back(magic);
  m.file.stream().write(reinterpret_cast<const char*>(trailer.data()),
                        static_cast<std::streamsize>(4 * trailer.size()));
  m.file.commit();
}

BindingReader::~BindingReader() {
  if (fd_ >= 0) ::close(fd_);
}

BindingReader::BindingReader(const std::filesystem::path& path, const BindingKey& expect) : name_(path.string()) {
  const std::uintmax_t size = check_input_file(path);
  in_.open(path, std::ios::binary);
  if (!in_) throw IoError(name_ + ": cannot open the binding cache");
  Header h{};
  if (size < sizeof h || !in_.read(reinterpret_cast<char*>(&h), sizeof h))
    throw InvalidInput(name_ + ": not a binding cache (too short)");
  if (std::memcmp(h.magic, kMagic, 8) != 0)
    throw InvalidInput(name_ + ": not a splatdeform binding cache (wrong magic)");
  if (h.endian != kEndian) throw InvalidInput(name_ + ": binding cache written on a machine of the other byte order");
  if (h.version != CageBinding::kVersion)
    throw InvalidInput(name_ + ": binding cache version " + std::to_string(h.version) + ", this build reads version " +
                       std::to_string(CageBinding::kVersion) + "; delete it to rebind");
  if (h.basis < 4 || h.basis > (1u << 24) || h.n > (std::uint64_t(1) << 36))
    throw InvalidInput(name_ + ": corrupt binding cache header");
  data_bytes_ = h.n * CageBinding::bytes_per_point(h.basis);
  const std::uint64_t blocks = block_count(data_bytes_);
  const std::uint64_t expect_size = sizeof h + data_bytes_ + 4 * (blocks + 2);
  if (size != expect_size)
    throw InvalidInput(name_ + ": binding cache is " + std::to_string(size) + " bytes, its header says " +
                       std::to_string(expect_size) + " (truncated or corrupt)");
  // The checksums: read whole (4 bytes per 4 MiB), the header's checked now.
  std::vector<std::uint32_t> trailer(blocks + 2);
  in_.seekg(static_cast<std::streamoff>(sizeof h + data_bytes_));
  if (!in_.read(reinterpret_cast<char*>(trailer.data()), static_cast<std::streamsize>(4 * trailer.size())))
    throw IoError(name_ + ": read failed");
  if (std::memcmp(&trailer.back(), kTrailerMagic, 4) != 0)
    throw InvalidInput(name_ + ": corrupt binding cache (no checksum trailer)");
  if (kCompareCrcs && trailer[blocks] != crc32(&h, sizeof h))
    throw InvalidInput(name_ + ": corrupt binding cache: the header fails its checksum");
  crcs_.assign(trailer.begin(), trailer.begin() + static_cast<std::ptrdiff_t>(blocks));
  verified_.assign(blocks, 0);
  key_ = {h.n, h.basis, h.points_fp, h.cage_fp};
  if ((expect.points && expect.points != h.n) ||
      (expect.points_fingerprint && expect.points_fingerprint != h.points_fp))
    throw InvalidInput(name_ + ": binding cache was made for other points (" + std::to_string(h.n) +
                       " of them, or other positions); delete it or choose another cache file");
  if ((expect.basis && expect.basis != h.basis) || (expect.cage_fingerprint && expect.cage_fingerprint != h.cage_fp))
    throw InvalidInput(name_ +
                       ": binding cache was made for another rest cage (or other coordinates); delete it or choose "
                       "another cache file");
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);  // for mapping chunks; reads fall back to the stream
}

void BindingReader::verify(std::uint64_t offset, std::uint64_t bytes) {
  if (bytes == 0) return;
  std::vector<char> buf;
  for (std::uint64_t b = offset / kBlock; b <= (offset + bytes - 1) / kBlock; ++b) {
    if (verified_[b]) continue;
    const std::uint64_t start = b * kBlock, len = std::min(kBlock, data_bytes_ - start);
    buf.resize(len);
    std::uint64_t got = 0;
    while (got < len) {
      const ssize_t r = ::pread(fd_, buf.data() + got, len - got, static_cast<off_t>(sizeof(Header) + start + got));
      if (r <= 0) throw IoError(name_ + ": read failed");
      got += static_cast<std::uint64_t>(r);
    }
    if (kCompareCrcs && crc32(buf.data(), len) != crcs_[b])
      throw InvalidInput(name_ + ": corrupt binding cache: block " + std::to_string(b) + " of " +
                         std::to_string(crcs_.size()) + " fails its checksum; delete it to rebind");
    verified_[b] = 1;
  }
}

CageBinding BindingReader::read(std::size_t first, std::size_t count) {
  if (first + count > key_.points) throw Error(name_ + ": read past the binding's points");
  CageBinding b;
  b.n_ = static_cast<Eigen::Index>(count);
  b.nv_ = static_cast<Eigen::Index>(key_.basis);
  if (fd_ < 0) throw IoError(name_ + ": cannot open the binding cache");
  verify(first * CageBinding::bytes_per_point(key_.basis), count * CageBinding::bytes_per_point(key_.basis));
  const std::uint64_t offset = sizeof(Header) + first * CageBinding::bytes_per_point(key_.basis);
  const std::size_t floats = count * (4 * key_.basis + 1);
  // Records start 4-byte aligned (64-byte header, float records), so a mapping can be used in place.
  if (fd_ >= 0 && b.data_.map(fd_, offset, floats)) return b;
  b.data_.allocate(floats);
  in_.seekg(static_cast<std::streamoff>(offset));
  in_.read(reinterpret_cast<char*>(b.data_.data()), static_cast<std::streamsize>(b.bytes()));
  if (!in_) throw IoError(name_ + ": read failed");
  return b;
}

}  // namespace sd

// The .ngp checkpoint format: header, parameter blocks and a CRC-32 trailer; save and load.
#include <sd/core/checksum.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/rng.h>
#include <sd/radiance/nerf.h>
#include <sd/radiance/volume.h>
#include <sd/radiance/warp.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

namespace sd {

namespace fs = std::filesystem;

namespace {
constexpr char kMagic[8] = {'S', 'D', 'N', 'G', 'P', 'F', 'L', 'D'};
// Version 2 adds the trailer: a CRC-32 of the header and of each block (version 1 files, from
// before it, still load, unchecked).
// Version 3: densities per unit-cube length and the flags word (versions 1 and 2 had densities per
// world length; they load with the factor that converts them).
constexpr std::uint32_t kVersion = 3, kEndian = 0x01020304u;
constexpr char kTrailerMagic[4] = {'C', 'R', 'C', '1'};
struct Header {
  char magic[8];
  std::uint32_t version, endian;
  std::int32_t levels, features, log2_table, base_res, max_res, density_hidden, geometry_features, colour_hidden,
      colour_layers;
  std::int32_t occ_res, march_steps, flags;  ///< flags: bit 0 = outer region (0 before it existed)
  float occ_decay, occ_threshold;
  float lo[3], hi[3];
  std::uint64_t n_grid, n_density, n_colour, n_cells;
};
struct Trailer {
  char magic[4];
  std::uint32_t header,
      blocks[5];  ///< CRC-32 of the header and of grid, density MLP, colour MLP, occupancy values, bits
  std::uint32_t reserved;
};
static_assert(sizeof(Trailer) == 32);
const char* const kBlockNames[5] = {"hash grid", "density network", "colour network", "occupancy values",
                                    "occupancy bits"};
template <class V>
std::uint32_t crc_of(const V& v) {
  return crc32(v.data(), v.size() * sizeof(v[0]));
}
}  // namespace

void NerfModel::save(const fs::path& path) const {
  AtomicFile f(path);
  Header h{};
  std::memcpy(h.magic, kMagic, 8);
  h.version = kVersion, h.endian = kEndian;
  const FieldConfig& c = field_->config();
  h.levels = c.grid.levels, h.features = c.grid.features, h.log2_table = c.grid.log2_table,
  h.base_res = c.grid.base_resolution, h.max_res = c.grid.max_resolution, h.density_hidden = c.density_hidden,
  h.geometry_features = c.geometry_features, h.colour_hidden = c.colour_hidden, h.colour_layers = c.colour_layers;
  h.occ_res = occupancy_.resolution(), h.march_steps = march_steps_, h.flags = outer_ ? 1 : 0;
  h.occ_decay = occupancy_.options().decay, h.occ_threshold = occupancy_.options().threshold;
  for (int k = 0; k < 3; ++k) h.lo[k] = lo_[static_cast<std::size_t>(k)], h.hi[k] = hi_[static_cast<std::size_t>(k)];
  h.n_grid = field_->grid().params().size(), h.n_density = field_->density_mlp().params().size();
  h.n_colour = field_->colour_mlp().params().size(), h.n_cells = occupancy_.values().size();
  auto& out = f.stream();
  out.write(reinterpret_cast<const char*>(&h), sizeof h);
  auto put = [&](const auto& v) {
    out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0])));
  };
  put(field_->grid().params()), put(field_->density_mlp().params()), put(field_->colour_mlp().params());
  put(occupancy_.values()), put(occupancy_.bits());
  Trailer t{};
  std::memcpy(t.magic, kTrailerMagic, 4);
  t.header = crc32(&h, sizeof h);
  t.blocks[0] = crc_of(field_->grid().params()), t.blocks[1] = crc_of(field_->density_mlp().params());
  t.blocks[2] = crc_of(field_->colour_mlp().params()), t.blocks[3] = crc_of(occupancy_.values()),
  t.blocks[4] = crc_of(occupancy_.bits());
  out.write(reinterpret_cast<const char*>(&t), sizeof t);
  f.commit();
}

NerfModel NerfModel::load(const fs::path& path) {
  const std::string name = path.string();
  std::ifstream in = open_input_file(path);
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(path, ec);
  Header h{};
  if (ec || size < sizeof h || !in.read(reinterpret_cast<char*>(&h), sizeof h))
    throw InvalidInput(name + ": not a model checkpoint (too short)");
  if (std::memcmp(h.magic, kMagic, 8) != 0)
    throw InvalidInput(name + ": not a splatdeform radiance-field checkpoint (wrong magic)");
  if (h.endian != kEndian) throw InvalidInput(name + ": checkpoint written on a machine of the other byte order");
  if (h.version < 1 || h.version > kVersion)
    throw InvalidInput(name + ": checkpoint version " + std::to_string(h.version) +
                       ", this build reads versions 1 to " + std::to_string(kVersion));
  const bool checked = h.version >= 2;
#ifdef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
  constexpr bool compare_crcs = false;  // fuzzing: mutations must reach the code behind the checksums
#else
  constexpr bool compare_crcs = true;
#endif
  FieldConfig c;
  c.grid = {h.levels, h.features, h.log2_table, h.base_res, h.max_res};
  c.density_hidden = h.density_hidden, c.geometry_features = h.geometry_features, c.colour_hidden = h.colour_hidden,
  c.colour_layers = h.colour_layers;
  OccupancyOptions oo{h.occ_res, h.occ_decay, h.occ_threshold};
  // Sizes implied by the configuration must match the header and the file before anything big is allocated.
  if (c.colour_layers < 1 || c.colour_layers > 8 || c.density_hidden < 1 || c.density_hidden > 1024 ||
      c.colour_hidden < 1 || c.colour_hidden > 1024 || c.geometry_features < 1 || c.geometry_features > 256 ||
      h.levels < 1 || h.levels > 32 || h.features < 1 || h.features > 8 || h.log2_table < 4 || h.log2_table > 24 ||
      h.occ_res < 1 || h.occ_res > 512)
    throw InvalidInput(name + ": corrupt checkpoint header (configuration out of range)");
  // The counts are bounded by the configuration checks above only loosely: the sum is formed in
  // a way that cannot wrap before it is compared with the file's size.
  for (std::uint64_t n : {h.n_grid, h.n_density, h.n_colour, h.n_cells})
    if (n > size) throw InvalidInput(name + ": corrupt checkpoint header (a block larger than the file)");
  const std::uint64_t expect =
      sizeof h + 4 * (h.n_grid + h.n_density + h.n_colour + h.n_cells) + h.n_cells + (checked ? sizeof(Trailer) : 0);
  if (size != expect)
    throw InvalidInput(name + ": checkpoint is " + std::to_string(size) + " bytes, its header says " +
                       std::to_string(expect) + " (truncated or corrupt)");
  // The configuration's own sizes, computed without allocating, must be the header's: a corrupt
  // configuration would otherwise allocate gigabytes before being found out.
  RadianceField::Sizes sizes;
  try {
    sizes = RadianceField::parameter_counts(c);
  } catch (const InvalidInput& e) {
    throw InvalidInput(name + ": corrupt checkpoint header (" + e.what() + ")");
  }
  const std::uint64_t cells = std::uint64_t(h.occ_res) * std::uint64_t(h.occ_res) * std::uint64_t(h.occ_res);
  if (sizes.grid != h.n_grid || sizes.density != h.n_density || sizes.colour != h.n_colour || cells != h.n_cells)
    throw InvalidInput(name + ": checkpoint sizes do not match its configuration (corrupt)");
  for (int k = 0; k < 3; ++k)
    if (!(std::isfinite(h.lo[k]) && std::isfinite(h.hi[k]) && h.lo[k] < h.hi[k]))
      throw InvalidInput(name + ": corrupt checkpoint header (the scene box is empty or not finite)");
  if (h.march_steps < 8 || h.march_steps > 16384)
    throw InvalidInput(name + ": corrupt checkpoint header (march steps " + std::to_string(h.march_steps) + ")");
  if (!(std::isfinite(h.occ_decay) && std::isfinite(h.occ_threshold)))
    throw InvalidInput(name + ": corrupt checkpoint header (occupancy options not finite)");
  if (h.version < 3 && h.flags != 0) throw InvalidInput(name + ": corrupt checkpoint header (reserved word set)");
  if (h.flags != 0 && h.flags != 1)
    throw InvalidInput(name + ": corrupt checkpoint header (unknown flags " + std::to_string(h.flags) + ")");
  NerfModel m(c, oo, {h.lo[0], h.lo[1], h.lo[2]}, {h.hi[0], h.hi[1], h.hi[2]}, h.march_steps, 1, h.flags == 1);
  auto get = [&](auto& v) {
    in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(v[0])));
  };
  get(m.field().grid().params()), get(m.field().density_mlp().params()), get(m.field().colour_mlp().params());
  std::vector<float> values(h.n_cells);
  std::vector<std::uint8_t> bits(h.n_cells);
  get(values), get(bits);
  if (!in) throw IoError(name + ": read failed");
  if (checked) {
    Trailer t{};
    if (!in.read(reinterpret_cast<char*>(&t), sizeof t)) throw IoError(name + ": read failed");
    if (std::memcmp(t.magic, kTrailerMagic, 4) != 0)
      throw InvalidInput(name + ": corrupt checkpoint (no checksum trailer)");
    if (compare_crcs && t.header != crc32(&h, sizeof h))
      throw InvalidInput(name + ": corrupt checkpoint: the header fails its checksum");
    const std::uint32_t got[5] = {crc_of(m.field().grid().params()), crc_of(m.field().density_mlp().params()),
                                  crc_of(m.field().colour_mlp().params()), crc_of(values), crc_of(bits)};
    for (int k = 0; k < 5; ++k)
      if (compare_crcs && got[k] != t.blocks[k])
        throw InvalidInput(name + ": corrupt checkpoint: the " + kBlockNames[k] + " fails its checksum");
  }
  m.occupancy().set_state(std::move(values), std::move(bits));
  if (h.version < 3) {
    // σ per world length: a step of unit_step in the unit cube is one of |hi − lo|/march_steps in the world.
    double diag = 0;
    for (int k = 0; k < 3; ++k) diag += double(h.hi[k] - h.lo[k]) * (h.hi[k] - h.lo[k]);
    m.density_scale_ = static_cast<float>(std::sqrt(diag) / h.march_steps / m.unit_step());
  }
  return m;
}

}  // namespace sd

// Hash encoding: level layout, dense and hashed indexing with the three primes, trilinear
// interpolation, and the backward pass against finite differences.
#include <sd/core/error.h>
#include <sd/core/rng.h>
#include <sd/radiance/hash_grid.h>

#include <catch2/catch.hpp>
#include <cmath>

using namespace sd;

TEST_CASE("hash grid levels follow the Instant-NGP layout", "[radiance][hash]") {
  HashGridConfig c;  // L 16, F 2, T 2^19, N_min 16, N_max 2048
  const HashGrid g(c, 1);
  REQUIRE(g.levels().size() == 16);
  const double b = std::exp((std::log(2048.0) - std::log(16.0)) / 15.0);
  std::size_t offset = 0;
  for (int l = 0; l < 16; ++l) {
    const auto& lv = g.levels()[static_cast<std::size_t>(l)];
    const double scale = 16 * std::pow(b, l) - 1;
    CHECK(lv.scale == Approx(scale).epsilon(1e-12));
    // ⌈scale⌉ + 1, scale taken as an integer when it is one up to rounding (the finest level: N_max).
    CHECK(lv.resolution == static_cast<std::uint32_t>(std::ceil(scale - 1e-9 * (1 + scale))) + 1);
    const double cells = std::pow(double(lv.resolution), 3);
    CHECK(lv.dense == (cells <= double(lv.size)));
    CHECK(lv.size == std::min<double>(std::ceil(cells / 8) * 8, 1 << 19));
    CHECK(lv.offset == offset);
    offset += lv.size;
  }
  CHECK(g.levels()[0].resolution == 16);
  CHECK(g.levels()[0].dense);
  CHECK(g.levels()[0].size == 4096);
  CHECK(!g.levels()[15].dense);
  CHECK(g.levels()[15].resolution == 2048);
  CHECK(g.entries() == offset);
  CHECK(g.params().size() == offset * 2);
  for (float p : g.params()) REQUIRE(std::abs(p) <= 1e-4f);
  CHECK_THROWS_AS(HashGrid(HashGridConfig{0, 2, 19, 16, 2048}, 1), InvalidInput);
  CHECK_THROWS_AS(HashGrid(HashGridConfig{16, 2, 30, 16, 2048}, 1), InvalidInput);
  CHECK_THROWS_AS(HashGrid(HashGridConfig{16, 2, 19, 64, 16}, 1), InvalidInput);
}

TEST_CASE("dense levels index x + y·res + z·res², hashed levels XOR the primes", "[radiance][hash]") {
  HashGridConfig c;
  c.levels = 8, c.log2_table = 14, c.max_resolution = 512;
  const HashGrid g(c, 2);
  Rng rng(3);
  bool saw_dense = false, saw_hashed = false;
  for (int l = 0; l < c.levels; ++l) {
    const auto& lv = g.levels()[static_cast<std::size_t>(l)];
    for (int t = 0; t < 200; ++t) {
      const std::uint32_t x = static_cast<std::uint32_t>(rng.next() % (lv.resolution + 1)),
                          y = static_cast<std::uint32_t>(rng.next() % (lv.resolution + 1)),
                          z = static_cast<std::uint32_t>(rng.next() % (lv.resolution + 1));
      std::uint64_t expect;
      if (lv.dense) {
        expect =
            (std::uint64_t(x) + std::uint64_t(y) * lv.resolution + std::uint64_t(z) * lv.resolution * lv.resolution) %
            lv.size;
        saw_dense = true;
      } else {
        // uint32 products (wrap-around), as tiny-cuda-nn computes them.
        const std::uint64_t h = (std::uint64_t(x) * 1u & 0xffffffffu) ^ (std::uint64_t(y) * 2654435761u & 0xffffffffu) ^
                                (std::uint64_t(z) * 805459861u & 0xffffffffu);
        expect = h % lv.size;
        saw_hashed = true;
      }
      REQUIRE(g.index(l, {x, y, z}) == expect);
    }
  }
  CHECK(saw_dense);
  CHECK(saw_hashed);
}

TEST_CASE("trilinear interpolation: weights sum to 1 and linear tables are reproduced", "[radiance][hash]") {
  HashGridConfig c;
  c.levels = 3, c.features = 2, c.log2_table = 16, c.base_resolution = 4, c.max_resolution = 16;
  HashGrid g(c, 4);
  // Every level is dense here; fill feature 0 with 1 and feature 1 with a linear function of the
  // grid coordinates, 0.5·cx − 0.25·cy + 2·cz.
  for (int l = 0; l < c.levels; ++l) {
    const auto& lv = g.levels()[static_cast<std::size_t>(l)];
    REQUIRE(lv.dense);
    for (std::uint32_t z = 0; z < lv.resolution; ++z)
      for (std::uint32_t y = 0; y < lv.resolution; ++y)
        for (std::uint32_t x = 0; x < lv.resolution; ++x) {
          const std::size_t e = lv.offset + g.index(l, {x, y, z});
          g.params()[2 * e] = 1;
          g.params()[2 * e + 1] = 0.5f * x - 0.25f * y + 2.0f * z;
        }
  }
  // Points whose 8 corners all lie inside every level's grid (pos < res − 1); past that, as in
  // tiny-cuda-nn, a corner one beyond the last row aliases into the table.
  double xmax = 1;
  for (const auto& lv : g.levels()) xmax = std::min(xmax, (lv.resolution - 1.5) / lv.scale);
  Rng rng(5);
  std::vector<float> pts, out;
  for (int i = 0; i < 300; ++i)
    for (int a = 0; a < 3; ++a) pts.push_back(static_cast<float>(rng.uniform(0, xmax)));
  out.resize(300 * 6);
  g.encode(pts.data(), 300, out.data());
  for (int i = 0; i < 300; ++i)
    for (int l = 0; l < c.levels; ++l) {
      const double s = g.levels()[static_cast<std::size_t>(l)].scale;
      const double px = pts[3 * i] * s + 0.5, py = pts[3 * i + 1] * s + 0.5, pz = pts[3 * i + 2] * s + 0.5;
      CHECK(out[6 * i + 2 * l] == Approx(1).margin(1e-6));
      CHECK(out[6 * i + 2 * l + 1] == Approx(0.5 * px - 0.25 * py + 2 * pz).margin(2e-5));
    }
}

TEST_CASE("hash grid backward matches finite differences and touches only what forward read", "[radiance][hash]") {
  HashGridConfig c;
  c.levels = 6, c.features = 2, c.log2_table = 12, c.base_resolution = 8, c.max_resolution = 128;
  HashGrid g(c, 6);
  Rng rng(7);
  const std::size_t n = 2000;
  std::vector<float> pts(3 * n), r(n * 12);
  for (float& p : pts) p = static_cast<float>(rng.uniform());
  for (float& v : r) v = static_cast<float>(rng.normal());
  // loss = Σ r · encode(x): linear in the parameters, so ∂loss/∂θ is exactly the scattered weights.
  auto loss = [&]() {
    std::vector<float> out(n * 12);
    g.encode(pts.data(), n, out.data(), 2);
    double s = 0;
    for (std::size_t k = 0; k < out.size(); ++k) s += double(out[k]) * r[k];
    return s;
  };
  std::vector<float> grad(g.params().size(), 0.0f);
  std::vector<std::uint8_t> touched;
  g.backward(pts.data(), n, r.data(), grad.data(), &touched, 2);
  std::size_t hits = 0;
  for (std::size_t e = 0; e < g.entries(); ++e) {
    hits += touched[e];
    if (!touched[e]) REQUIRE((grad[2 * e] == 0 && grad[2 * e + 1] == 0));
  }
  CHECK(hits > 100);
  for (int t = 0; t < 40; ++t) {
    std::size_t e;
    do e = static_cast<std::size_t>(rng.next() % g.entries());
    while (!touched[e]);
    const std::size_t j = 2 * e + static_cast<std::size_t>(t % 2);
    const float keep = g.params()[j], h = 1e-2f;
    g.params()[j] = keep + h;
    const double lp = loss();
    g.params()[j] = keep - h;
    const double lm = loss();
    g.params()[j] = keep;
    CHECK(grad[j] == Approx((lp - lm) / (2 * h)).epsilon(1e-3).margin(1e-4));
  }
  // The same numbers to the bit for any thread count (threads take whole levels; fewer levels
  // than threads leaves some idle), forward and backward.
  std::vector<float> enc2(n * 12);
  g.encode(pts.data(), n, enc2.data(), 2);
  for (int threads : {1, 3, 8}) {
    INFO(threads << " threads");
    std::vector<float> again(grad.size(), 0.0f), enc(n * 12);
    g.backward(pts.data(), n, r.data(), again.data(), nullptr, threads);
    CHECK(again == grad);
    g.encode(pts.data(), n, enc.data(), threads);
    CHECK(enc == enc2);
  }
}

// fuzz_seeds DIR: writes each target's seed inputs to DIR/<target>/seed_<k> (for `make fuzz`).
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "seeds.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds DIR\n");
    return 2;
  }
  try {
    for (const auto& [target, inputs] : sd::fuzz::make_seeds()) {
      const std::filesystem::path dir = std::filesystem::path(argv[1]) / target;
      std::filesystem::create_directories(dir);
      for (std::size_t k = 0; k < inputs.size(); ++k) {
        std::ofstream out(dir / ("seed_" + std::to_string(k)), std::ios::binary);
        out << inputs[k];
        if (!out) throw std::runtime_error((dir / ("seed_" + std::to_string(k))).string() + ": cannot write");
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz_seeds: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

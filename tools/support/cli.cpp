#include "cli.h"

#include <sd/core/atomic_file.h>
#include <sd/core/error.h>

#include <cstdio>
#include <sstream>

namespace sd::tools {

int run_tool(const char* tool, int argc, char** argv, CLI::App& app, const std::function<int()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return body();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", tool, e.what());
    return 1;
  }
}

std::array<float, 3> parse_rgb(const std::string& text) {
  if (text == "white") return {1.0f, 1.0f, 1.0f};
  if (text == "black") return {0.0f, 0.0f, 0.0f};
  std::array<float, 3> c{};
  std::stringstream ss(text);
  std::string part;
  int k = 0;
  while (std::getline(ss, part, ',')) {
    if (k >= 3) throw InvalidInput("colour '" + text + "': expected r,g,b");
    try {
      std::size_t used = 0;
      c[k] = std::stof(part, &used);
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw InvalidInput("colour '" + text + "': '" + part + "' is not a number");
    }
    if (!(c[k] >= 0.0f && c[k] <= 1.0f)) throw InvalidInput("colour '" + text + "': components must be in [0,1]");
    ++k;
  }
  if (k != 3) throw InvalidInput("colour '" + text + "': expected r,g,b");
  return c;
}

void write_report(const std::filesystem::path& path, const nlohmann::json& report) {
  write_file_atomic(path, report.dump(2) + "\n");
}

}  // namespace sd::tools

// splatsheet: compose images side by side with labels (before | after sheets, overviews).
#include <sd/core/error.h>
#include <sd/core/image/image.h>

#include <sstream>

#include "support/cli.h"
#include "support/paths.h"

using namespace sd;

int main(int argc, char** argv) {
  CLI::App app{"Compose images left to right into one labelled sheet (e.g. before | after)."};
  std::vector<std::string> inputs;
  std::string labels, out;
  app.add_option("images", inputs, "input images (PNG, JPEG, EXR)")->required()->check(CLI::ExistingFile);
  app.add_option("--labels", labels, "comma-separated labels, one per image");
  app.add_option("-o,--out", out, "output image")->required();
  return tools::run_tool("splatsheet", argc, argv, app, [&]() -> int {
    tools::PathPlan paths;
    for (const auto& p : inputs) paths.read("input image", p);
    paths.write("-o", out);
    paths.check();
    std::vector<Image> panels;
    for (const auto& p : inputs) panels.push_back(read_image(p));
    std::vector<std::string> names;
    std::stringstream ss(labels);
    for (std::string item; std::getline(ss, item, ',');) names.push_back(item);
    if (!labels.empty() && names.size() != inputs.size())
      throw InvalidInput("--labels has " + std::to_string(names.size()) + " entries for " +
                         std::to_string(inputs.size()) + " images");
    write_image(out, side_by_side(panels, names));
    return 0;
  });
}

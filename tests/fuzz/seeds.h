#pragma once
// Seed inputs of every fuzz target, made with the library's own writers from the test fixtures
// (and a few hand-written text files): what a valid file of each format looks like.
#include <map>
#include <string>
#include <vector>

namespace sd::fuzz {

/// Target name → its seed inputs (bytes).
std::map<std::string, std::vector<std::string>> make_seeds();

}  // namespace sd::fuzz

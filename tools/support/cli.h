#pragma once
// Shared command-line helpers for the tools: exception → one-line error and exit code,
// colour parsing, JSON reports.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <array>
#include <filesystem>
#include <functional>
#include <string>

namespace sd::tools {

/// Runs `body`, turning sd::Error and std::exception into "tool: error: message" on stderr and
/// exit code 1 (2 for command-line errors). Returns the exit code.
int run_tool(const char* tool, int argc, char** argv, CLI::App& app, const std::function<int()>& body);

/// Parses "r,g,b" (floats in [0,1]) or the names white/black. Throws sd::InvalidInput.
std::array<float, 3> parse_rgb(const std::string& text);

/// Writes a JSON report atomically (pretty-printed).
void write_report(const std::filesystem::path& path, const nlohmann::json& report);

}  // namespace sd::tools

#pragma once
/// \file JSON inputs: parsed with every key of an object unique, read with a size bound.
#include <sd/core/file.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

// These functions pass nlohmann's types of the diagnostics ABI (JSON paths in messages): a unit that
// includes this header is listed in sd_json_reader() (cmake/SdDependencies.cmake), as json.cpp is.
static_assert(JSON_DIAGNOSTICS, "sd/core/json.h needs JSON_DIAGNOSTICS: list this file in sd_json_reader()");

namespace sd {

/// Parses JSON text, refusing an object that repeats a key (nlohmann keeps the last silently,
/// which hides a typo'd edit). Throws nlohmann::json::parse_error for malformed text and
/// InvalidInput "duplicate key 'k' at /edits/0" for a repeated key.
nlohmann::json parse_json(const std::string& text);

/// Reads a JSON file of at most `max_bytes` with parse_json. Every failure is an Error whose
/// message starts with the file's name ("edit.json: invalid JSON: ...", "edit.json: duplicate key ...").
nlohmann::json read_json_file(const std::filesystem::path& path, std::uintmax_t max_bytes = kMaxJsonBytes);

}  // namespace sd

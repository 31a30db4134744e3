#pragma once
/// \file Error types shared by every module.
///
/// Library code reports failures by throwing one of these; tools turn them into a one-line
/// message and a non-zero exit status. Messages name the file and the offending element
/// ("scene.ply: vertex 17: property scale_0 is NaN").
#include <stdexcept>
#include <string>
#include <string_view>

namespace sd {

/// Base of all splatdeform errors.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The content of an input (file or argument) is malformed or violates a precondition.
class InvalidInput : public Error {
 public:
  using Error::Error;
};

/// The operating system refused a read, write, rename or similar.
class IoError : public Error {
 public:
  using Error::Error;
};

/// An nlohmann::json message without its "[json.exception.type_error.302] " prefix (the project
/// builds with JSON_DIAGNOSTICS, so what is left starts with the JSON path of the value: "(/a/0)").
inline std::string json_message(const std::exception& e) {
  const char* what = e.what();
  const std::string_view w(what);
  if (w.rfind("[json.exception", 0) == 0)
    if (const auto close = w.find("] "); close != std::string_view::npos) return std::string(w.substr(close + 2));
  return std::string(w);
}

}  // namespace sd

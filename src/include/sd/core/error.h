#pragma once
/// \file Error types shared by every module.
///
/// Library code reports failures by throwing one of these; tools turn them into a one-line
/// message and a non-zero exit status. Messages name the file and the offending element
/// ("scene.ply: vertex 17: property scale_0 is NaN").
#include <stdexcept>
#include <string>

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

}  // namespace sd

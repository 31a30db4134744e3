#pragma once
/// \file Numbers and axes typed as text: what region specifications, edit files and command lines
/// share.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace sd {

/// Parses comma-separated finite numbers ("1,-2.5,3e2"). Throws InvalidInput
/// "<what>: 'x' is not a number" for any part that is not a whole finite number.
std::vector<double> parse_numbers(const std::string& text, const std::string& what);

/// Whether `text` holds a NUL or another control character (below 0x20, or DEL): text that
/// names a file must not (a NUL cuts a path short, a control character has no place in one).
bool has_control_character(const std::string& text);

/// `text` as it may appear in a message: at most `max` characters, then "…" (an inline list of
/// millions of indices is not echoed whole), with control characters and NUL shown as '?'.
std::string shown(const std::string& text, std::size_t max = 200);

/// Parses an axis name: x, y, z, -x, -y, -z, as a unit vector. Throws InvalidInput naming `what`.
Eigen::Vector3d parse_axis(const std::string& text, const std::string& what = "--up");

}  // namespace sd

#pragma once
/// \file Numbers typed as text: the comma-separated lists that region specifications, edit files
/// and command lines share.
#include <string>
#include <vector>

namespace sd {

/// Parses comma-separated finite numbers ("1,-2.5,3e2"). Throws InvalidInput
/// "<what>: 'x' is not a number" for any part that is not a whole finite number.
std::vector<double> parse_numbers(const std::string& text, const std::string& what);

}  // namespace sd

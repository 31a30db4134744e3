#pragma once
/// \file Per-vertex signals carried through cages (transfer.h, cagetransfer): read from CSV, JSON
/// or PLY, written, and coloured for a quick look.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

namespace sd {

/// Values per row (a cage vertex, a mesh vertex, a Gaussian), one column per channel; or labels
/// (one column of integers 0..classes−1).
struct Signal {
  std::vector<std::string> names;  ///< one per column
  Eigen::MatrixXd values;          ///< rows × names
  bool labels = false;             ///< one column of labels
  int classes = 0;                 ///< labels: largest label + 1
};

/// The largest label accepted (one-hot vectors are allocated per class).
inline constexpr int kMaxClasses = 4096;

/// Reads a signal of `rows` rows (`what` names the rows in messages: "cage vertices").
///  - .csv: one row per line, comma-separated numbers; an optional first line of names; blank
///    lines and lines starting with '#' skipped. A single column named "label" holds labels.
///  - .json: [v, …] (one column), [[v, …], …] (rows), {"labels": [l, …]} or
///    {"values": [[…], …] or [v, …], "names": […]}.
///  - .ply: the vertex properties beyond x, y, z (normals and colours left out); a property
///    named "label" is taken alone as labels.
/// `as_labels` reads a one-column signal as labels. Throws InvalidInput naming the file and the
/// line or entry: wrong row count, ragged rows, non-finite values, labels that are not integers in
/// 0..kMaxClasses−1.
Signal read_signal(const std::filesystem::path& path, Eigen::Index rows, const std::string& what, bool as_labels);

/// Writes the signal by extension: .csv (a header line of names) or .json ({"names", "values"} or
/// {"labels"}). Atomic. Throws InvalidInput for another extension.
void write_signal(const std::filesystem::path& path, const Signal& signal);

/// A colour per row for a quick look: labels from a fixed palette of distinguishable colours;
/// one channel (or the first of several, unless there are exactly three) on a blue–teal–yellow ramp
/// over [lo, hi]; three channels each mapped from [lo, hi] to [0, 1]. `lo`/`hi` are the signal's
/// range unless given (NaN: take it from the data); the range used is returned through them.
Eigen::MatrixX3d signal_colours(const Signal& signal, double& lo, double& hi);

/// Labels as a signal (one column "label").
Signal label_signal(const std::vector<int>& labels, int classes);

}  // namespace sd

#include <sd/core/coords/signal.h>
#include <sd/core/error.h>
#include <sd/core/file.h>
#include <sd/core/json.h>
#include <sd/core/mesh/io.h>
#include <sd/core/parse.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

namespace sd {
namespace fs = std::filesystem;

namespace {

[[noreturn]] void fail(const fs::path& p, const std::string& what) { throw InvalidInput(p.string() + ": " + what); }

bool parse_number(std::string_view s, double& v) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

std::vector<std::string_view> split(std::string_view line) {
  std::vector<std::string_view> out;
  for (;;) {
    const auto c = line.find(',');
    out.push_back(line.substr(0, c));
    if (c == std::string_view::npos) break;
    line.remove_prefix(c + 1);
  }
  return out;
}

std::string trimmed(std::string_view s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.front()))) s.remove_prefix(1);
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.remove_suffix(1);
  return std::string(s);
}

// Checks row count and values; turns a label column into labels.
Signal finish(const fs::path& path, Signal s, Eigen::Index rows, const std::string& what, bool as_labels) {
  if (s.values.rows() != rows)
    fail(path, "has " + std::to_string(s.values.rows()) + " rows, but there are " + std::to_string(rows) + " " + what);
  if (s.values.cols() == 0) fail(path, "holds no signal");
  for (Eigen::Index i = 0; i < s.values.rows(); ++i)
    for (Eigen::Index k = 0; k < s.values.cols(); ++k)
      if (!std::isfinite(s.values(i, k)))
        fail(path,
             "row " + std::to_string(i) + " (" + s.names[static_cast<std::size_t>(k)] + ") is not a finite number");
  if (s.names.size() == 1 && s.names[0] == "label") as_labels = true;
  if (as_labels) {
    if (s.values.cols() != 1) fail(path, "labels are one column, this has " + std::to_string(s.values.cols()));
    double top = 0;
    for (Eigen::Index i = 0; i < s.values.rows(); ++i) {
      const double v = s.values(i, 0);
      if (!(v >= 0 && v < kMaxClasses && v == std::floor(v)))
        fail(path, "row " + std::to_string(i) + ": label " + std::to_string(v) + " is not an integer in 0.." +
                       std::to_string(kMaxClasses - 1));
      top = std::max(top, v);
    }
    s.labels = true;
    s.classes = static_cast<int>(top) + 1;
    s.names = {"label"};
  }
  return s;
}

Signal read_csv(const fs::path& path) {
  const std::string text = read_text_file(path);
  Signal s;
  std::vector<double> flat;
  std::size_t cols = 0, line_no = 0, rows = 0;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trimmed(line);
    if (t.empty() || t[0] == '#') continue;
    const auto fields = split(t);
    if (cols == 0) {
      cols = fields.size();
      double v;
      if (!std::all_of(fields.begin(), fields.end(), [&](std::string_view f) { return parse_number(f, v); })) {
        for (const auto f : fields) s.names.push_back(trimmed(f));
        continue;
      }
    }
    if (fields.size() != cols)
      fail(path, "line " + std::to_string(line_no) + " has " + std::to_string(fields.size()) +
                     " values, the first row " + std::to_string(cols));
    for (const auto f : fields) {
      double v;
      if (!parse_number(f, v)) fail(path, "line " + std::to_string(line_no) + ": '" + trimmed(f) + "' is not a number");
      flat.push_back(v);
    }
    ++rows;
  }
  if (cols == 0) fail(path, "holds no values");
  if (s.names.empty())
    for (std::size_t k = 0; k < cols; ++k) s.names.push_back(cols == 1 ? "value" : "value_" + std::to_string(k));
  s.values = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      flat.data(), static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  return s;
}

Signal from_json_values(const fs::path& path, const nlohmann::json& v) {
  if (!v.is_array()) fail(path, "'values' must be a list");
  Signal s;
  std::size_t cols = 0;
  std::vector<double> flat;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const nlohmann::json& row = v[i];
    if (row.is_number()) {
      if (cols == 0) cols = 1;
      if (cols != 1) fail(path, "entry " + std::to_string(i) + " is a number, the first entry a list");
      flat.push_back(row.get<double>());
    } else if (row.is_array()) {
      if (i == 0) cols = row.size();
      if (row.size() != cols || cols == 0)
        fail(path, "entry " + std::to_string(i) + " has " + std::to_string(row.size()) + " values, the first " +
                       std::to_string(cols));
      for (std::size_t k = 0; k < row.size(); ++k) {
        if (!row[k].is_number())
          fail(path, "entry " + std::to_string(i) + " value " + std::to_string(k) + " is not a number");
        flat.push_back(row[k].get<double>());
      }
    } else {
      fail(path, "entry " + std::to_string(i) + " is neither a number nor a list of numbers");
    }
  }
  if (cols == 0) fail(path, "holds no values");
  for (std::size_t k = 0; k < cols; ++k) s.names.push_back(cols == 1 ? "value" : "value_" + std::to_string(k));
  s.values = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      flat.data(), static_cast<Eigen::Index>(flat.size() / cols), static_cast<Eigen::Index>(cols));
  return s;
}

Signal read_json(const fs::path& path) {
  const nlohmann::json j = read_json_file(path, kMaxTextBytes);
  if (j.is_array()) return from_json_values(path, j);
  if (!j.is_object()) fail(path, "a signal is a list of values or an object with 'values' or 'labels'");
  if (j.contains("labels")) {
    Signal s = from_json_values(path, j["labels"]);
    if (s.values.cols() != 1) fail(path, "'labels' must be a list of integers");
    s.names = {"label"};
    return s;
  }
  if (!j.contains("values")) fail(path, "a signal object needs 'values' or 'labels'");
  Signal s = from_json_values(path, j["values"]);
  if (j.contains("names")) {
    const nlohmann::json& n = j["names"];
    if (!n.is_array() || n.size() != static_cast<std::size_t>(s.values.cols()))
      fail(path, "'names' must list one name per column (" + std::to_string(s.values.cols()) + ")");
    for (std::size_t k = 0; k < n.size(); ++k) {
      if (!n[k].is_string()) fail(path, "'names' entry " + std::to_string(k) + " is not a string");
      s.names[k] = n[k].get<std::string>();
    }
  }
  return s;
}

Signal read_ply(const fs::path& path) {
  VertexAttributes a;
  read_ply_mesh(path, a);
  Signal s;
  std::vector<Eigen::Index> keep;
  for (std::size_t k = 0; k < a.names.size(); ++k)
    if (a.names[k] == "label") keep = {static_cast<Eigen::Index>(k)};
  if (keep.empty())
    for (std::size_t k = 0; k < a.names.size(); ++k) {
      static const char* const skip[] = {"nx", "ny", "nz", "red", "green", "blue", "alpha", "s", "t", "u", "v"};
      if (std::find(std::begin(skip), std::end(skip), a.names[k]) == std::end(skip))
        keep.push_back(static_cast<Eigen::Index>(k));
    }
  if (keep.empty()) fail(path, "has no vertex property beyond positions, normals, colours and texture coordinates");
  s.values.resize(a.values.rows(), static_cast<Eigen::Index>(keep.size()));
  for (std::size_t k = 0; k < keep.size(); ++k) {
    s.values.col(static_cast<Eigen::Index>(k)) = a.values.col(keep[k]);
    s.names.push_back(a.names[static_cast<std::size_t>(keep[k])]);
  }
  return s;
}

// The ramp: dark blue, teal, yellow.
Eigen::Vector3d ramp(double t) {
  static const double stops[3][3] = {{0.17, 0.11, 0.45}, {0.10, 0.58, 0.58}, {0.98, 0.88, 0.20}};
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0) * 2;
  const int i = std::min(1, static_cast<int>(t));
  const double f = t - i;
  Eigen::Vector3d c;
  for (int k = 0; k < 3; ++k) c(k) = stops[i][k] * (1 - f) + stops[i + 1][k] * f;
  return c;
}

// Label colours: hues a golden-ratio turn apart, alternating two brightness levels.
Eigen::Vector3d label_colour(int label) {
  const double h = std::fmod(0.08 + label * 0.6180339887498949, 1.0) * 6;
  const double v = label % 2 ? 0.78 : 0.95, s = label % 2 ? 0.55 : 0.75;
  const int sector = static_cast<int>(h);
  const double f = h - sector, p = v * (1 - s), q = v * (1 - s * f), u = v * (1 - s * (1 - f));
  switch (sector % 6) {
    case 0:
      return {v, u, p};
    case 1:
      return {q, v, p};
    case 2:
      return {p, v, u};
    case 3:
      return {p, q, v};
    case 4:
      return {u, p, v};
    default:
      return {v, p, q};
  }
}

}  // namespace

Signal read_signal(const fs::path& path, Eigen::Index rows, const std::string& what, bool as_labels) {
  const std::string ext = lower_extension(path);
  Signal s;
  if (ext == ".csv" || ext == ".txt")
    s = read_csv(path);
  else if (ext == ".json")
    s = read_json(path);
  else if (ext == ".ply")
    s = read_ply(path);
  else
    fail(path, "unknown signal extension '" + ext + "' (use .csv, .json or .ply)");
  // Column names become PLY properties and CSV headers: each one once, none empty.
  for (std::size_t k = 0; k < s.names.size(); ++k) {
    if (s.names[k].empty()) fail(path, "column " + std::to_string(k) + " has an empty name");
    for (std::size_t q = 0; q < k; ++q)
      if (s.names[q] == s.names[k])
        fail(path, "column name '" + shown(s.names[k]) + "' appears twice (columns " + std::to_string(q) + " and " +
                       std::to_string(k) + ")");
  }
  return finish(path, std::move(s), rows, what, as_labels);
}

void write_signal(const fs::path& path, const Signal& s) {
  const std::string ext = lower_extension(path);
  std::ostringstream out;
  out.precision(17);
  if (ext == ".csv") {
    for (std::size_t k = 0; k < s.names.size(); ++k) out << (k ? "," : "") << s.names[k];
    out << "\n";
    for (Eigen::Index i = 0; i < s.values.rows(); ++i) {
      for (Eigen::Index k = 0; k < s.values.cols(); ++k) {
        if (k) out << ",";
        if (s.labels)
          out << static_cast<long long>(s.values(i, k));
        else
          out << s.values(i, k);
      }
      out << "\n";
    }
  } else if (ext == ".json") {
    nlohmann::json j;
    if (s.labels) {
      std::vector<int> l(static_cast<std::size_t>(s.values.rows()));
      for (Eigen::Index i = 0; i < s.values.rows(); ++i)
        l[static_cast<std::size_t>(i)] = static_cast<int>(s.values(i, 0));
      j["labels"] = l;
    } else {
      j["names"] = s.names;
      nlohmann::json rows = nlohmann::json::array();
      for (Eigen::Index i = 0; i < s.values.rows(); ++i) {
        if (s.values.cols() == 1) {
          rows.push_back(s.values(i, 0));
          continue;
        }
        std::vector<double> r(static_cast<std::size_t>(s.values.cols()));
        for (Eigen::Index k = 0; k < s.values.cols(); ++k) r[static_cast<std::size_t>(k)] = s.values(i, k);
        rows.push_back(r);
      }
      j["values"] = std::move(rows);
    }
    out << j.dump() << "\n";
  } else {
    fail(path, "signal values are written as .csv or .json");
  }
  write_file_atomic(path, out.str());
}

Eigen::MatrixX3d signal_colours(const Signal& s, double& lo, double& hi) {
  Eigen::MatrixX3d c(s.values.rows(), 3);
  if (s.labels) {
    for (Eigen::Index i = 0; i < s.values.rows(); ++i)
      c.row(i) = label_colour(static_cast<int>(s.values(i, 0))).transpose();
    lo = 0, hi = std::max(0, s.classes - 1);
    return c;
  }
  const bool rgb = s.values.cols() == 3;
  const auto used = rgb ? s.values.leftCols(3) : s.values.leftCols(1);
  if (!std::isfinite(lo)) lo = used.size() ? used.minCoeff() : 0.0;
  if (!std::isfinite(hi)) hi = used.size() ? used.maxCoeff() : 1.0;
  const double span = hi > lo ? hi - lo : 1.0;
  for (Eigen::Index i = 0; i < s.values.rows(); ++i) {
    if (rgb) {
      for (int k = 0; k < 3; ++k) c(i, k) = std::clamp((s.values(i, k) - lo) / span, 0.0, 1.0);
    } else {
      c.row(i) = ramp((s.values(i, 0) - lo) / span).transpose();
    }
  }
  return c;
}

Signal label_signal(const std::vector<int>& labels, int classes) {
  Signal s;
  s.names = {"label"};
  s.labels = true;
  s.classes = classes;
  s.values.resize(static_cast<Eigen::Index>(labels.size()), 1);
  for (std::size_t i = 0; i < labels.size(); ++i) s.values(static_cast<Eigen::Index>(i), 0) = labels[i];
  return s;
}

}  // namespace sd

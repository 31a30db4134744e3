#pragma once
/// \file The PLY format's structure (Turk's polygon file format: a text header of elements and
/// their scalar or list properties, then ASCII or binary little/big-endian data), shared by the
/// mesh reader (mesh/io.h) and the Gaussian scene reader (sd/splat/scene_io.h). Parsing is
/// bounded: header lines of at most 4096 characters, a header of at most 1 MiB, counts checked
/// against the bytes that follow before anything is allocated from them.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <istream>
#include <string>
#include <vector>

namespace sd {

/// Scalar types of PLY properties.
enum class PlyType : std::uint8_t { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

/// Storage formats.
enum class PlyFormat : std::uint8_t { BinaryLittleEndian, BinaryBigEndian, Ascii };

/// One property: a scalar or a list (length type, then values).
struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;  ///< the value type (of each item, for a list)
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;  ///< a list's length type
};

/// One element: name, item count, properties in file order.
struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> props;
  bool has_list() const;
  std::size_t row_bytes() const;  ///< bytes of one binary row (elements without lists only)
};

/// A parsed header.
struct PlyHeader {
  PlyFormat format = PlyFormat::BinaryLittleEndian;
  std::vector<std::string> comments;  ///< text after "comment "
  std::vector<PlyElement> elements;
  std::size_t header_bytes = 0;  ///< bytes up to and including the end_header line
};

/// Bytes of a value of type `t`.
std::size_t ply_type_size(PlyType t);
/// Parses a type name (char/int8, uchar/uint8, short/int16, …, float/float32, double/float64).
bool parse_ply_type(const std::string& name, PlyType& t);
/// The classic name of a type ("char", "uchar", …, "float", "double").
const char* ply_type_name(PlyType t);
/// True when binary data of `format` must be byte-swapped on this host.
bool ply_needs_swap(PlyFormat format);

/// Reads and validates the header from `in` (left positioned at the first data byte). Throws
/// InvalidInput naming `path`: missing magic, unknown format or version, malformed element or
/// property lines, unknown types, duplicate properties, no end_header, overlong lines or header.
PlyHeader read_ply_header(std::istream& in, const std::filesystem::path& path);

/// A binary value of type `t` at `p` (byte-swapped when `swap`), widened to double.
double ply_load_value(const unsigned char* p, PlyType t, bool swap);
/// Stores `v` as type `t` at `p`.
void ply_store_value(unsigned char* p, PlyType t, double v, bool swap);
/// Parses one ASCII value of type `t` at `p` (skipping leading whitespace; Float32 text is parsed
/// as float, the value the file means), advancing `p`. False when malformed or at `end`.
bool ply_parse_ascii_value(const char*& p, const char* end, PlyType t, double& out);

/// Skips the data of element `e` in `in`; `remaining` (bytes left in the file) is checked and
/// decreased. Throws InvalidInput naming `path` for truncated data or impossible counts.
void skip_ply_element(std::istream& in, const PlyElement& e, PlyFormat format, std::uint64_t& remaining,
                      const std::filesystem::path& path);

}  // namespace sd

#include "modeling/mesh/mesh_scan.h"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <set>
#include <vector>

#include "modeling/shown.h"

namespace sb::modeling::detail {
namespace {

[[noreturn]] void fail(const std::string& file, const std::string& field, const std::string& what) {
  throw MeshFileError(file + ": " + field + ": " + what);
}

// The largest coordinate magnitude accepted (a million kilometres in metres): beyond it squared
// distances lose all precision in single precision, and past float's range OpenMesh's readers
// make the coordinate infinite and silently drop the vertex's faces.
constexpr double kMaxCoordinate = 1e12;

bool coordinate_in_range(double v) {
  return std::abs(v) <= kMaxCoordinate;
}

std::string out_of_range(double v) {
  return shown(v) + " is out of range; expected at most " + shown(kMaxCoordinate) + " in magnitude";
}

std::string quote(std::string_view s) {
  std::string out(s.substr(0, 40));
  for (char& c : out) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) {
      c = '?';
    }
  }
  return "'" + out + (s.size() > 40 ? "...'" : "'");
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

// Splits a line into whitespace-separated tokens, without allocating per token.
class Tokens {
 public:
  explicit Tokens(std::string_view line) : rest_(line) {}
  std::optional<std::string_view> next() {
    std::size_t i = 0;
    while (i < rest_.size() && is_space(rest_[i])) {
      ++i;
    }
    if (i == rest_.size()) {
      rest_ = {};
      return std::nullopt;
    }
    std::size_t j = i;
    while (j < rest_.size() && !is_space(rest_[j])) {
      ++j;
    }
    const auto tok = rest_.substr(i, j - i);
    rest_ = rest_.substr(j);
    return tok;
  }

 private:
  std::string_view rest_;
};

// Iterates over lines; remembers the 1-based line number.
class Lines {
 public:
  explicit Lines(std::string_view data) : data_(data) {}
  std::optional<std::string_view> next() {
    if (pos_ >= data_.size()) {
      return std::nullopt;
    }
    const std::size_t end = data_.find('\n', pos_);
    const std::size_t stop = end == std::string_view::npos ? data_.size() : end;
    auto line = data_.substr(pos_, stop - pos_);
    pos_ = stop + 1;
    ++number_;
    return line;
  }
  std::size_t number() const { return number_; }
  std::size_t offset() const { return std::min(pos_, data_.size()); }

 private:
  std::string_view data_;
  std::size_t pos_ = 0;
  std::size_t number_ = 0;
};

std::optional<double> parse_double(std::string_view tok) {
  double v = 0.0;
  if (!tok.empty() && tok.front() == '+') {
    tok.remove_prefix(1);
  }
  const auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
  if (ec != std::errc() || ptr != tok.data() + tok.size()) {
    return std::nullopt;
  }
  return v;
}

std::optional<long long> parse_int(std::string_view tok) {
  long long v = 0;
  if (!tok.empty() && tok.front() == '+') {
    tok.remove_prefix(1);
  }
  const auto [ptr, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
  if (ec != std::errc() || ptr != tok.data() + tok.size()) {
    return std::nullopt;
  }
  return v;
}

std::string where(std::size_t line) { return "line " + std::to_string(line); }

// A number that must be finite (what = "coordinate", "normal", "value"): OpenMesh's text readers
// cannot read NaN or infinity, and a vertex normal must be a direction.
double finite_number(std::optional<std::string_view> tok, const std::string& file,
                     const std::string& field, const std::string& what, const std::string& missing) {
  if (!tok) {
    fail(file, field, "missing " + what + "; expected " + missing);
  }
  const auto v = parse_double(*tok);
  if (!v) {
    fail(file, field, what + " " + quote(*tok) + " is not a number");
  }
  if (!std::isfinite(*v)) {
    fail(file, field, what + " " + quote(*tok) + " is not finite; expected a finite number");
  }
  if (what == "coordinate" && !coordinate_in_range(*v)) {
    fail(file, field, what + " " + out_of_range(*v));
  }
  return *v;
}

double finite_coordinate(std::optional<std::string_view> tok, const std::string& file,
                         const std::string& field) {
  return finite_number(tok, file, field, "coordinate", "three numbers x y z");
}

// Counts the triangles of a polygon and whether it repeats a vertex.
void add_polygon(ScanResult& r, const std::vector<long long>& idx) {
  r.triangles += idx.size() - 2;
  std::vector<long long> sorted(idx);
  std::sort(sorted.begin(), sorted.end());
  if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) {
    ++r.degenerate_faces;
  }
}

void require_some(const ScanResult& r, const std::string& file) {
  if (r.vertices == 0) {
    fail(file, "vertices", "none found; expected a mesh with at least one face");
  }
  if (r.triangles == 0) {
    fail(file, "faces", "none found; expected a mesh with at least one face");
  }
}

// ---------------------------------------------------------------- binary readers

class ByteReader {
 public:
  ByteReader(std::string_view data, std::size_t pos, bool big_endian)
      : data_(data), pos_(pos), big_endian_(big_endian) {}
  std::size_t remaining() const { return data_.size() - pos_; }
  std::size_t pos() const { return pos_; }
  bool read(void* out, std::size_t n) {
    if (remaining() < n) {
      return false;
    }
    std::memcpy(out, data_.data() + pos_, n);
    if (big_endian_ != (std::endian::native == std::endian::big)) {
      auto* b = static_cast<unsigned char*>(out);
      std::reverse(b, b + n);
    }
    pos_ += n;
    return true;
  }
  template <class T>
  bool read(T& out) {
    return read(&out, sizeof(T));
  }

 private:
  std::string_view data_;
  std::size_t pos_;
  bool big_endian_;
};

// ---------------------------------------------------------------- PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<PlyType> ply_type(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::kInt8;
  if (s == "uchar" || s == "uint8") return PlyType::kUint8;
  if (s == "short" || s == "int16") return PlyType::kInt16;
  if (s == "ushort" || s == "uint16") return PlyType::kUint16;
  if (s == "int" || s == "int32") return PlyType::kInt32;
  if (s == "uint" || s == "uint32") return PlyType::kUint32;
  if (s == "float" || s == "float32") return PlyType::kFloat32;
  if (s == "double" || s == "float64") return PlyType::kFloat64;
  return std::nullopt;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8: return 1;
    case PlyType::kInt16:
    case PlyType::kUint16: return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool ply_read_binary(ByteReader& in, PlyType t, double& out) {
  switch (t) {
    case PlyType::kInt8: { std::int8_t v; if (!in.read(v)) return false; out = v; return true; }
    case PlyType::kUint8: { std::uint8_t v; if (!in.read(v)) return false; out = v; return true; }
    case PlyType::kInt16: { std::int16_t v; if (!in.read(v)) return false; out = v; return true; }
    case PlyType::kUint16: { std::uint16_t v; if (!in.read(v)) return false; out = v; return true; }
    case PlyType::kInt32: { std::int32_t v; if (!in.read(v)) return false; out = v; return true; }
    case PlyType::kUint32: { std::uint32_t v; if (!in.read(v)) return false; out = v; return true; }
    case PlyType::kFloat32: { float v; if (!in.read(v)) return false; out = static_cast<double>(v); return true; }
    case PlyType::kFloat64: { double v; if (!in.read(v)) return false; out = v; return true; }
  }
  return false;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
  PlyType type = PlyType::kFloat32;
};

struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
};

}  // namespace

// ---------------------------------------------------------------- OBJ

ScanResult scan_obj(std::string_view data, const std::string& file) {
  ScanResult r;
  Lines lines(data);
  std::vector<long long> idx;
  long long normals = 0;  // vn lines so far
  std::vector<bool> has_normal;  // per vertex: some face corner gives it one
  while (auto line = lines.next()) {
    Tokens tok(*line);
    const auto key = tok.next();
    if (!key || key->front() == '#') {
      continue;
    }
    if (*key == "vn") {
      const std::string field = where(lines.number()) + " (normal " + std::to_string(normals + 1) + ")";
      for (int k = 0; k < 3; ++k) {
        finite_number(tok.next(), file, field, "normal", "three numbers x y z");
      }
      ++normals;
    } else if (*key == "v") {
      const std::string field = where(lines.number()) + " (vertex " + std::to_string(r.vertices + 1) + ")";
      for (int k = 0; k < 3; ++k) {
        r.obj_points.push_back(finite_coordinate(tok.next(), file, field));
      }
      ++r.vertices;
      has_normal.push_back(false);
    } else if (*key == "f") {
      idx.clear();
      const std::string field = where(lines.number()) + " (face)";
      while (auto ref = tok.next()) {
        const auto slash = ref->find('/');
        const auto head = ref->substr(0, slash);
        const auto i = parse_int(head);
        if (!i) {
          fail(file, field, "vertex reference " + quote(*ref) + " is not an integer");
        }
        const auto n = static_cast<long long>(r.vertices);
        if (*i == 0 || *i > n || *i < -n) {
          fail(file, field,
               "vertex index " + std::to_string(*i) + " is out of range; expected 1.." +
                   std::to_string(n) + " (or -1..-" + std::to_string(n) + ") for the " +
                   std::to_string(n) + " vertices defined so far");
        }
        idx.push_back(*i > 0 ? *i - 1 : n + *i);
        // v//vn or v/vt/vn: the normal must be one defined so far.
        const auto second = slash == std::string_view::npos ? slash : ref->find('/', slash + 1);
        if (second != std::string_view::npos) {
          const auto ni = parse_int(ref->substr(second + 1));
          if (!ni || *ni == 0 || *ni > normals || *ni < -normals) {
            fail(file, field,
                 "normal reference in " + quote(*ref) + " is not one of the " +
                     std::to_string(normals) + " normals defined so far; expected 1.." +
                     std::to_string(normals) + " (or -1..-" + std::to_string(normals) + ")");
          }
          has_normal[static_cast<std::size_t>(idx.back())] = true;
        }
      }
      if (idx.size() < 3) {
        fail(file, field, std::to_string(idx.size()) + " vertex references; expected at least 3");
      }
      add_polygon(r, idx);
    }
  }
  if (data.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    fail(file, "file", "empty; expected OBJ 'v' and 'f' lines");
  }
  require_some(r, file);
  r.every_vertex_normal = std::find(has_normal.begin(), has_normal.end(), false) == has_normal.end();
  return r;
}

// ---------------------------------------------------------------- OFF

// Binary OFF comes in two dialects: Geomview's, which defines the format (big-endian 32-bit
// words; after each face's vertex indices a colour count 0..4 and that many floats; what
// Geomview and CGAL read and write) and OpenMesh's (little-endian, no colour count). Parses the
// words after the header line in one byte order, with or without the colour counts; on failure
// returns the field and what was expected, on success fills r and `out`.
struct OffError {
  std::string field;
  std::string what;
};

std::optional<OffError> parse_binary_off(std::string_view data, std::size_t start, bool big_endian,
                                         bool colour_counts, int vertex_floats, bool normals,
                                         ScanResult& r, OffContent& out) {
  ByteReader in(data, start, big_endian);
  std::int32_t nv = 0, nf = 0, ne = 0;
  if (!in.read(nv) || !in.read(nf) || !in.read(ne)) {
    return OffError{"header", "truncated before the vertex and face counts"};
  }
  if (nv <= 0 || nf <= 0) {
    return OffError{"header", "counts " + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                                  " faces; expected positive counts"};
  }
  const std::size_t face_min = colour_counts ? 20 : 16;
  const std::size_t need =
      static_cast<std::size_t>(nv) * 4 * static_cast<std::size_t>(vertex_floats) +
      static_cast<std::size_t>(nf) * face_min;
  if (need > in.remaining()) {
    return OffError{"header", "claims " + std::to_string(nv) + " vertices and " +
                                  std::to_string(nf) + " faces, which need at least " +
                                  std::to_string(need) + " bytes; the file holds " +
                                  std::to_string(in.remaining()) + " after the header"};
  }
  const int kept = normals ? 6 : 3;  // x y z [nx ny nz]; colours and texture coordinates dropped
  out.vertex_values = kept;
  out.vertices.clear();
  out.vertices.reserve(static_cast<std::size_t>(nv) * static_cast<std::size_t>(kept));
  out.faces.clear();
  out.faces.reserve(static_cast<std::size_t>(nf) * 4);
  for (std::int32_t v = 0; v < nv; ++v) {
    for (int k = 0; k < vertex_floats; ++k) {
      float c = 0.0F;
      in.read(c);
      if (k < kept) {
        if (!std::isfinite(c)) {
          return OffError{"vertex " + std::to_string(v),
                          std::string(k < 3 ? "coordinate" : "normal") + " is not finite"};
        }
        if (k < 3 && !coordinate_in_range(c)) {
          return OffError{"vertex " + std::to_string(v), "coordinate " + out_of_range(c)};
        }
        out.vertices.push_back(static_cast<double>(c));
      }
    }
  }
  r.vertices = static_cast<std::size_t>(nv);
  std::vector<long long> idx;
  for (std::int32_t f = 0; f < nf; ++f) {
    const std::string field = "face " + std::to_string(f);
    std::int32_t n = 0;
    if (!in.read(n)) {
      return OffError{field, "truncated; the file ends inside the face list"};
    }
    if (n < 3 || static_cast<std::size_t>(n) * 4 > in.remaining()) {
      return OffError{field,
                      std::to_string(n) + " vertices; expected 3 or more that fit in the file"};
    }
    out.faces.push_back(n);
    idx.clear();
    for (std::int32_t k = 0; k < n; ++k) {
      std::int32_t i = 0;
      in.read(i);
      if (i < 0 || i >= nv) {
        return OffError{field, "vertex index " + std::to_string(i) + " out of range; expected 0.." +
                                   std::to_string(nv - 1)};
      }
      out.faces.push_back(i);
      idx.push_back(i);
    }
    if (colour_counts) {
      std::int32_t ncolor = 0;
      if (!in.read(ncolor) || ncolor < 0 || ncolor > 4 ||
          static_cast<std::size_t>(ncolor) * 4 > in.remaining()) {
        return OffError{field, "colour count missing or not 0..4"};
      }
      float skip = 0.0F;
      for (std::int32_t k = 0; k < ncolor; ++k) {
        in.read(skip);
      }
    }
    add_polygon(r, idx);
  }
  const std::string_view rest = data.substr(in.pos());
  if (std::any_of(rest.begin(), rest.end(), [](char c) { return !is_space(c); })) {
    return OffError{"file", std::to_string(rest.size()) +
                                " bytes after the last face; expected the file to end there"};
  }
  return std::nullopt;
}

// Binary OFF (`prefix`: what precedes "OFF" in the magic word) in either dialect, Geomview's
// first; r.off receives its vertices and faces.
void scan_binary_off(std::string_view data, std::size_t start, std::string_view prefix,
                     const std::string& file, ScanResult& r) {
  r.binary = true;
  // [ST][C][N]OFF: per vertex x y z [nx ny nz] [r g b a] [s t].
  std::string_view p = prefix;
  const bool texture = p.substr(0, 2) == "ST";
  if (texture) {
    p.remove_prefix(2);
  }
  const bool colour = !p.empty() && p.front() == 'C';
  if (colour) {
    p.remove_prefix(1);
  }
  const bool normals = !p.empty() && p.front() == 'N';
  if (normals) {
    p.remove_prefix(1);
  }
  if (!p.empty()) {
    fail(file, "header",
         quote(std::string(prefix) + "OFF") +
             " BINARY; expected [ST][C][N]OFF BINARY (3-D vertices)");
  }
  const int floats = 3 + (normals ? 3 : 0) + (colour ? 4 : 0) + (texture ? 2 : 0);
  // Geomview's and OpenMesh's dialects, then their hybrids (each byte order with and without
  // the colour counts, as writers of either in the other byte order make them); a file ends
  // exactly after its last face in at most one of them but by a fluke.
  constexpr std::array<std::pair<bool, bool>, 4> kDialects{
      {{true, true}, {false, false}, {false, true}, {true, false}}};  // (big-endian, colours)
  std::array<std::optional<OffError>, 4> why;
  for (std::size_t d = 0; d < kDialects.size(); ++d) {
    ScanResult parsed = r;
    OffContent off;
    why[d] = parse_binary_off(data, start, kDialects[d].first, kDialects[d].second, floats, normals,
                              parsed, off);
    if (!why[d]) {
      r = std::move(parsed);
      r.every_vertex_normal = normals;
      r.off = std::move(off);
      return;
    }
  }
  const OffError& big = *why[0];
  const OffError& little = *why[1];
  fail(file, big.field,
       big.what +
           " (read as Geomview's big-endian binary OFF; as OpenMesh's little-endian "
           "variant, " +
           little.field + ": " + little.what + ")");
}

ScanResult scan_off(std::string_view data, const std::string& file) {
  ScanResult r;
  Lines lines(data);
  auto next_content = [&]() -> std::optional<std::string_view> {
    while (auto line = lines.next()) {
      const auto hash = line->find('#');
      auto content = line->substr(0, hash);
      if (content.find_first_not_of(" \t\r") != std::string_view::npos) {
        return content;
      }
    }
    return std::nullopt;
  };
  auto first = next_content();
  if (!first) {
    fail(file, "file", "empty; expected an OFF header");
  }
  Tokens head(*first);
  const auto magic = head.next();
  if (!magic || magic->size() < 3 || magic->substr(magic->size() - 3) != "OFF") {
    fail(file, "header", "found " + quote(magic.value_or("")) + "; expected OFF (or COFF, NOFF, STOFF, ...)");
  }
  auto counts_tok = head.next();
  if (counts_tok && *counts_tok == "BINARY") {
    scan_binary_off(data, lines.offset(), magic->substr(0, magic->size() - 3), file, r);
    return r;
  }
  if (!counts_tok) {
    auto line = next_content();
    if (!line) {
      fail(file, "header", "truncated before the vertex and face counts");
    }
    head = Tokens(*line);
    counts_tok = head.next();
  }
  // Text OFF: "N" in the prefix (NOFF, CNOFF, STNOFF, ...) gives every vertex line a normal.
  r.every_vertex_normal = magic->substr(0, magic->size() - 3).find('N') != std::string_view::npos;
  const auto nv = counts_tok ? parse_int(*counts_tok) : std::nullopt;
  const auto nf_tok = head.next();
  const auto nf = nf_tok ? parse_int(*nf_tok) : std::nullopt;
  if (!nv || !nf || *nv < 0 || *nf < 0) {
    fail(file, "header", "expected 'vertex_count face_count edge_count' as non-negative integers");
  }
  // Every vertex line needs at least "0 0 0\n", every face "3 0 1 2\n".
  const auto size = static_cast<long long>(data.size());
  if (*nv > size / 6 || *nf > size / 8) {
    fail(file, "header", "claims " + std::to_string(*nv) + " vertices and " + std::to_string(*nf) +
                             " faces, more than a file of " + std::to_string(size) + " bytes can hold");
  }
  OffContent off;
  off.vertex_values = r.every_vertex_normal ? 6 : 3;
  off.vertices.reserve(static_cast<std::size_t>(*nv) * static_cast<std::size_t>(off.vertex_values));
  for (long long v = 0; v < *nv; ++v) {
    auto line = next_content();
    const std::string field = "vertex " + std::to_string(v) + " (" + where(lines.number()) + ")";
    if (!line) {
      fail(file, "vertex " + std::to_string(v), "truncated; the header promised " + std::to_string(*nv) + " vertices");
    }
    Tokens tok(*line);
    for (int k = 0; k < 3; ++k) {
      off.vertices.push_back(finite_coordinate(tok.next(), file, field));
    }
    // Then the normal, colour and texture coordinates the header's prefix (N, C, ST) announces
    // (in that order: x y z [nx ny nz] [colour] [s t]).
    if (r.every_vertex_normal) {
      for (int k = 0; k < 3; ++k) {
        off.vertices.push_back(finite_number(tok.next(), file, field, "normal",
                                             "x y z nx ny nz, as the header's N announces"));
      }
    }
    while (const auto t = tok.next()) {
      finite_number(t, file, field, "value", "numbers");
    }
  }
  r.vertices = static_cast<std::size_t>(*nv);
  std::vector<long long> idx;
  for (long long f = 0; f < *nf; ++f) {
    auto line = next_content();
    if (!line) {
      fail(file, "face " + std::to_string(f), "truncated; the header promised " + std::to_string(*nf) + " faces");
    }
    const std::string field = "face " + std::to_string(f) + " (" + where(lines.number()) + ")";
    Tokens tok(*line);
    const auto n_tok = tok.next();
    const long long n = n_tok ? parse_int(*n_tok).value_or(-1) : -1;
    if (n < 3) {
      fail(file, field, "vertex count " + quote(n_tok.value_or("")) + "; expected an integer >= 3");
    }
    idx.clear();
    off.faces.push_back(static_cast<std::int32_t>(n));
    for (long long k = 0; k < n; ++k) {
      const auto t = tok.next();
      const auto i = t ? parse_int(*t) : std::nullopt;
      if (!i) {
        fail(file, field, "expected " + std::to_string(n) + " vertex indices, found " + std::to_string(k));
      }
      if (*i < 0 || *i >= *nv) {
        fail(file, field, "vertex index " + std::to_string(*i) + " out of range; expected 0.." +
                              std::to_string(*nv - 1));
      }
      idx.push_back(*i);
      off.faces.push_back(static_cast<std::int32_t>(*i));
    }
    add_polygon(r, idx);
  }
  require_some(r, file);
  r.off = std::move(off);
  return r;
}

// ---------------------------------------------------------------- PLY

ScanResult scan_ply(std::string_view data, const std::string& file) {
  ScanResult r;
  if (data.empty()) {
    fail(file, "file", "empty; expected a PLY header");
  }
  Lines lines(data);
  auto magic = lines.next();
  if (!magic || Tokens(*magic).next() != std::optional<std::string_view>("ply")) {
    fail(file, "header", "first line is " + quote(magic.value_or("")) + "; expected 'ply'");
  }
  enum class Enc { kAscii, kLittle, kBig } enc = Enc::kAscii;
  bool have_format = false;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (auto line = lines.next()) {
    Tokens tok(*line);
    const auto key = tok.next();
    if (!key) {
      continue;
    }
    const std::string field = "header " + where(lines.number());
    if (*key == "format") {
      const auto f = tok.next();
      if (f == std::optional<std::string_view>("ascii")) enc = Enc::kAscii;
      else if (f == std::optional<std::string_view>("binary_little_endian")) enc = Enc::kLittle;
      else if (f == std::optional<std::string_view>("binary_big_endian")) enc = Enc::kBig;
      else fail(file, field, "format " + quote(f.value_or("")) + "; expected ascii, binary_little_endian or binary_big_endian");
      have_format = true;
    } else if (*key == "element") {
      const auto name = tok.next();
      const auto count_tok = tok.next();
      const auto count = count_tok ? parse_int(*count_tok) : std::nullopt;
      if (!name || !count || *count < 0) {
        fail(file, field, "expected 'element NAME COUNT' with a non-negative count");
      }
      elements.push_back({std::string(*name), static_cast<std::size_t>(*count), {}});
    } else if (*key == "property") {
      if (elements.empty()) {
        fail(file, field, "property before any element");
      }
      PlyProperty p;
      auto t = tok.next();
      if (t == std::optional<std::string_view>("list")) {
        p.is_list = true;
        const auto ct = tok.next();
        const auto it = tok.next();
        const auto ctype = ct ? ply_type(*ct) : std::nullopt;
        const auto itype = it ? ply_type(*it) : std::nullopt;
        if (!ctype || !itype || *ctype == PlyType::kFloat32 || *ctype == PlyType::kFloat64) {
          fail(file, field, "expected 'property list COUNT_TYPE ITEM_TYPE NAME' with an integer count type");
        }
        p.count_type = *ctype;
        p.type = *itype;
      } else {
        const auto type = t ? ply_type(*t) : std::nullopt;
        if (!type) {
          fail(file, field, "property type " + quote(t.value_or("")) + "; expected char, uchar, short, ushort, int, uint, float or double");
        }
        p.type = *type;
      }
      const auto name = tok.next();
      if (!name) {
        fail(file, field, "property without a name");
      }
      p.name = std::string(*name);
      elements.back().properties.push_back(p);
    } else if (*key == "end_header") {
      ended = true;
      break;
    } else if (*key != "comment" && *key != "obj_info") {
      fail(file, field, "unknown header keyword " + quote(*key));
    }
  }
  if (!ended) {
    fail(file, "header", "no 'end_header' line; the file is truncated or not PLY");
  }
  if (!have_format) {
    fail(file, "header", "no 'format' line");
  }
  r.binary = enc != Enc::kAscii;

  const std::size_t body = lines.offset();
  const std::size_t remaining = data.size() - std::min(body, data.size());
  // Size bounds first, so that an absurd count fails before any work.
  {
    long double need = 0;
    for (const auto& e : elements) {
      std::size_t per = 0;
      for (const auto& p : e.properties) {
        per += r.binary ? (p.is_list ? ply_size(p.count_type) : ply_size(p.type)) : 2;
      }
      need += static_cast<long double>(per) * static_cast<long double>(e.count);
    }
    if (need > static_cast<long double>(remaining)) {
      fail(file, "header", "element counts need at least " + std::to_string(static_cast<unsigned long long>(need)) +
                               " bytes of data; the file holds " + std::to_string(remaining));
    }
  }

  const PlyElement* vertex_el = nullptr;
  for (const auto& e : elements) {
    if (e.name == "vertex") vertex_el = &e;
  }
  if (!vertex_el) {
    fail(file, "header", "no 'vertex' element");
  }
  r.vertices = vertex_el->count;
  auto vertex_has = [&](std::string_view name) {
    return std::any_of(vertex_el->properties.begin(), vertex_el->properties.end(),
                       [&](const PlyProperty& p) { return !p.is_list && p.name == name; });
  };
  r.every_vertex_normal = vertex_has("nx") && vertex_has("ny") && vertex_has("nz");

  ByteReader bin(data, body, enc == Enc::kBig);
  Lines text(data.substr(std::min(body, data.size())));
  std::optional<Tokens> text_tokens;
  std::size_t text_line = lines.number();
  auto next_text = [&]() -> std::optional<std::string_view> {
    while (true) {
      if (text_tokens) {
        if (auto t = text_tokens->next()) return t;
      }
      auto l = text.next();
      if (!l) return std::nullopt;
      ++text_line;
      text_tokens.emplace(*l);
    }
  };
  auto read_value = [&](PlyType t, double& out) -> bool {
    if (r.binary) return ply_read_binary(bin, t, out);
    const auto tok = next_text();
    if (!tok) return false;
    const auto v = parse_double(*tok);
    if (!v) {
      fail(file, where(text_line), "value " + quote(*tok) + " is not a number");
    }
    out = *v;
    return true;
  };

  std::vector<long long> idx;
  for (const auto& e : elements) {
    const bool is_vertex = &e == vertex_el;
    const bool is_face = e.name == "face";
    for (std::size_t i = 0; i < e.count; ++i) {
      const std::string field = e.name + " " + std::to_string(i);
      for (const auto& p : e.properties) {
        if (p.is_list) {
          double nd = 0.0;
          if (!read_value(p.count_type, nd)) {
            fail(file, field, "truncated; the file ends inside element '" + e.name + "'");
          }
          if (nd < 0 || nd > 1e6) {
            fail(file, field, "list length " + std::to_string(nd) + "; expected 0..1000000");
          }
          const auto n = static_cast<std::size_t>(nd);
          const bool indices = is_face && (p.name == "vertex_indices" || p.name == "vertex_index");
          if (indices) idx.clear();
          for (std::size_t k = 0; k < n; ++k) {
            double v = 0.0;
            if (!read_value(p.type, v)) {
              fail(file, field, "truncated; the file ends inside element '" + e.name + "'");
            }
            if (indices) {
              if (!(v >= 0 && v < static_cast<double>(r.vertices)) || v != std::floor(v)) {
                fail(file, field, "vertex index " + std::to_string(static_cast<long long>(v)) +
                                      " out of range; expected 0.." + std::to_string(static_cast<long long>(r.vertices) - 1));
              }
              idx.push_back(static_cast<long long>(v));
            }
          }
          if (indices) {
            if (idx.size() < 3) {
              fail(file, field, std::to_string(idx.size()) + " vertex indices; expected at least 3");
            }
            add_polygon(r, idx);
          }
        } else {
          double v = 0.0;
          if (!read_value(p.type, v)) {
            fail(file, field, "truncated; the file ends inside element '" + e.name + "'");
          }
          if (is_vertex && (p.name == "x" || p.name == "y" || p.name == "z")) {
            if (!std::isfinite(v)) {
              fail(file, field,
                   "coordinate " + p.name + " is not finite; expected a finite number");
            }
            if (!coordinate_in_range(v)) {
              fail(file, field, "coordinate " + p.name + " " + out_of_range(v));
            }
          }
          if (is_vertex && (p.name == "nx" || p.name == "ny" || p.name == "nz") && !std::isfinite(v)) {
            fail(file, field, "normal " + p.name + " is not finite; expected a finite number");
          }
          if (!r.binary && !std::isfinite(v)) {  // OpenMesh's text reader cannot read it
            fail(file, field, "property " + p.name + " is not finite; expected a finite number");
          }
        }
      }
    }
  }
  require_some(r, file);
  return r;
}

// ---------------------------------------------------------------- STL

ScanResult scan_stl(std::string_view data, const std::string& file) {
  ScanResult r;
  // OpenMesh merges STL corners with equal coordinates; count distinct ones the same way.
  std::set<std::array<float, 3>> distinct;
  if (data.empty()) {
    fail(file, "file", "empty; expected an ASCII or binary STL");
  }
  const std::size_t first = data.find_first_not_of(" \t\r\n");
  const bool says_solid = first != std::string_view::npos && data.substr(first, 5) == "solid";
  std::uint32_t n = 0;
  const bool binary_size_ok = data.size() >= 84 && (std::memcpy(&n, data.data() + 80, 4), true) &&
                              84 + 50ULL * n == data.size();
  const bool looks_binary =
      std::any_of(data.begin(), data.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(data.size(), 512)),
                  [](char c) { return c == '\0'; });
  if (binary_size_ok || !says_solid || looks_binary) {
    r.binary = true;
    if (data.size() < 84) {
      fail(file, "header", std::to_string(data.size()) + " bytes; a binary STL needs at least 84 (header and triangle count)");
    }
    if (!binary_size_ok) {
      fail(file, "triangle count", "the header says " + std::to_string(n) + " triangles, which need " +
                                       std::to_string(84 + 50ULL * n) + " bytes; the file has " +
                                       std::to_string(data.size()));
    }
    ByteReader in(data, 84, false);
    for (std::uint32_t t = 0; t < n; ++t) {
      float v[12];
      in.read(v, sizeof(v));
      for (int k = 3; k < 12; ++k) {
        if (!std::isfinite(v[k])) {
          fail(file, "triangle " + std::to_string(t), "vertex coordinate is not finite");
        }
        if (!coordinate_in_range(v[k])) {
          fail(file, "triangle " + std::to_string(t), "vertex coordinate " + out_of_range(v[k]));
        }
      }
      std::uint16_t attr = 0;
      in.read(attr);
      for (int c = 0; c < 3; ++c) {
        distinct.insert({v[3 + 3 * c], v[4 + 3 * c], v[5 + 3 * c]});
      }
      const bool repeated = (std::memcmp(v + 3, v + 6, 12) == 0) || (std::memcmp(v + 6, v + 9, 12) == 0) ||
                            (std::memcmp(v + 3, v + 9, 12) == 0);
      r.degenerate_faces += repeated ? 1 : 0;
    }
    r.triangles = n;
    r.vertices = distinct.size();
    if (n == 0) {
      fail(file, "triangle count", "0; expected at least one triangle");
    }
    return r;
  }
  // ASCII: solid NAME / facet normal n n n / outer loop / vertex x y z (x3) / endloop / endfacet.
  Lines lines(data);
  lines.next();  // "solid name..."
  bool ended = false;
  int state = 0;  // 0: expect facet or endsolid, 1: outer loop, 2-4: vertex, 5: endloop, 6: endfacet
  float corner[3][3] = {};
  while (auto line = lines.next()) {
    Tokens tok(*line);
    const auto key = tok.next();
    if (!key) continue;
    const std::string field = where(lines.number());
    auto expect = [&](std::string_view want) {
      if (*key != want) {
        fail(file, field, "found " + quote(*key) + "; expected '" + std::string(want) + "'");
      }
    };
    switch (state) {
      case 0:
        if (*key == "endsolid") {
          ended = true;
          break;
        }
        expect("facet");
        state = 1;
        break;
      case 1:
        expect("outer");
        state = 2;
        break;
      case 2:
      case 3:
      case 4: {
        expect("vertex");
        const std::string vfield = field + " (triangle " + std::to_string(r.triangles) + ")";
        for (int k = 0; k < 3; ++k) {
          corner[state - 2][k] = static_cast<float>(finite_coordinate(tok.next(), file, vfield));
        }
        distinct.insert({corner[state - 2][0], corner[state - 2][1], corner[state - 2][2]});
        ++state;
        break;
      }
      case 5:
        expect("endloop");
        state = 6;
        break;
      case 6:
        expect("endfacet");
        ++r.triangles;
        if (std::memcmp(corner[0], corner[1], 12) == 0 || std::memcmp(corner[1], corner[2], 12) == 0 ||
            std::memcmp(corner[0], corner[2], 12) == 0) {
          ++r.degenerate_faces;
        }
        state = 0;
        break;
      default:
        break;
    }
    if (ended) break;
  }
  if (!ended) {
    fail(file, "endsolid", "missing; the file is truncated (" + std::to_string(r.triangles) + " complete triangles read)");
  }
  if (r.triangles == 0) {
    fail(file, "facets", "none found; expected at least one triangle");
  }
  r.vertices = distinct.size();
  return r;
}

// ---------------------------------------------------------------- OM

// OM (OpenMesh's own binary format, version 2: half-edge connectivity). OpenMesh's reader asserts
// on chunk shapes it does not expect and builds whatever connectivity the indices say, so a
// damaged file would abort or crash it: every chunk's framing is checked here, only the chunks a
// triangle mesh needs are accepted (positions, vertex and face normals, the three topology
// chunks), and the connectivity must be a consistent half-edge structure of triangles.
namespace {

struct OmChunk {
  unsigned name = 0, entity = 0, type = 0, is_float = 0, dim = 0, bits = 0;
};

OmChunk om_chunk(std::uint16_t h) {
  return {(h >> 1) & 1U, (h >> 2) & 7U, (h >> 5) & 15U, (h >> 10) & 1U, ((h >> 11) & 7U) + 1,
          (h >> 14) & 3U};
}

constexpr unsigned kOmVertex = 0, kOmFace = 2, kOmHalfedge = 6, kOmSentinel = 7;
constexpr unsigned kOmPos = 0, kOmNormal = 1, kOmTopology = 7;

// Reads an OM index of 1, 2, 4 or 8 bytes (bits 0..3), signed.
bool om_index(ByteReader& in, unsigned bits, long long& out) {
  switch (bits) {
    case 0: { std::int8_t v; if (!in.read(v)) return false; out = v; return true; }
    case 1: { std::int16_t v; if (!in.read(v)) return false; out = v; return true; }
    case 2: { std::int32_t v; if (!in.read(v)) return false; out = v; return true; }
    default: { std::int64_t v; if (!in.read(v)) return false; out = v; return true; }
  }
}

}  // namespace

ScanResult scan_om(std::string_view data, const std::string& file) {
  ScanResult r;
  r.binary = true;
  if (data.empty()) {
    fail(file, "file", "empty; expected an OpenMesh OM file");
  }
  if (data.size() < 16 || data[0] != 'O' || data[1] != 'M') {
    fail(file, "header", "not an OpenMesh OM file (expected the magic 'OM' and a 16-byte header)");
  }
  const auto version = static_cast<unsigned char>(data[3]);
  if ((version >> 5) != 2) {
    fail(file, "header", "OM version " + std::to_string(version >> 5) + "." +
                             std::to_string(version & 31) + "; expected version 2 (OpenMesh 7 or later)");
  }
  ByteReader in(data, 4, false);
  std::uint32_t nv = 0, nf = 0, ne = 0;
  in.read(nv);
  in.read(nf);
  in.read(ne);
  // Positions alone take 12 bytes a vertex; each face at least a 1-byte halfedge reference.
  const unsigned long long need = 12ULL * nv + 1ULL * nf + 6ULL * ne;
  if (need > data.size() - 16) {
    fail(file, "header", "claims " + std::to_string(nv) + " vertices, " + std::to_string(nf) +
                             " faces and " + std::to_string(ne) + " edges, which need at least " +
                             std::to_string(need) + " bytes; the file holds " +
                             std::to_string(data.size() - 16) + " after the header");
  }
  r.vertices = nv;
  r.triangles = nf;
  if (nv == 0 || nf == 0 || ne == 0) {
    fail(file, "header", "no vertices, faces or edges; expected a mesh with at least one face");
  }
  const std::size_t nh = 2 * static_cast<std::size_t>(ne);
  std::vector<long long> next(nh), to(nh), face(nh), vertex_he(nv), face_he(nf);
  bool have_pos = false, have_he = false, have_vtopo = false, have_ftopo = false;
  for (int c = 0;; ++c) {
    const std::string field = "chunk " + std::to_string(c);
    std::uint16_t raw = 0;
    if (!in.read(raw)) {
      fail(file, field, "the file ends before the end-of-chunks marker; it is truncated");
    }
    const OmChunk h = om_chunk(raw);
    if (h.entity == kOmSentinel) {
      break;
    }
    if (h.name) {
      fail(file, field, "a named (custom) property; expected only positions, normals and topology");
    }
    const bool vec3 = h.is_float && h.dim == 3 && h.bits <= 1;  // float32 or float64 triples
    // Elements in the chunk (the halfedge topology comes per edge, both halfedges together).
    const std::size_t count = h.entity == kOmVertex ? nv : h.entity == kOmFace ? nf : ne;
    if ((h.entity == kOmVertex || h.entity == kOmFace) && (h.type == kOmPos || h.type == kOmNormal) &&
        vec3 && !(h.entity == kOmFace && h.type == kOmPos)) {
      if (h.type == kOmPos && have_pos) {
        fail(file, field, "a second position chunk");
      }
      const std::size_t scalar = h.bits == 0 ? 4 : 8;
      if (count * 3 * scalar > in.remaining()) {
        fail(file, field, "truncated; the file ends inside the chunk");
      }
      for (std::size_t i = 0; i < count * 3; ++i) {
        double v = 0.0;
        if (h.bits == 0) {
          float f = 0.0F;
          in.read(f);
          v = f;
        } else {
          in.read(v);
        }
        if (!std::isfinite(v)) {
          const char* what = h.type == kOmPos ? "coordinate" : "normal";
          fail(file, (h.entity == kOmVertex ? "vertex " : "face ") + std::to_string(i / 3),
               std::string(what) + " is not finite; expected a finite number");
        }
        if (h.type == kOmPos && !coordinate_in_range(v)) {
          fail(file, (h.entity == kOmVertex ? "vertex " : "face ") + std::to_string(i / 3),
               "coordinate " + out_of_range(v));
        }
      }
      if (h.type == kOmPos) {
        have_pos = true;
      } else if (h.entity == kOmVertex) {
        r.every_vertex_normal = true;
      }
      continue;
    }
    // (OpenMesh's writer leaves the float and dimension fields of topology chunks set as they
    // were: only the size field counts there.)
    if (h.type != kOmTopology ||
        !(h.entity == kOmVertex || h.entity == kOmFace || h.entity == kOmHalfedge)) {
      fail(file, field, "entity " + std::to_string(h.entity) + ", type " + std::to_string(h.type) +
                            " (colours, texture coordinates, status or custom data); expected only "
                            "positions, normals and topology");
    }
    bool& seen = h.entity == kOmVertex ? have_vtopo : h.entity == kOmFace ? have_ftopo : have_he;
    if (seen) {
      fail(file, field, "a second topology chunk for the same elements");
    }
    seen = true;
    const std::size_t per = h.entity == kOmHalfedge ? 6 : 1;
    if (count * per * (std::size_t{1} << h.bits) > in.remaining()) {
      fail(file, field, "truncated; the file ends inside the chunk");
    }
    for (std::size_t i = 0; i < count; ++i) {
      if (h.entity == kOmHalfedge) {
        for (std::size_t k = 0; k < 2; ++k) {  // the edge's two halfedges: next, to-vertex, face
          om_index(in, h.bits, next[2 * i + k]);
          om_index(in, h.bits, to[2 * i + k]);
          om_index(in, h.bits, face[2 * i + k]);
        }
      } else {
        om_index(in, h.bits, h.entity == kOmVertex ? vertex_he[i] : face_he[i]);
      }
    }
  }
  if (in.remaining() != 0) {
    fail(file, "file", std::to_string(in.remaining()) + " bytes after the end-of-chunks marker; expected none");
  }
  if (!have_pos || !have_he || !have_vtopo || !have_ftopo) {
    fail(file, "file", "missing the vertex positions or a topology chunk; expected an OM file of a mesh");
  }
  // A consistent half-edge structure: indices in range, next() a permutation that leaves each
  // halfedge where the one before it ended and stays in its face, faces of three halfedges.
  const auto H = static_cast<long long>(nh), V = static_cast<long long>(nv), F = static_cast<long long>(nf);
  std::vector<unsigned char> has_prev(nh, 0);
  for (std::size_t hi = 0; hi < nh; ++hi) {
    if (next[hi] < 0 || next[hi] >= H || to[hi] < 0 || to[hi] >= V || face[hi] < -1 || face[hi] >= F) {
      fail(file, "halfedge " + std::to_string(hi),
           "index out of range (next " + std::to_string(next[hi]) + ", vertex " +
               std::to_string(to[hi]) + ", face " + std::to_string(face[hi]) + ")");
    }
    const auto n = static_cast<std::size_t>(next[hi]);
    if (to[n ^ 1] != to[hi] || face[n] != face[hi] || has_prev[n]) {
      fail(file, "halfedge " + std::to_string(hi),
           "its next halfedge does not continue it; the connectivity is corrupt");
    }
    has_prev[n] = 1;
  }
  std::vector<int> per_face(nf, 0);
  for (std::size_t hi = 0; hi < nh; ++hi) {
    if (face[hi] >= 0) {
      ++per_face[static_cast<std::size_t>(face[hi])];
    }
  }
  // Every next[] is in range by now.
  auto after = [&](long long h) { return next[static_cast<std::size_t>(h)]; };
  for (std::size_t f = 0; f < nf; ++f) {
    const long long h0 = face_he[f];
    if (h0 < 0 || h0 >= H || face[static_cast<std::size_t>(h0)] != static_cast<long long>(f) ||
        per_face[f] != 3 || after(after(after(h0))) != h0) {
      fail(file, "face " + std::to_string(f), "not a triangle of the connectivity; the file is corrupt");
    }
  }
  for (std::size_t v = 0; v < nv; ++v) {
    const long long h0 = vertex_he[v];
    if (h0 < -1 || h0 >= H || (h0 >= 0 && to[static_cast<std::size_t>(h0) ^ 1] != static_cast<long long>(v))) {
      fail(file, "vertex " + std::to_string(v), "its halfedge does not start at it; the file is corrupt");
    }
  }
  return r;
}

}  // namespace sb::modeling::detail

#include "modeling/flow/sampled_volume.h"

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace sb::modeling::flow {
namespace fs = std::filesystem;
using nlohmann::json;
using V3 = Eigen::Vector3d;

namespace {

// Deepest nesting of arrays and objects a file may have (these need 4).
constexpr int kMaxDepth = 64;

static_assert(std::endian::native == std::endian::little,
              "the volume format's raw samples are little-endian floats");

[[noreturn]] void bad(const fs::path& file, const std::string& field, const std::string& value,
                      const std::string& expected) {
  throw std::invalid_argument(file.string() + ": " + field + " = " + value + ", expected " +
                              expected);
}

std::string shown(const json& j) {
  std::string s = j.dump();
  return s.size() > 40 ? s.substr(0, 40) + "..." : s;
}

V3 read_vec3(const json& j, const fs::path& file, const std::string& field) {
  if (!j.contains(field) || !j[field].is_array() || j[field].size() != 3) {
    bad(file, field, j.contains(field) ? shown(j[field]) : "(missing)", "[x, y, z]");
  }
  V3 v;
  for (int i = 0; i < 3; ++i) {
    const json& e = j[field][static_cast<std::size_t>(i)];
    if (!e.is_number() || !std::isfinite(e.get<double>())) {
      bad(file, field + "[" + std::to_string(i) + "]", shown(e), "a finite number");
    }
    v[i] = e.get<double>();
  }
  return v;
}

void write_atomically(const fs::path& path, const void* data, std::size_t bytes) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : ".";
  const fs::path tmp = dir / ("." + path.filename().string() + ".tmp-" + std::to_string(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(bytes));
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw std::runtime_error(tmp.string() + ": write failed");
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot rename the temporary file into place");
  }
}

}  // namespace

double SampledVolume::value(const V3& x) const {
  const double far_outside = inside_below ? iso + 1e3 : iso - 1e3;
  const V3 g = (x - origin_m) / spacing_m;
  double w[3];
  int base[3];
  for (int a = 0; a < 3; ++a) {
    if (!(g[a] >= 0.0) || g[a] > dims[a] - 1) {
      return far_outside;
    }
    base[a] = std::min(static_cast<int>(g[a]), dims[a] - 2);
    w[a] = g[a] - base[a];
  }
  const auto at = [&](int i, int j, int k) {
    return static_cast<double>(
        values[static_cast<std::size_t>(i + dims[0] * (j + dims[1] * k))]);
  };
  double v = 0.0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1;
    const int dy = (c >> 1) & 1;
    const int dz = (c >> 2) & 1;
    const double weight =
        (dx ? w[0] : 1.0 - w[0]) * (dy ? w[1] : 1.0 - w[1]) * (dz ? w[2] : 1.0 - w[2]);
    v += weight * at(base[0] + dx, base[1] + dy, base[2] + dz);
  }
  return v;
}

V3 SampledVolume::gradient(const V3& x) const {
  // Central differences, one-sided at the grid's border (never across it: outside has no data).
  const double h = 0.5 * spacing_m;
  V3 g;
  for (int a = 0; a < 3; ++a) {
    const double lo_m = origin_m[a];
    const double hi_m = origin_m[a] + spacing_m * (dims[a] - 1);
    V3 p = x;
    V3 q = x;
    p[a] = std::max(lo_m, x[a] - h);
    q[a] = std::min(hi_m, x[a] + h);
    g[a] = q[a] > p[a] ? (value(q) - value(p)) / (q[a] - p[a]) : 0.0;
  }
  return g;
}

double SampledVolume::depth_m(const V3& x) const {
  const double v = value(x);
  const double signed_excess = inside_below ? iso - v : v - iso;  // > 0 inside
  if (signed_excess <= 0.0) {
    return signed_excess <= -1e2 ? -spacing_m : signed_excess / std::max(1e-12, gradient(x).norm());
  }
  const double slope = gradient(x).norm();
  // A flat interior (the far side of a thresholded density) is deep, not infinitely deep.
  return slope > 1e-9 ? signed_excess / slope : spacing_m * dims.maxCoeff();
}

V3 SampledVolume::centre_m() const {
  return origin_m + 0.5 * spacing_m * (dims - Eigen::Vector3i::Ones()).cast<double>();
}

double SampledVolume::bounding_radius_m() const {
  return 0.5 * spacing_m * (dims - Eigen::Vector3i::Ones()).cast<double>().norm();
}

SampledVolume load_volume(const fs::path& path) {
  std::ifstream in(path);
  if (!in || fs::is_directory(path)) {
    throw std::invalid_argument(path.string() + ": cannot open the volume file");
  }
  json j;
  // Nesting is limited so that copying a value or showing it in a message (both recursive in
  // nlohmann::json) stays shallow.
  const auto shallow = [&path](int depth, json::parse_event_t, json&) {
    if (depth > kMaxDepth) {
      throw std::invalid_argument(path.string() + ": arrays and objects nested deeper than " +
                                  std::to_string(kMaxDepth) + " levels; expected a volume file");
    }
    return true;
  };
  try {
    j = json::parse(in, shallow);
  } catch (const json::exception& e) {
    throw std::invalid_argument(path.string() + ": not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) {
    bad(path, "(document)", shown(j), "a JSON object");
  }
  if (j.value("format", json()) != kVolumeFormat) {
    bad(path, "format", shown(j.value("format", json())), std::string("\"") + kVolumeFormat + "\"");
  }
  if (!j.contains("version") || !j["version"].is_number_integer() ||
      j["version"].get<long long>() != kVolumeVersion) {
    bad(path, "version", shown(j.value("version", json())), std::to_string(kVolumeVersion));
  }
  SampledVolume v;
  if (!j.contains("dims") || !j["dims"].is_array() || j["dims"].size() != 3) {
    bad(path, "dims", shown(j.value("dims", json())), "[nx, ny, nz]");
  }
  for (int a = 0; a < 3; ++a) {
    const json& d = j["dims"][static_cast<std::size_t>(a)];
    if (!d.is_number_integer() || d.get<long long>() < 2 || d.get<long long>() > 2048) {
      bad(path, "dims[" + std::to_string(a) + "]", shown(d), "an integer in 2..2048");
    }
    v.dims[a] = d.get<int>();
  }
  v.origin_m = read_vec3(j, path, "origin_m");
  if (!j.contains("spacing_m") || !j["spacing_m"].is_number() ||
      !(j["spacing_m"].get<double>() > 0.0) || !std::isfinite(j["spacing_m"].get<double>())) {
    bad(path, "spacing_m", shown(j.value("spacing_m", json())), "a finite number > 0");
  }
  v.spacing_m = j["spacing_m"].get<double>();
  if (j.contains("iso")) {
    if (!j["iso"].is_number() || !std::isfinite(j["iso"].get<double>())) {
      bad(path, "iso", shown(j["iso"]), "a finite number");
    }
    v.iso = j["iso"].get<double>();
  }
  if (j.contains("inside")) {
    const json& s = j["inside"];
    if (s != "below" && s != "above") {
      bad(path, "inside", shown(s), "\"below\" or \"above\"");
    }
    v.inside_below = s == "below";
  }
  const auto count = static_cast<std::size_t>(v.dims.cast<long long>().prod());
  if (j.contains("values")) {
    const json& a = j["values"];
    if (!a.is_array() || a.size() != count) {
      bad(path, "values", shown(a), std::to_string(count) + " numbers (dims' product)");
    }
    v.values.reserve(count);
    for (std::size_t i = 0; i < count; ++i) {
      if (!a[i].is_number() || !std::isfinite(a[i].get<double>())) {
        bad(path, "values[" + std::to_string(i) + "]", shown(a[i]), "a finite number");
      }
      v.values.push_back(a[i].get<float>());
    }
  } else {
    if (!j.contains("data") || !j["data"].is_string()) {
      bad(path, "data", shown(j.value("data", json())),
          "the name of a raw float32 file beside this one (or inline \"values\")");
    }
    const std::string name = j["data"].get<std::string>();
    if (name.empty() || name.find('/') != std::string::npos) {
      bad(path, "data", shown(j["data"]), "a file name in the same folder");
    }
    const fs::path raw = (path.has_parent_path() ? path.parent_path() : fs::path(".")) / name;
    std::error_code ec;
    const auto size = fs::file_size(raw, ec);
    if (ec) {
      bad(path, "data", shown(j["data"]), "an existing file (" + raw.string() + ")");
    }
    if (size != count * sizeof(float)) {
      bad(path, "data", shown(j["data"]),
          std::to_string(count * sizeof(float)) + " bytes (dims' product of float32), the file has " +
              std::to_string(size));
    }
    v.values.resize(count);
    std::ifstream r(raw, std::ios::binary);
    r.read(reinterpret_cast<char*>(v.values.data()), static_cast<std::streamsize>(size));
    if (!r) {
      bad(path, "data", shown(j["data"]), "a readable file");
    }
    for (std::size_t i = 0; i < count; ++i) {
      if (!std::isfinite(v.values[i])) {
        bad(raw, "sample " + std::to_string(i), std::to_string(v.values[i]), "a finite number");
      }
    }
  }
  return v;
}

void save_volume(const SampledVolume& v, const fs::path& path) {
  const std::string raw = path.stem().string() + ".raw";
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  write_atomically(dir / raw, v.values.data(), v.values.size() * sizeof(float));
  const json j = {{"format", kVolumeFormat},
                  {"version", kVolumeVersion},
                  {"dims", {v.dims[0], v.dims[1], v.dims[2]}},
                  {"origin_m", {v.origin_m[0], v.origin_m[1], v.origin_m[2]}},
                  {"spacing_m", v.spacing_m},
                  {"iso", v.iso},
                  {"inside", v.inside_below ? "below" : "above"},
                  {"data", raw}};
  const std::string text = j.dump(2) + "\n";
  write_atomically(path, text.data(), text.size());
}

SampledVolume sample_volume(const std::function<double(const V3&)>& sdf, const V3& lo,
                            const V3& hi, double spacing_m) {
  if (!(spacing_m > 0.0) || !((hi - lo).minCoeff() > 0.0)) {
    throw std::invalid_argument("sample_volume: expected spacing > 0 and hi > lo");
  }
  SampledVolume v;
  v.spacing_m = spacing_m;
  v.origin_m = lo;
  for (int a = 0; a < 3; ++a) {
    v.dims[a] = std::max(2, static_cast<int>(std::ceil((hi[a] - lo[a]) / spacing_m)) + 1);
  }
  v.values.reserve(static_cast<std::size_t>(v.dims.prod()));
  for (int k = 0; k < v.dims[2]; ++k) {
    for (int j = 0; j < v.dims[1]; ++j) {
      for (int i = 0; i < v.dims[0]; ++i) {
        v.values.push_back(static_cast<float>(sdf(lo + spacing_m * V3(i, j, k))));
      }
    }
  }
  return v;
}

ShapeField volume_shape(const SampledVolume& volume) {
  if (volume.values.size() != static_cast<std::size_t>(volume.dims.prod()) ||
      volume.dims.minCoeff() < 2) {
    throw std::invalid_argument("volume: samples do not match dims");
  }
  ShapeField s;
  // The field holds its own copy: a ShapeField outlives the call that made it.
  auto shared = std::make_shared<const SampledVolume>(volume);
  s.depth = [shared](const V3& x) { return shared->depth_m(x); };
  s.centre = volume.centre_m();
  s.bound_radius_m = volume.bounding_radius_m();
  return s;
}

FlowRunReport apply_volume(MeshEditor& editor, const SampledVolume& volume, PrimitiveOp op,
                           const ShapeFlowParams& params, const FlowParams& flow, int max_steps) {
  return run_shape_flow(editor, volume_shape(volume),
                        op == PrimitiveOp::kBlend ? ShapeDirection::kOutward
                                                  : ShapeDirection::kInward,
                        params, flow, max_steps);
}

}  // namespace sb::modeling::flow

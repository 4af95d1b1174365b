#include "calibration/calibration_file.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <sstream>

#include <fcntl.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "haptics/devices/capabilities.h"

namespace sb::calibration {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Deepest nesting of arrays and objects a file may have (these need 4).
constexpr int kMaxDepth = 64;
// Bounds of what a workstation's calibration can hold: frames and screen corners within 100 m of
// the world's origin, a tracker's offset from the point it registers within 2 m.
constexpr double kMaxWorkspaceM = 100.0;
constexpr double kMaxTrackerOffsetM = 2.0;

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw CalibrationFileError(file_ + ": " + field + ": " + what);
  }
  static std::string shown(const json& j) {
    std::string s = j.dump();
    return s.size() > 40 ? s.substr(0, 40) + "..." : s;
  }
  const json& member(const json& obj, const std::string& field, const std::string& key) const {
    if (!obj.is_object()) {
      fail(field, "found " + shown(obj) + "; expected an object");
    }
    const auto it = obj.find(key);
    if (it == obj.end()) {
      fail(field + "." + key, "missing");
    }
    return *it;
  }
  double number(const json& j, const std::string& field) const {
    if (!j.is_number()) {
      fail(field, "found " + shown(j) + "; expected a number");
    }
    const double v = j.get<double>();
    if (!std::isfinite(v)) {
      fail(field, "found " + shown(j) + "; expected a finite number");
    }
    return v;
  }
  Eigen::Vector3d vec3(const json& j, const std::string& field) const {
    if (!j.is_array() || j.size() != 3) {
      fail(field, "found " + shown(j) + "; expected [x, y, z]");
    }
    return {number(j[0], field + "[0]"), number(j[1], field + "[1]"), number(j[2], field + "[2]")};
  }
  // A position or offset in metres, each coordinate within +-limit_m (beyond that it is no
  // workstation's: a value of 1e308 made every registration and screen that used it NaN).
  Eigen::Vector3d position(const json& j, const std::string& field, double limit_m) const {
    const Eigen::Vector3d v = vec3(j, field);
    if (!(v.cwiseAbs().maxCoeff() <= limit_m)) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "; expected coordinates within +-%g m", limit_m);
      fail(field, "found " + shown(j) + buf);
    }
    return v;
  }
  // A top-level section, when present: an object (a section of another type was skipped without
  // a word, and its calibration was silently not applied).
  const json* section(const json& doc, const std::string& key, bool nullable = false) const {
    const auto it = doc.find(key);
    if (it == doc.end() || (nullable && it->is_null())) {
      return nullptr;
    }
    if (!it->is_object()) {
      fail(key, "found " + shown(*it) + "; expected an object" + (nullable ? " or null" : ""));
    }
    return &*it;
  }
  Eigen::Isometry3d pose(const json& j, const std::string& field) const {
    if (!j.is_array() || j.size() != 4) {
      fail(field, "found " + shown(j) + "; expected a 4x4 matrix as 4 rows");
    }
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r) {
      const json& row = j[static_cast<std::size_t>(r)];
      if (!row.is_array() || row.size() != 4) {
        fail(field + "[" + std::to_string(r) + "]", "found " + shown(row) + "; expected 4 numbers");
      }
      for (int c = 0; c < 4; ++c) {
        m(r, c) = number(row[static_cast<std::size_t>(c)], field + "[" + std::to_string(r) + "][" + std::to_string(c) + "]");
      }
    }
    const Eigen::Matrix3d rot = m.topLeftCorner<3, 3>();
    if ((rot.transpose() * rot - Eigen::Matrix3d::Identity()).norm() > 1e-6 || rot.determinant() < 0.0 ||
        (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9) {
      fail(field, "expected a rigid transform (orthonormal rotation, last row 0 0 0 1)");
    }
    if (!(m.topRightCorner<3, 1>().cwiseAbs().maxCoeff() <= kMaxWorkspaceM)) {
      fail(field, "translation beyond +-" + std::to_string(static_cast<int>(kMaxWorkspaceM)) +
                      " m; expected a frame of the workstation");
    }
    Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
    t.linear() = rot;
    t.translation() = m.topRightCorner<3, 1>();
    return t;
  }
  std::string text(const json& j, const std::string& field) const {
    if (!j.is_string()) {
      fail(field, "found " + shown(j) + "; expected a string");
    }
    return j.get<std::string>();
  }

 private:
  std::string file_;
};

json to_json(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json to_json(const Eigen::Isometry3d& t) {
  json rows = json::array();
  const Eigen::Matrix4d m = t.matrix();
  for (int r = 0; r < 4; ++r) {
    rows.push_back(json::array({m(r, 0), m(r, 1), m(r, 2), m(r, 3)}));
  }
  return rows;
}

const char* kTrackerKeys[] = {"left", "right", "head"};
const char* kArmKeys[] = {"left", "right"};

}  // namespace

Eigen::Isometry3d Calibration::T_world_base(const std::string& key) const {
  const auto it = trackers.find(key);
  return it == trackers.end() ? Eigen::Isometry3d::Identity() : it->second.T_world_base;
}

Calibration load_calibration(const fs::path& path) {
  const std::string file = path.string();
  Reader r(file);
  std::ifstream in(path, std::ios::binary);
  if (!in || fs::is_directory(path)) {
    r.fail("file", "cannot be opened; expected a calibration file written by `sculptbench calibrate`");
  }
  std::stringstream ss;
  ss << in.rdbuf();
  json doc;
  // Nesting is limited so that copying a value or showing it in a message (both recursive in
  // nlohmann::json) stays shallow.
  const auto shallow = [&r](int depth, json::parse_event_t, json&) {
    if (depth > kMaxDepth) {
      r.fail("file", "arrays and objects nested deeper than " + std::to_string(kMaxDepth) +
                         " levels; expected a calibration file");
    }
    return true;
  };
  try {
    doc = json::parse(ss.str(), shallow);
  } catch (const json::exception& e) {
    r.fail("file", std::string("not valid JSON (") + e.what() + "); the file is truncated or corrupt");
  }
  const std::string format = r.text(r.member(doc, "(top)", "format"), "format");
  if (format != kCalibrationFormat) {
    r.fail("format", "found \"" + format + "\"; expected \"" + kCalibrationFormat + "\"");
  }
  const double version = r.number(r.member(doc, "(top)", "version"), "version");
  if (version != kCalibrationVersion) {
    r.fail("version", "found " + std::to_string(version) + "; expected " + std::to_string(kCalibrationVersion));
  }
  Calibration c;
  if (const json* devices_section = r.section(doc, "devices")) {
    const json& devices = *devices_section;
    for (const char* key : kTrackerKeys) {
      if (devices.contains(key)) {
        const std::string f = std::string("devices.") + key;
        const json& d = devices[key];
        c.devices[key] = {r.text(r.member(d, f, "name"), f + ".name"),
                          r.text(r.member(d, f, "serial"), f + ".serial"),
                          r.text(r.member(d, f, "mounting"), f + ".mounting")};
      }
    }
  }
  if (const json* reg_section = r.section(doc, "registration")) {
    const json& reg = *reg_section;
    for (const char* key : kTrackerKeys) {
      if (reg.contains(key)) {
        const std::string f = std::string("registration.") + key;
        TrackerRegistration t;
        t.T_world_base = r.pose(r.member(reg[key], f, "T_world_base"), f + ".T_world_base");
        t.p_tracker = r.position(r.member(reg[key], f, "p_tracker_m"), f + ".p_tracker_m",
                                 kMaxTrackerOffsetM);
        c.trackers[key] = t;
      }
    }
    if (reg.contains("rms_m")) c.registration_rms_m = r.number(reg["rms_m"], "registration.rms_m");
    if (reg.contains("max_m")) c.registration_max_m = r.number(reg["max_m"], "registration.max_m");
  }
  if (const json* screen_section = r.section(doc, "screen", /*nullable=*/true)) {
    const json& s = *screen_section;
    ScreenRectangle rect;
    rect.lower_left =
        r.position(r.member(s, "screen", "lower_left"), "screen.lower_left", kMaxWorkspaceM);
    rect.lower_right =
        r.position(r.member(s, "screen", "lower_right"), "screen.lower_right", kMaxWorkspaceM);
    rect.upper_right =
        r.position(r.member(s, "screen", "upper_right"), "screen.upper_right", kMaxWorkspaceM);
    rect.upper_left =
        r.position(r.member(s, "screen", "upper_left"), "screen.upper_left", kMaxWorkspaceM);
    rect.width_m = (rect.lower_right - rect.lower_left).norm();
    rect.height_m = (rect.upper_left - rect.lower_left).norm();
    if (rect.width_m < 0.01 || rect.height_m < 0.01) {
      r.fail("screen", "the corners span less than 1 cm; expected a screen rectangle");
    }
    c.screen = rect;
  }
  if (const json* gravity_section = r.section(doc, "gravity")) {
    const json& g = *gravity_section;
    for (const char* key : kArmKeys) {
      if (!g.contains(key)) continue;
      const std::string f = std::string("gravity.") + key;
      const json& a = g[key];
      GridSpec spec;
      spec.min_m = r.position(r.member(a, f, "min_m"), f + ".min_m", kMaxWorkspaceM);
      spec.max_m = r.position(r.member(a, f, "max_m"), f + ".max_m", kMaxWorkspaceM);
      const json& nodes = r.member(a, f, "nodes");
      const Eigen::Vector3d n = r.vec3(nodes, f + ".nodes");
      for (int k = 0; k < 3; ++k) {
        if (n[k] < 2 || n[k] > 200 || n[k] != std::floor(n[k])) {
          r.fail(f + ".nodes", "found " + Reader::shown(nodes) + "; expected whole numbers 2..200");
        }
      }
      spec.nodes = n.cast<int>();
      if (!((spec.max_m - spec.min_m).array() > 0).all()) {
        r.fail(f + ".max_m", "expected max_m > min_m on every axis");
      }
      const json& forces = r.member(a, f, "forces_n");
      const auto count = static_cast<std::size_t>(spec.nodes.prod());
      if (!forces.is_array() || forces.size() != count) {
        r.fail(f + ".forces_n", "found " + std::to_string(forces.is_array() ? forces.size() : 0) +
                                    " entries; expected " + std::to_string(count) + " (nodes x*y*z)");
      }
      std::vector<Eigen::Vector3d> values;
      values.reserve(count);
      for (std::size_t i = 0; i < count; ++i) {
        const std::string fi = f + ".forces_n[" + std::to_string(i) + "]";
        const Eigen::Vector3d v = r.vec3(forces[i], fi);
        // The force that held the arm up against gravity there: upward, and within what any
        // supported device can push (a field of 1000 N downward used to drive both wrists down
        // at the guard's limit, with no warning).
        // (A norm that overflows is inf, above the cap too.)
        if (!(v.y() >= 0.0) || !(v.norm() <= haptics::kHapticMasterRatingN)) {
          r.fail(fi, "found " + Reader::shown(forces[i]) +
                         "; expected the force that holds the arm up there: y >= 0, at most " +
                         std::to_string(static_cast<int>(haptics::kHapticMasterRatingN)) + " N");
        }
        values.push_back(v);
      }
      GravityField field(spec, std::move(values));
      if (a.contains("fade_margin_m")) field.fade_margin_m = r.number(a["fade_margin_m"], f + ".fade_margin_m");
      if (a.contains("max_force_n")) field.max_force_n = r.number(a["max_force_n"], f + ".max_force_n");
      if (field.fade_margin_m < 0 || field.max_force_n < 0 || field.max_force_n > 250) {
        r.fail(f, "expected fade_margin_m >= 0 and max_force_n in 0..250");
      }
      c.gravity.emplace(key, std::move(field));
    }
    if (g.contains("user_arm_share")) c.user_arm_share = r.number(g["user_arm_share"], "gravity.user_arm_share");
    if (g.contains("user_arm_weight_n")) c.user_arm_weight_n = r.number(g["user_arm_weight_n"], "gravity.user_arm_weight_n");
    if (c.user_arm_share < 0 || c.user_arm_share > 1) {
      r.fail("gravity.user_arm_share", "found " + std::to_string(c.user_arm_share) + "; expected 0..1");
    }
    if (c.user_arm_weight_n < 0 || c.user_arm_weight_n > 100) {
      r.fail("gravity.user_arm_weight_n", "found " + std::to_string(c.user_arm_weight_n) + "; expected 0..100 N");
    }
    // The share of the user's own arm the fields carry, as calibrate measured it (it used to be
    // lost here: a session using the file carried none of it).
    apply_user_arm_share(c);
  }
  return c;
}

void apply_user_arm_share(Calibration& c) {
  for (auto& [key, field] : c.gravity) {
    field.extra_force_n = Eigen::Vector3d(0.0, c.user_arm_share * c.user_arm_weight_n, 0.0);
  }
}

void save_calibration(const Calibration& c, const fs::path& path) {
  json doc;
  doc["format"] = kCalibrationFormat;
  doc["version"] = kCalibrationVersion;
  json devices = json::object();
  for (const auto& [k, d] : c.devices) {
    devices[k] = {{"name", d.name}, {"serial", d.serial}, {"mounting", d.mounting}};
  }
  doc["devices"] = devices;
  json reg = json::object();
  for (const auto& [k, t] : c.trackers) {
    reg[k] = {{"T_world_base", to_json(t.T_world_base)}, {"p_tracker_m", to_json(t.p_tracker)}};
  }
  reg["rms_m"] = c.registration_rms_m;
  reg["max_m"] = c.registration_max_m;
  doc["registration"] = reg;
  if (c.screen) {
    doc["screen"] = {{"lower_left", to_json(c.screen->lower_left)},
                     {"lower_right", to_json(c.screen->lower_right)},
                     {"upper_right", to_json(c.screen->upper_right)},
                     {"upper_left", to_json(c.screen->upper_left)},
                     {"width_m", c.screen->width_m},
                     {"height_m", c.screen->height_m}};
  } else {
    doc["screen"] = nullptr;
  }
  json g = json::object();
  for (const auto& [k, f] : c.gravity) {
    json forces = json::array();
    for (const auto& v : f.values()) {
      forces.push_back(to_json(v));
    }
    g[k] = {{"min_m", to_json(f.spec().min_m)},
            {"max_m", to_json(f.spec().max_m)},
            {"nodes", json::array({f.spec().nodes.x(), f.spec().nodes.y(), f.spec().nodes.z()})},
            {"forces_n", forces},
            {"fade_margin_m", f.fade_margin_m},
            {"max_force_n", f.max_force_n}};
  }
  g["user_arm_share"] = c.user_arm_share;
  g["user_arm_weight_n"] = c.user_arm_weight_n;
  doc["gravity"] = g;

  // Never a NaN or infinity (JSON has none: they would be written as null, and the file refused
  // when read): a calibration that holds one is a defect upstream, and the file on disk stays.
  std::string bad;
  const std::function<void(const json&, const std::string&)> find_non_finite =
      [&](const json& j, const std::string& at) {
        if (!bad.empty())
          return;
        if (j.is_number_float() && !std::isfinite(j.get<double>())) {
          bad = at;
        } else if (j.is_object()) {
          for (const auto& [k, v] : j.items())
            find_non_finite(v, at.empty() ? k : at + "." + k);
        } else if (j.is_array()) {
          for (std::size_t i = 0; i < j.size(); ++i)
            find_non_finite(j[i], at + "[" + std::to_string(i) + "]");
        }
      };
  find_non_finite(doc, "");
  if (!bad.empty()) {
    throw std::runtime_error(path.string() + ": not written: " + bad +
                             " is not a finite number (the calibration computed is invalid)");
  }
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  if (std::error_code ec; fs::is_directory(path, ec)) {
    throw std::invalid_argument(path.string() +
                                ": is a folder; expected the path of a file to write");
  }
  std::string tmp_name = ".";
  tmp_name += path.filename().string();
  tmp_name += ".tmp-";
  tmp_name += std::to_string(::getpid());
  const fs::path tmp = dir / tmp_name;
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      throw std::runtime_error(path.string() + ": cannot write (folder missing or read-only)");
    }
    out << doc.dump(2) << "\n";
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw std::runtime_error(path.string() + ": write failed");
    }
  }
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    const std::string why = ec.message();  // (before remove() sets ec again)
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": rename failed: " + why);
  }
}

std::vector<std::string> check_devices(const Calibration& c,
                                       const std::map<std::string, DeviceIdentity>& attached) {
  std::vector<std::string> out;
  for (const auto& [key, want] : c.devices) {
    const auto it = attached.find(key);
    if (it == attached.end()) {
      out.push_back("calibration of '" + key + "' (" + want.name + ") but no such device is attached");
      continue;
    }
    const DeviceIdentity& got = it->second;
    if (got.name != want.name || got.serial != want.serial) {
      out.push_back("calibration of '" + key + "' was measured on " + want.name + " serial '" + want.serial +
                    "', attached is " + got.name + " serial '" + got.serial + "'; recalibrate");
    } else if (got.mounting != want.mounting) {
      out.push_back("calibration of '" + key + "' was measured with mounting '" + want.mounting +
                    "', the device now reports mounting '" + got.mounting + "'; recalibrate");
    }
  }
  return out;
}

}  // namespace sb::calibration

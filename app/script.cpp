#include "app/script.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "app/json_input.h"
#include "haptics/sim/hand_postures.h"

namespace sb::app {
namespace {

using nlohmann::json;

class Ctx {
 public:
  explicit Ctx(std::string file) : file_(std::move(file)) {}
  [[noreturn]] void fail(const std::string& field, const json& value,
                         const std::string& expected) const {
    std::string v = value.dump();
    if (v.size() > 60) {
      v = v.substr(0, 57) + "...";
    }
    throw ScriptError(file_ + ": " + field + ": " + v + ": expected " + expected);
  }
  const json& need(const json& obj, const std::string& path, const char* key) const {
    if (!obj.contains(key)) {
      fail(path + "." + key, nullptr, "a value (the field is required)");
    }
    return obj.at(key);
  }
  double number(const json& v, const std::string& path, double lo, double hi,
                const std::string& expected) const {
    if (!v.is_number() || !std::isfinite(v.get<double>()) || v.get<double>() < lo ||
        v.get<double>() > hi) {
      fail(path, v, expected);
    }
    return v.get<double>();
  }
  Eigen::Vector3d vec3(const json& v, const std::string& path, double limit) const {
    if (!v.is_array() || v.size() != 3) {
      fail(path, v, "an array of 3 numbers (metres)");
    }
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i) {
      out[i] = number(v[i], path + "[" + std::to_string(i) + "]", -limit, limit,
                      "a number within +-" + std::to_string(limit).substr(0, 4));
    }
    return out;
  }
  Eigen::Quaterniond quat(const json& v, const std::string& path) const {
    if (!v.is_array() || v.size() != 4) {
      fail(path, v, "[w, x, y, z], a unit quaternion");
    }
    Eigen::Quaterniond q(number(v[0], path + "[0]", -1e3, 1e3, "a number"),
                         number(v[1], path + "[1]", -1e3, 1e3, "a number"),
                         number(v[2], path + "[2]", -1e3, 1e3, "a number"),
                         number(v[3], path + "[3]", -1e3, 1e3, "a number"));
    if (std::abs(q.norm() - 1.0) > 1e-3) {
      fail(path, v, "a unit quaternion (norm 1 within 0.001)");
    }
    return q.normalized();
  }
  void only(const json& obj, const std::string& path, std::initializer_list<const char*> keys) const {
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      if (std::none_of(keys.begin(), keys.end(), [&](const char* k) { return it.key() == k; })) {
        std::string list;
        for (const char* k : keys) {
          list += (list.empty() ? "" : ", ") + std::string(k);
        }
        fail(path + "." + it.key(), it.value(), "one of the known fields (" + list + ")");
      }
    }
  }

 private:
  std::string file_;
};

double time_field(const Ctx& c, const json& obj, const std::string& path, double duration) {
  return c.number(c.need(obj, path, "t_s"), path + ".t_s", 0.0, duration,
                  "a time in seconds within [0, duration_s]");
}

std::vector<HandKey> parse_hand(const Ctx& c, const json& arr, const std::string& path,
                                double duration, int hand) {
  if (!arr.is_array() || arr.empty()) {
    c.fail(path, arr, "a non-empty array of keyframes");
  }
  std::vector<HandKey> keys;
  HandKey prev;
  prev.position_m = haptics::sim::rest_targets().hands[hand].T_world_hand.translation();
  prev.angles_rad = haptics::sim::rest_targets().hands[hand].angles_rad;
  prev.posture = "relaxed";
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const std::string p = path + "[" + std::to_string(i) + "]";
    const json& k = arr[i];
    if (!k.is_object()) {
      c.fail(p, k, "a keyframe object");
    }
    c.only(k, p, {"t_s", "position_m", "orientation_wxyz", "posture", "glove_rad", "buttons"});
    HandKey key = prev;
    key.t_s = time_field(c, k, p, duration);
    if (!keys.empty() && key.t_s <= keys.back().t_s) {
      c.fail(p + ".t_s", k["t_s"], "a time later than the previous keyframe's " +
                                       std::to_string(keys.back().t_s));
    }
    if (k.contains("position_m")) {
      key.position_m = c.vec3(k["position_m"], p + ".position_m", 2.0);
    }
    if (k.contains("orientation_wxyz")) {
      key.orientation = c.quat(k["orientation_wxyz"], p + ".orientation_wxyz");
    }
    if (k.contains("posture")) {
      const json& v = k["posture"];
      haptics::sim::PostureShape shape;
      if (!v.is_string() || !haptics::sim::named_posture(v.get<std::string>(), shape)) {
        std::string names;
        for (auto n : haptics::sim::posture_names()) {
          names += (names.empty() ? "" : ", ") + std::string(n);
        }
        c.fail(p + ".posture", v, "one of " + names);
      }
      key.angles_rad = haptics::sim::posture_angles(shape);
      key.posture = v.get<std::string>();
    }
    if (k.contains("glove_rad")) {
      const json& g = k["glove_rad"];
      if (!g.is_object()) {
        c.fail(p + ".glove_rad", g, "an object of joint name -> angle in radians");
      }
      for (auto it = g.begin(); it != g.end(); ++it) {
        const int j = haptics::glove_joint_from_name(it.key().c_str());
        if (j < 0) {
          c.fail(p + ".glove_rad." + it.key(), it.value(),
                 "a glove joint name (thumb_roll, index_pip, ..., wrist_yaw)");
        }
        key.angles_rad[j] = c.number(it.value(), p + ".glove_rad." + it.key(), -1.5, 3.0,
                                     "an angle in radians within [-1.5, 3]");
      }
      key.posture = "";
    }
    if (k.contains("buttons")) {
      const json& b = k["buttons"];
      if (!b.is_array()) {
        c.fail(p + ".buttons", b, "an array of pressed button numbers 0..31");
      }
      key.buttons = 0;
      for (std::size_t n = 0; n < b.size(); ++n) {
        const int bit = static_cast<int>(c.number(b[n], p + ".buttons[" + std::to_string(n) + "]",
                                                  0, 31, "a button number 0..31"));
        key.buttons |= 1U << bit;
      }
    }
    keys.push_back(key);
    prev = key;
  }
  return keys;
}

// A clay tool's `clay`: {"box": {min_m, max_m, cells, roughness_m}} or {"mesh": FILE}.
ClaySpec parse_clay(const Ctx& c, const json& clay, const std::string& p, const std::string& file) {
  ClaySpec t;
  if (!clay.is_object() || clay.size() != 1 || !(clay.contains("box") || clay.contains("mesh"))) {
    c.fail(p, clay, "{\"box\": {min_m, max_m, cells, roughness_m}} or {\"mesh\": FILE}");
  }
  if (clay.contains("box")) {
    const json& box = clay["box"];
    if (!box.is_object()) {
      c.fail(p + ".box", box, "an object with min_m, max_m and cells");
    }
    c.only(box, p + ".box", {"min_m", "max_m", "cells", "roughness_m"});
    t.box_min_m = c.vec3(c.need(box, p + ".box", "min_m"), p + ".box.min_m", 2.0);
    t.box_max_m = c.vec3(c.need(box, p + ".box", "max_m"), p + ".box.max_m", 2.0);
    if (!((t.box_max_m - t.box_min_m).array() > 0.0).all()) {
      c.fail(p + ".box.max_m", box["max_m"], "greater than min_m on every axis");
    }
    if (box.contains("cells")) {
      const json& n = box["cells"];
      if (!n.is_number_integer() || n.get<long long>() < 1 || n.get<long long>() > 256) {
        c.fail(p + ".box.cells", n, "an integer number of cells within [1, 256]");
      }
      t.box_cells = n.get<int>();
    }
    if (box.contains("roughness_m")) {
      t.roughness_m = c.number(box["roughness_m"], p + ".box.roughness_m", 0.0, 0.01,
                               "a roughness of the top face within [0, 0.01] m");
    }
  } else {
    const json& m = clay["mesh"];
    if (!m.is_string() || m.get<std::string>().empty()) {
      c.fail(p + ".mesh", m, "a mesh file name (relative to the script's folder)");
    }
    const std::filesystem::path path(m.get<std::string>());
    t.mesh_path =
        (path.is_absolute() ? path : std::filesystem::path(file).parent_path() / path).string();
    if (!std::filesystem::is_regular_file(t.mesh_path)) {
      c.fail(p + ".mesh", m, "an existing mesh file (looked for " + t.mesh_path + ")");
    }
  }
  return t;
}

// The version-2 `sander` object: the sanding tool (app/sander_tool.h).
SanderToolSpec parse_sander(const Ctx& c, const json& v, const std::string& file) {
  if (!v.is_object()) {
    c.fail(".sander", v, "an object (the sanding tool's settings)");
  }
  c.only(v, ".sander", {"clay", "hand", "pad_radius_m", "rate_per_n_m", "stiffness_n_per_m",
                        "friction", "geometry_rate_hz", "max_edge_m"});
  SanderToolSpec t;
  if (v.contains("clay")) {
    t.clay = parse_clay(c, v["clay"], ".sander.clay", file);
  }
  if (v.contains("hand")) {
    if (v["hand"] == "left") {
      t.hand = haptics::kLeftHand;
    } else if (v["hand"] != "right") {
      c.fail(".sander.hand", v["hand"], "\"left\" or \"right\"");
    }
  }
  if (v.contains("pad_radius_m")) {
    t.pad.radius_m = c.number(v["pad_radius_m"], ".sander.pad_radius_m", 0.003, 0.2,
                              "a pad radius within [0.003, 0.2] m");
  }
  if (v.contains("rate_per_n_m")) {
    t.sanding.rate_per_n_m = c.number(v["rate_per_n_m"], ".sander.rate_per_n_m", 0.0, 1000.0,
                                      "a smoothing rate within [0, 1000] per newton metre");
  }
  if (v.contains("stiffness_n_per_m")) {
    t.force.stiffness_n_per_m = c.number(v["stiffness_n_per_m"], ".sander.stiffness_n_per_m",
                                         10.0, 20000.0, "a pad stiffness within [10, 20000] N/m");
  }
  if (v.contains("friction")) {
    t.force.friction_coefficient = c.number(v["friction"], ".sander.friction", 0.0, 2.0,
                                            "a friction coefficient within [0, 2]");
  }
  if (v.contains("geometry_rate_hz")) {
    t.geometry_rate_hz = c.number(v["geometry_rate_hz"], ".sander.geometry_rate_hz", 1.0, 1000.0,
                                  "a geometry rate within [1, 1000] Hz");
  }
  if (v.contains("max_edge_m")) {
    t.sanding.max_edge_m = c.number(v["max_edge_m"], ".sander.max_edge_m", 5e-4, 0.02,
                                    "an edge length within [0.0005, 0.02] m");
    t.sanding.min_edge_m = 0.4 * t.sanding.max_edge_m;
  }
  return t;
}

// The version-2 `flow` object: the surface-flow grab tool (app/flow_tool.h).
FlowToolSpec parse_flow(const Ctx& c, const json& v, const std::string& file) {
  if (!v.is_object()) {
    c.fail(".flow", v, "an object (the surface-flow tool's settings)");
  }
  c.only(v, ".flow", {"model", "hand", "radius_m", "stiffness_n_per_m", "mobility",
                      "grab_distance_m", "geometry_rate_hz"});
  FlowToolSpec t;
  if (v.contains("model")) {
    const json& m = v["model"];
    if (!m.is_object() || m.size() != 1 || !(m.contains("sphere") || m.contains("mesh"))) {
      c.fail(".flow.model", m, "{\"sphere\": {centre_m, radius_m, subdivisions}} or {\"mesh\": FILE}");
    }
    if (m.contains("sphere")) {
      const json& sp = m["sphere"];
      if (!sp.is_object()) {
        c.fail(".flow.model.sphere", sp, "an object with centre_m, radius_m, subdivisions");
      }
      c.only(sp, ".flow.model.sphere", {"centre_m", "radius_m", "subdivisions"});
      if (sp.contains("centre_m")) {
        t.sphere_centre_m = c.vec3(sp["centre_m"], ".flow.model.sphere.centre_m", 2.0);
      }
      if (sp.contains("radius_m")) {
        t.sphere_radius_m = c.number(sp["radius_m"], ".flow.model.sphere.radius_m", 0.005, 1.0,
                                     "a radius within [0.005, 1] m");
      }
      if (sp.contains("subdivisions")) {
        const json& n = sp["subdivisions"];
        if (!n.is_number_integer() || n.get<long long>() < 0 || n.get<long long>() > 7) {
          c.fail(".flow.model.sphere.subdivisions", n, "an integer within [0, 7]");
        }
        t.sphere_subdivisions = n.get<int>();
      }
    } else {
      const json& f = m["mesh"];
      if (!f.is_string() || f.get<std::string>().empty()) {
        c.fail(".flow.model.mesh", f, "a mesh file name (relative to the script's folder)");
      }
      const std::filesystem::path path(f.get<std::string>());
      t.mesh_path =
          (path.is_absolute() ? path : std::filesystem::path(file).parent_path() / path).string();
      if (!std::filesystem::is_regular_file(t.mesh_path)) {
        c.fail(".flow.model.mesh", f, "an existing mesh file (looked for " + t.mesh_path + ")");
      }
    }
  }
  if (v.contains("hand")) {
    if (v["hand"] == "left") {
      t.hand = haptics::kLeftHand;
    } else if (v["hand"] != "right") {
      c.fail(".flow.hand", v["hand"], "\"left\" or \"right\"");
    }
  }
  if (v.contains("radius_m")) {
    t.grab.radius_m = c.number(v["radius_m"], ".flow.radius_m", 0.002, 1.0,
                               "the grab's support radius within [0.002, 1] m");
  }
  if (v.contains("stiffness_n_per_m")) {
    t.grab.stiffness_n_per_m = c.number(v["stiffness_n_per_m"], ".flow.stiffness_n_per_m", 1.0,
                                        5000.0, "a spring stiffness within [1, 5000] N/m");
  }
  if (v.contains("mobility")) {
    t.grab.mobility_m_per_s_per_n = c.number(v["mobility"], ".flow.mobility", 1e-4, 10.0,
                                             "a surface speed per newton within [0.0001, 10] m/s/N");
  }
  if (v.contains("grab_distance_m")) {
    t.grab_distance_m = c.number(v["grab_distance_m"], ".flow.grab_distance_m", 0.001, 0.2,
                                 "a grab distance within [0.001, 0.2] m");
  }
  if (v.contains("geometry_rate_hz")) {
    t.geometry_rate_hz = c.number(v["geometry_rate_hz"], ".flow.geometry_rate_hz", 1.0, 1000.0,
                                  "a geometry rate within [1, 1000] Hz");
  }
  return t;
}

// A `primitive` and its dimensions in event params (path ".events[i].params"): sphere, cylinder,
// torus or box; `axis` may name the hand's axis ("hand_x", ...) where axis_from_hand is given.
modeling::flow::ImplicitPrimitive parse_primitive(const Ctx& c, const json& v, const std::string& path,
                                                  int* axis_from_hand) {
  namespace fl = modeling::flow;
  const json& prim = c.need(v, path, "primitive");
  fl::ImplicitPrimitive p;
  if (prim == "sphere") {
    p.kind = fl::ImplicitPrimitive::Kind::kSphere;
  } else if (prim == "cylinder") {
    p.kind = fl::ImplicitPrimitive::Kind::kCylinder;
  } else if (prim == "torus") {
    p.kind = fl::ImplicitPrimitive::Kind::kTorus;
  } else if (prim == "box") {
    p.kind = fl::ImplicitPrimitive::Kind::kBox;
  } else {
    c.fail(path + ".primitive", prim, "one of sphere, cylinder, torus, box");
  }
  const auto need_num = [&](const char* key, double lo, double hi, const std::string& expected) {
    return c.number(c.need(v, path, key), path + "." + key, lo, hi, expected);
  };
  using K = fl::ImplicitPrimitive::Kind;
  if (p.kind == K::kBox) {
    p.half_extent_m = c.vec3(c.need(v, path, "half_extent_m"), path + ".half_extent_m", 1.0);
    for (int i = 0; i < 3; ++i) {
      if (!(p.half_extent_m[i] >= 0.001)) {
        c.fail(path + ".half_extent_m[" + std::to_string(i) + "]", v["half_extent_m"][i],
               "a half extent within [0.001, 1] m");
      }
    }
    p.radius_m = p.half_extent_m.norm();
  } else {
    p.radius_m = need_num("radius_m", 0.001, 1.0, "a radius within [0.001, 1] m");
  }
  if (p.kind == K::kTorus) {
    p.minor_radius_m = need_num("minor_radius_m", 0.001, 1.0, "a tube radius within [0.001, 1] m");
    if (p.minor_radius_m >= p.radius_m) {
      c.fail(path + ".minor_radius_m", v["minor_radius_m"],
             "a tube radius below radius_m (" + std::to_string(p.radius_m) + ")");
    }
  }
  if (p.kind == K::kCylinder) {
    p.half_length_m = need_num("half_length_m", 0.001, 1.0, "a half length within [0.001, 1] m");
  }
  if (v.contains("axis")) {
    const json& a = v["axis"];
    if (a == "hand_x" || a == "hand_y" || a == "hand_z") {
      if (axis_from_hand == nullptr) {
        c.fail(path + ".axis", a, "a non-zero direction (there is no hand here)");
      }
      *axis_from_hand = a.get<std::string>().back() - 'x';
    } else {
      p.axis = c.vec3(a, path + ".axis", 1e3);
      if (!(p.axis.norm() > 1e-9)) {
        c.fail(path + ".axis", a, "a non-zero direction or \"hand_x\", \"hand_y\", \"hand_z\"");
      }
      p.axis.normalize();
      if (p.kind == K::kBox) {
        p.box_frame = fl::box_frame_along(p.axis);
      }
    }
  }
  try {
    fl::validate(p);
  } catch (const std::invalid_argument& e) {
    c.fail(path, v, std::string("valid primitive parameters (") + e.what() + ")");
  }
  return p;
}

// The params of a `flow.tool` event (path: ".events[i].params"): the tool and its parameters.
FlowToolChoice parse_flow_tool(const Ctx& c, const json& v, const std::string& path) {
  namespace fl = modeling::flow;
  const json& tool = c.need(v, path, "tool");
  FlowToolChoice t;
  const std::string name = tool.is_string() ? tool.get<std::string>() : "";
  if (name == "grab") {
    t.kind = FlowToolKind::kGrab;
  } else if (name == "emboss") {
    t.kind = FlowToolKind::kEmboss;
  } else if (name == "engrave") {
    t.kind = FlowToolKind::kEngrave;
  } else if (name == "blend") {
    t.kind = FlowToolKind::kBlend;
  } else if (name == "drill") {
    t.kind = FlowToolKind::kDrill;
  } else {
    c.fail(path + ".tool", tool, "one of grab, emboss, engrave, blend, drill");
  }
  const auto num = [&](const char* key, double lo, double hi, const std::string& expected) {
    return c.number(v[key], path + "." + key, lo, hi, expected);
  };
  const auto shape_flow = [&]() {
    if (v.contains("speed_m_per_s")) {
      t.speed_m_per_s = num("speed_m_per_s", 1e-4, 10.0, "a front speed within [0.0001, 10] m/s");
    }
    if (v.contains("smoothing_m2_per_s")) {
      t.smoothing_m2_per_s = num("smoothing_m2_per_s", 0.0, 1e-2,
                                 "a curvature coefficient within [0, 0.01] m^2/s");
    }
  };
  const auto merge_field = [&]() {
    if (v.contains("merge")) {
      if (!v["merge"].is_boolean()) {
        c.fail(path + ".merge", v["merge"], "true or false");
      }
      t.merge = v["merge"].get<bool>();
    }
  };
  if (t.kind == FlowToolKind::kGrab) {
    c.only(v, path, {"tool", "radius_m", "stiffness_n_per_m", "mobility"});
    if (v.contains("radius_m")) {
      t.grab_radius_m = num("radius_m", 0.002, 1.0, "the grab's support radius within [0.002, 1] m");
    }
    if (v.contains("stiffness_n_per_m")) {
      t.grab_stiffness_n_per_m =
          num("stiffness_n_per_m", 1.0, 5000.0, "a spring stiffness within [1, 5000] N/m");
    }
    if (v.contains("mobility")) {
      t.grab_mobility =
          num("mobility", 1e-4, 10.0, "a surface speed per newton within [0.0001, 10] m/s/N");
    }
  } else if (t.kind == FlowToolKind::kEmboss || t.kind == FlowToolKind::kEngrave) {
    c.only(v, path, {"tool", "blob_radius_m", "base_strength", "pressure_gain_per_n", "iso",
                     "contact_stiffness_n_per_m", "friction", "merge", "speed_m_per_s",
                     "smoothing_m2_per_s"});
    t.stroke.radius_m = 0.0;  // 3 mean edges of the model
    if (v.contains("blob_radius_m")) {
      t.stroke.radius_m = num("blob_radius_m", 0.001, 0.1, "a blob radius within [0.001, 0.1] m");
    }
    if (v.contains("base_strength")) {
      t.stroke.base_strength = num("base_strength", 0.1, 10.0, "a strength within [0.1, 10]");
    }
    if (v.contains("pressure_gain_per_n")) {
      t.stroke.pressure_gain_per_n =
          num("pressure_gain_per_n", 0.0, 10.0, "a gain within [0, 10] per newton");
    }
    if (v.contains("iso")) {
      t.stroke.iso = num("iso", 0.01, 0.99, "an iso value within [0.01, 0.99]");
    }
    if (t.stroke.iso >= t.stroke.base_strength) {
      c.fail(path + ".iso", v.value("iso", json(t.stroke.iso)),
             "an iso value below base_strength (" + std::to_string(t.stroke.base_strength) + ")");
    }
    if (v.contains("contact_stiffness_n_per_m")) {
      t.contact_stiffness_n_per_m = num("contact_stiffness_n_per_m", 0.0, 5000.0,
                                        "a contact stiffness (lambda) within [0, 5000] N/m");
    }
    if (v.contains("friction")) {
      t.friction = num("friction", 0.0, 2.0, "a friction coefficient (mu) within [0, 2]");
    }
    merge_field();
    shape_flow();
  } else {
    c.only(v, path, {"tool", "primitive", "radius_m", "minor_radius_m", "half_length_m",
                     "half_extent_m", "axis", "offset_m", "centre_m", "merge", "max_merges",
                     "speed_m_per_s", "smoothing_m2_per_s"});
    t.primitive = parse_primitive(c, v, path, &t.axis_from_hand);
    if (v.contains("offset_m")) {
      t.offset_m = c.vec3(v["offset_m"], path + ".offset_m", 1.0);
    }
    if (v.contains("centre_m")) {
      if (v.contains("offset_m")) {
        c.fail(path + ".centre_m", v["centre_m"], "either centre_m or offset_m, not both");
      }
      t.centre_m = c.vec3(v["centre_m"], path + ".centre_m", 2.0);
    }
    merge_field();
    if (v.contains("max_merges")) {
      const json& m = v["max_merges"];
      if (!m.is_number_integer() || m.get<long long>() < 1 || m.get<long long>() > 64) {
        c.fail(path + ".max_merges", m, "an integer within [1, 64]");
      }
      t.max_merges = m.get<int>();
    }
    shape_flow();
  }
  return t;
}

// The params of a `flow.cut`, `flow.stitch` or `flow.paste` event (path ".events[i].params").
FlowEdit parse_flow_edit(const Ctx& c, const std::string& name, const json& v,
                         const std::string& path, const std::string& file) {
  FlowEdit e;
  if (name == "flow.cut") {
    e.kind = FlowEdit::Kind::kCut;
    c.only(v, path, {"primitive", "radius_m", "minor_radius_m", "half_length_m", "half_extent_m",
                     "axis", "centre_m", "keep"});
    e.primitive = parse_primitive(c, v, path, nullptr);
    e.primitive.centre_m = c.vec3(c.need(v, path, "centre_m"), path + ".centre_m", 10.0);
    if (v.contains("keep")) {
      if (v["keep"] == "inside") {
        e.keep_inside = true;
      } else if (v["keep"] != "outside") {
        c.fail(path + ".keep", v["keep"], "\"outside\" (the primitive's inside is removed) or \"inside\"");
      }
    }
  } else if (name == "flow.stitch") {
    e.kind = FlowEdit::Kind::kStitch;
    c.only(v, path, {});
  } else {
    e.kind = FlowEdit::Kind::kPaste;
    c.only(v, path, {"mesh", "offset_m", "detail_preserving"});
    const json& f = c.need(v, path, "mesh");
    if (!f.is_string() || f.get<std::string>().empty()) {
      c.fail(path + ".mesh", f, "a patch mesh file name (relative to the script's folder)");
    }
    const std::filesystem::path patch(f.get<std::string>());
    e.patch_path =
        (patch.is_absolute() ? patch : std::filesystem::path(file).parent_path() / patch).string();
    if (!std::filesystem::is_regular_file(e.patch_path)) {
      c.fail(path + ".mesh", f, "an existing mesh file (looked for " + e.patch_path + ")");
    }
    if (v.contains("offset_m")) {
      e.offset_m = c.vec3(v["offset_m"], path + ".offset_m", 1.0);
    }
    if (v.contains("detail_preserving")) {
      if (!v["detail_preserving"].is_boolean()) {
        c.fail(path + ".detail_preserving", v["detail_preserving"], "true or false");
      }
      e.detail_preserving = v["detail_preserving"].get<bool>();
    }
  }
  return e;
}

// The version-2 `rake` object: the clay-scraping tool (app/rake_tool.h).
RakeToolSpec parse_rake(const Ctx& c, const json& v, const std::string& file) {
  namespace sc = modeling::scraping;
  if (!v.is_object()) {
    c.fail(".rake", v, "an object (the rake tool's settings)");
  }
  c.only(v, ".rake", {"clay", "material", "model", "blade", "hold", "grip_half_span_m",
                      "geometry_rate_hz", "max_edge_m"});
  RakeToolSpec t;
  if (v.contains("hold")) {
    if (v["hold"] == "joints") {
      t.spherical_joints = true;
    } else if (v["hold"] != "wrists") {
      c.fail(".rake.hold", v["hold"],
             "\"wrists\" (the two-arm workstation) or \"joints\" (two 3-DOF devices on spherical joints)");
    }
  }
  if (v.contains("clay")) {
    t.clay = parse_clay(c, v["clay"], ".rake.clay", file);
  }
  if (v.contains("material")) {
    const json& m = v["material"];
    const sc::ClayMaterial* clay = m.is_string() ? sc::find_clay(m.get<std::string>()) : nullptr;
    if (clay == nullptr) {
      std::string names;
      for (const auto& p : sc::clay_presets()) {
        names += (names.empty() ? "" : ", ") + std::string(p.name);
      }
      c.fail(".rake.material", m, "one of the clay presets (" + names + ")");
    }
    t.force.material = *clay;
  } else {
    t.force.material = *sc::find_clay("medium_oil_clay");
  }
  if (v.contains("model")) {
    if (v["model"] == "cutting-pressure") {
      t.force.model = sc::ForceModel::kCuttingPressure;
    } else if (v["model"] == "merchant") {
      t.force.model = sc::ForceModel::kMerchant;
    } else {
      c.fail(".rake.model", v["model"], "\"cutting-pressure\" (k_p A) or \"merchant\"");
    }
  }
  double rake_angle_deg = 10.0;
  if (v.contains("blade")) {
    const json& b = v["blade"];
    if (!b.is_object()) {
      c.fail(".rake.blade", b, "an object with the blade's profile and angles");
    }
    c.only(b, ".rake.blade", {"profile", "width_m", "sagitta_m", "height_m", "rake_angle_deg",
                              "clearance_angle_deg"});
    const double width = b.contains("width_m")
                             ? c.number(b["width_m"], ".rake.blade.width_m", 0.005, 0.5,
                                        "a blade width within [0.005, 0.5] m")
                             : 0.05;
    const json profile = b.value("profile", json("straight"));
    if (profile == "straight") {
      t.rake.profile = sc::RakeProfile::straight(width);
    } else if (profile == "arc") {
      const double sag = c.number(c.need(b, ".rake.blade", "sagitta_m"), ".rake.blade.sagitta_m",
                                  1e-4, width / 2.0, "an arc sagitta within (0, width_m / 2] m");
      t.rake.profile = sc::RakeProfile::arc(width, sag);
    } else {
      c.fail(".rake.blade.profile", b["profile"], "\"straight\" or \"arc\"");
    }
    if (b.contains("height_m")) {
      t.rake.height_m = c.number(b["height_m"], ".rake.blade.height_m", 0.002, 0.3,
                                 "a blade height within [0.002, 0.3] m");
    }
    if (b.contains("rake_angle_deg")) {
      rake_angle_deg = c.number(b["rake_angle_deg"], ".rake.blade.rake_angle_deg", 0.0, 60.0,
                                "a rake angle within [0, 60] degrees");
    }
    if (b.contains("clearance_angle_deg")) {
      t.rake.clearance_angle_rad =
          c.number(b["clearance_angle_deg"], ".rake.blade.clearance_angle_deg", 0.0, 25.0,
                   "a clearance angle within [0, 25] degrees") * M_PI / 180.0;
    }
  } else {
    t.rake.profile = sc::RakeProfile::straight(0.05);
  }
  // The hands hold the blade tilted back by the rake angle: pulled toward the user (+z), the
  // rake face leans back from the cutting direction.
  t.rake.rake_angle_rad = rake_angle_deg * M_PI / 180.0;
  t.grip.up_in_wrist = Eigen::Vector3d(0.0, std::cos(t.rake.rake_angle_rad), -std::sin(t.rake.rake_angle_rad));
  if (v.contains("grip_half_span_m")) {
    t.rake.grip_half_span_m = c.number(v["grip_half_span_m"], ".rake.grip_half_span_m", 0.01, 0.5,
                                       "half the distance between the grips within [0.01, 0.5] m");
  }
  if (v.contains("geometry_rate_hz")) {
    t.geometry_rate_hz = c.number(v["geometry_rate_hz"], ".rake.geometry_rate_hz", 1.0, 1000.0,
                                  "a geometry rate within [1, 1000] Hz");
  }
  if (v.contains("max_edge_m")) {
    t.removal.max_edge_m = c.number(v["max_edge_m"], ".rake.max_edge_m", 2e-4, 0.02,
                                    "an edge length within [0.0002, 0.02] m");
    t.removal.min_edge_m = 0.4 * t.removal.max_edge_m;
    t.removal.max_substep_m = 0.5 * t.removal.max_edge_m;
  } else {
    t.removal.max_edge_m = 0.0;  // from the clay's own resolution (rake_tool.h)
  }
  try {
    sc::validate(t.rake);
  } catch (const std::invalid_argument& e) {
    c.fail(".rake.blade", v.value("blade", json::object()), e.what());
  }
  return t;
}

// The version-2 `frames` array: stereo frames to render at chosen times.
std::vector<FrameSpec> parse_frames(const Ctx& c, const json& arr, double duration) {
  if (!arr.is_array()) {
    c.fail(".frames", arr, "an array of frames ({\"t_s\": ...})");
  }
  std::vector<FrameSpec> frames;
  for (std::size_t i = 0; i < arr.size(); ++i) {
    const std::string p = ".frames[" + std::to_string(i) + "]";
    const json& f = arr[i];
    if (!f.is_object()) {
      c.fail(p, f, "a frame object");
    }
    c.only(f, p, {"t_s", "timeline_s", "output", "size", "name"});
    FrameSpec spec;
    spec.t_s = time_field(c, f, p, duration);
    if (!frames.empty() && spec.t_s < frames.back().t_s) {
      c.fail(p + ".t_s", f["t_s"], "frames in time order");
    }
    if (f.contains("timeline_s")) {
      spec.timeline_s = c.number(f["timeline_s"], p + ".timeline_s", 0.0, 3600.0,
                                 "a timeline time in seconds within [0, 3600]");
    }
    if (f.contains("output")) {
      const json& o = f["output"];
      const auto mode =
          o.is_string() ? render::parse_output_mode(o.get<std::string>()) : std::nullopt;
      if (!mode) {
        c.fail(p + ".output", o, "one of separate, sbs, tb, anaglyph, mono");
      }
      spec.output = *mode;
    }
    if (f.contains("size")) {
      const json& z = f["size"];
      if (!z.is_array() || z.size() != 2 || !z[0].is_number_integer() ||
          !z[1].is_number_integer() || z[0].get<long long>() < 16 || z[0].get<long long>() > 4096 ||
          z[1].get<long long>() < 16 || z[1].get<long long>() > 4096) {
        c.fail(p + ".size", z, "[width, height] of one eye in pixels, each within [16, 4096]");
      }
      spec.width = z[0].get<int>();
      spec.height = z[1].get<int>();
    }
    if (f.contains("name")) {
      const json& n = f["name"];
      const std::string name = n.is_string() ? n.get<std::string>() : std::string();
      if (name.empty() || name.size() > 64 ||
          name.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-") !=
              std::string::npos) {
        c.fail(p + ".name", n, "a file name of 1-64 letters, digits, '_' or '-' (no extension)");
      }
      spec.name = name;
    } else {
      char buf[32];
      std::snprintf(buf, sizeof buf, "frame_%02zu", i);
      spec.name = buf;
    }
    // Two frames of one name would write one file, the second over the first.
    for (const auto& earlier : frames) {
      if (earlier.name == spec.name) {
        c.fail(p + ".name", f.contains("name") ? f["name"] : json(spec.name),
               "a name no other frame has (each frame is written to NAME.png)");
      }
    }
    frames.push_back(spec);
  }
  return frames;
}

// The version-2 `sketch` object: the sketching tool's settings and widgets.
SketchToolSpec parse_sketch(const Ctx& c, const json& v) {
  if (!v.is_object()) {
    c.fail(".sketch", v, "an object (the sketching tool's settings)");
  }
  c.only(v, ".sketch", {"unit_m", "iso_level", "kernel", "support_radius", "resolution",
                        "dwell_ticks", "dominant_hand", "timeline", "workspace"});
  SketchToolSpec t;
  if (v.contains("kernel")) {
    if (v["kernel"] == "inverse-square") {
      t.kernel = modeling::metaballs::Kernel::kInverseSquare;
    } else if (v["kernel"] == "bounded") {
      t.kernel = modeling::metaballs::Kernel::kBounded;
    } else {
      c.fail(".sketch.kernel", v["kernel"], "\"inverse-square\" (the paper's) or \"bounded\"");
    }
  }
  if (v.contains("support_radius")) {
    if (t.kernel != modeling::metaballs::Kernel::kBounded) {
      c.fail(".sketch.support_radius", v["support_radius"],
             "no support radius for the inverse-square kernel (it needs \"kernel\": \"bounded\")");
    }
    t.support_radius = c.number(v["support_radius"], ".sketch.support_radius", 0.01, 1000.0,
                                "the bounded kernel's support radius within [0.01, 1000] model units");
  }
  if (v.contains("unit_m")) {
    t.unit_m = c.number(v["unit_m"], ".sketch.unit_m", 0.001, 1.0,
                        "metres per model unit within [0.001, 1]");
  }
  if (v.contains("iso_level")) {
    t.iso_level = c.number(v["iso_level"], ".sketch.iso_level", 1e-3, 1e3,
                           "an iso level within [0.001, 1000]");
  }
  if (v.contains("resolution")) {
    const json& r = v["resolution"];
    if (!r.is_number_integer() || r.get<long long>() < 8 || r.get<long long>() > 256) {
      c.fail(".sketch.resolution", r, "an integer number of cells within [8, 256]");
    }
    t.resolution = r.get<int>();
  }
  if (v.contains("dwell_ticks")) {
    const json& d = v["dwell_ticks"];
    if (!d.is_number_integer() || d.get<long long>() < 1 || d.get<long long>() > 10000) {
      c.fail(".sketch.dwell_ticks", d, "an integer number of ticks within [1, 10000]");
    }
    t.dwell_ticks = d.get<int>();
  }
  if (v.contains("dominant_hand")) {
    const json& h = v["dominant_hand"];
    if (h == "left") {
      t.dominant_hand = haptics::kLeftHand;
    } else if (h == "right") {
      t.dominant_hand = haptics::kRightHand;
    } else {
      c.fail(".sketch.dominant_hand", h, "\"left\" or \"right\"");
    }
  }
  if (v.contains("timeline")) {
    const json& w = v["timeline"];
    if (!w.is_object()) {
      c.fail(".sketch.timeline", w, "an object with start_m, end_m, duration_s");
    }
    c.only(w, ".sketch.timeline", {"start_m", "end_m", "duration_s", "grab_radius_m"});
    t.timeline.present = true;
    t.timeline.start_m =
        c.vec3(c.need(w, ".sketch.timeline", "start_m"), ".sketch.timeline.start_m", 2.0);
    t.timeline.end_m =
        c.vec3(c.need(w, ".sketch.timeline", "end_m"), ".sketch.timeline.end_m", 2.0);
    t.timeline.duration_s = c.number(c.need(w, ".sketch.timeline", "duration_s"),
                                     ".sketch.timeline.duration_s", 0.001, 3600.0,
                                     "a duration in seconds within (0, 3600]");
    if (w.contains("grab_radius_m")) {
      t.timeline.grab_radius_m = c.number(w["grab_radius_m"], ".sketch.timeline.grab_radius_m",
                                          0.001, 0.5, "a radius in metres within [0.001, 0.5]");
    }
  }
  if (v.contains("workspace")) {
    const json& w = v["workspace"];
    if (!w.is_object()) {
      c.fail(".sketch.workspace", w, "an object with centre_m, handle_m");
    }
    c.only(w, ".sketch.workspace", {"centre_m", "handle_m", "grab_radius_m"});
    t.workspace.present = true;
    t.workspace.centre_m =
        c.vec3(c.need(w, ".sketch.workspace", "centre_m"), ".sketch.workspace.centre_m", 2.0);
    t.workspace.handle_m =
        c.vec3(c.need(w, ".sketch.workspace", "handle_m"), ".sketch.workspace.handle_m", 2.0);
    if (w.contains("grab_radius_m")) {
      t.workspace.grab_radius_m = c.number(w["grab_radius_m"], ".sketch.workspace.grab_radius_m",
                                           0.001, 0.5, "a radius in metres within [0.001, 0.5]");
    }
  }
  return t;
}

}  // namespace

Script parse_script(const json& j, const std::string& file) {
  const Ctx c(file);
  if (!j.is_object()) {
    c.fail("(top level)", j, "a JSON object");
  }
  c.only(j, "", {"format", "version", "name", "seed", "duration_s", "loop_rate_hz", "hands",
                 "head", "events", "faults", "sketch", "frames", "rake", "sander", "flow"});
  const json& format = c.need(j, "", "format");
  if (format != "sculptbench-script") {
    c.fail(".format", format, "\"sculptbench-script\"");
  }
  const json& version = c.need(j, "", "version");
  if (!version.is_number_integer() || version.get<long long>() < 1 ||
      version.get<long long>() > kScriptVersion) {
    c.fail(".version", version, "1 or 2");
  }
  Script s;
  s.file = file;
  if (j.contains("name")) {
    if (!j["name"].is_string()) {
      c.fail(".name", j["name"], "a string");
    }
    s.name = j["name"].get<std::string>();
  }
  if (j.contains("seed")) {
    if (!j["seed"].is_number_unsigned()) {
      c.fail(".seed", j["seed"], "a non-negative integer");
    }
    s.seed = j["seed"].get<std::uint64_t>();
  }
  s.duration_s = c.number(c.need(j, "", "duration_s"), ".duration_s", 0.001, 600.0,
                          "a duration in seconds within (0, 600]");
  if (j.contains("loop_rate_hz")) {
    s.loop_rate_hz = c.number(j["loop_rate_hz"], ".loop_rate_hz", 100.0, 4000.0,
                              "a rate in Hz within [100, 4000]");
  }
  if (j.contains("hands")) {
    const json& h = j["hands"];
    if (!h.is_object()) {
      c.fail(".hands", h, "an object with \"left\" and/or \"right\" keyframe arrays");
    }
    c.only(h, ".hands", {"left", "right"});
    for (int hand = 0; hand < haptics::kHands; ++hand) {
      const char* name = haptics::hand_name(hand);
      if (h.contains(name)) {
        s.hands[hand] = parse_hand(c, h[name], std::string(".hands.") + name, s.duration_s, hand);
      }
    }
  }
  if (j.contains("head")) {
    const json& arr = j["head"];
    if (!arr.is_array()) {
      c.fail(".head", arr, "an array of keyframes");
    }
    for (std::size_t i = 0; i < arr.size(); ++i) {
      const std::string p = ".head[" + std::to_string(i) + "]";
      if (!arr[i].is_object()) {
        c.fail(p, arr[i], "a keyframe object");
      }
      c.only(arr[i], p, {"t_s", "position_m", "orientation_wxyz"});
      HeadKey k;
      k.position_m = s.head.empty() ? haptics::sim::rest_targets().T_world_head.translation()
                                    : s.head.back().position_m;
      k.orientation = s.head.empty() ? Eigen::Quaterniond::Identity() : s.head.back().orientation;
      k.t_s = time_field(c, arr[i], p, s.duration_s);
      if (!s.head.empty() && k.t_s <= s.head.back().t_s) {
        c.fail(p + ".t_s", arr[i]["t_s"], "a time later than the previous keyframe's");
      }
      if (arr[i].contains("position_m")) {
        k.position_m = c.vec3(arr[i]["position_m"], p + ".position_m", 3.0);
      }
      if (arr[i].contains("orientation_wxyz")) {
        k.orientation = c.quat(arr[i]["orientation_wxyz"], p + ".orientation_wxyz");
      }
      s.head.push_back(k);
    }
  }
  if (j.contains("events")) {
    const json& arr = j["events"];
    if (!arr.is_array()) {
      c.fail(".events", arr, "an array of events");
    }
    for (std::size_t i = 0; i < arr.size(); ++i) {
      const std::string p = ".events[" + std::to_string(i) + "]";
      if (!arr[i].is_object()) {
        c.fail(p, arr[i], "an event object");
      }
      c.only(arr[i], p, {"t_s", "name", "params"});
      ScriptEvent e;
      e.t_s = time_field(c, arr[i], p, s.duration_s);
      const json& name = c.need(arr[i], p, "name");
      if (!name.is_string() || name.get<std::string>().find('.') == std::string::npos) {
        c.fail(p + ".name", name, "a dotted event name such as \"haptics.sphere\"");
      }
      e.name = name.get<std::string>();
      e.index = i;
      e.params = arr[i].value("params", json::object());
      if (!e.params.is_object()) {
        c.fail(p + ".params", e.params, "an object");
      }
      // The haptics capability's events and their parameters (app/script_session.cpp,
      // apply_event): a misspelt one would silently be its default, or pass as a later
      // capability's event.
      if (e.name.rfind("haptics.", 0) == 0) {
        const std::string pp = p + ".params";
        if (e.name == "haptics.sphere") {
          c.only(e.params, pp,
                 {"center_m", "radius_m", "stiffness_n_per_m", "damping_n_s_per_m", "max_force_n",
                  "static_friction", "dynamic_friction", "finger_pull_n"});
        } else if (e.name == "haptics.attractor") {
          c.only(e.params, pp,
                 {"hand", "target_m", "stiffness_n_per_m", "capture_radius_m", "max_force_n"});
        } else if (e.name == "haptics.arm") {
          c.only(e.params, pp, {"hand"});
        } else if (e.name == "haptics.clear") {
          if (!e.params.empty()) {
            c.fail(pp, e.params, "no parameters (haptics.clear takes none)");
          }
        } else {
          c.fail(p + ".name", name,
                 "one of haptics.sphere, haptics.attractor, haptics.arm, haptics.clear");
        }
      }
      if (!s.events.empty() && e.t_s < s.events.back().t_s) {
        c.fail(p + ".t_s", arr[i]["t_s"], "events in time order");
      }
      s.events.push_back(std::move(e));
    }
  }
  if (j.contains("sketch")) {
    if (version.get<long long>() < 2) {
      c.fail(".sketch", j["sketch"], "no sketch tool in version 1 (it needs \"version\": 2)");
    }
    s.sketch = parse_sketch(c, j["sketch"]);
  }
  if (j.contains("rake")) {
    if (version.get<long long>() < 2) {
      c.fail(".rake", j["rake"], "no rake tool in version 1 (it needs \"version\": 2)");
    }
    s.rake = parse_rake(c, j["rake"], file);
  }
  if (j.contains("sander")) {
    if (version.get<long long>() < 2) {
      c.fail(".sander", j["sander"], "no sanding tool in version 1 (it needs \"version\": 2)");
    }
    if (s.rake) {
      c.fail(".sander", j["sander"], "one clay tool per script (this one has a rake)");
    }
    s.sander = parse_sander(c, j["sander"], file);
  }
  if (j.contains("flow")) {
    if (version.get<long long>() < 2) {
      c.fail(".flow", j["flow"], "no surface-flow tool in version 1 (it needs \"version\": 2)");
    }
    s.flow = parse_flow(c, j["flow"], file);
  }
  for (std::size_t i = 0; i < s.events.size(); ++i) {
    if (s.events[i].name == "flow.tool") {
      const std::string p = ".events[" + std::to_string(i) + "]";
      if (!s.flow) {
        c.fail(p + ".name", s.events[i].name, "a script with a \"flow\" object (the tool it switches)");
      }
      s.events[i].flow_tool = parse_flow_tool(c, s.events[i].params, p + ".params");
    }
    const std::string& n = s.events[i].name;
    if (n == "flow.cut" || n == "flow.stitch" || n == "flow.paste") {
      const std::string p = ".events[" + std::to_string(i) + "]";
      if (!s.flow) {
        c.fail(p + ".name", n, "a script with a \"flow\" object (the mesh it edits)");
      }
      s.events[i].flow_edit = parse_flow_edit(c, n, s.events[i].params, p + ".params", file);
    }
  }
  if (j.contains("frames")) {
    if (version.get<long long>() < 2) {
      c.fail(".frames", j["frames"], "no stereo frames in version 1 (they need \"version\": 2)");
    }
    s.frames = parse_frames(c, j["frames"], s.duration_s);
  }
  if (j.contains("faults")) {
    const json& arr = j["faults"];
    if (!arr.is_array()) {
      c.fail(".faults", arr, "an array of faults");
    }
    for (std::size_t i = 0; i < arr.size(); ++i) {
      const std::string p = ".faults[" + std::to_string(i) + "]";
      if (!arr[i].is_object()) {
        c.fail(p, arr[i], "a fault object");
      }
      c.only(arr[i], p, {"t_s", "device", "kind", "duration_s", "magnitude"});
      haptics::sim::SimFault f;
      f.start_ns = static_cast<std::int64_t>(std::llround(time_field(c, arr[i], p, s.duration_s) * 1e9));
      const json& dev = c.need(arr[i], p, "device");
      if (!dev.is_string() || !haptics::sim::sim_device_from_name(dev.get<std::string>(), f.device)) {
        c.fail(p + ".device", dev,
               "a device name (left.wrist, right.glove, left.wrist_force, right.finger_force, "
               "left.buttons, head, ...)");
      }
      const json& kind = c.need(arr[i], p, "kind");
      if (!kind.is_string() || !haptics::sim::fault_kind_from_name(kind.get<std::string>(), f.kind)) {
        c.fail(p + ".kind", kind,
               "one of dropout, nan, frozen, timestamp_jump, stall, out_of_range, disconnect");
      }
      {
        using haptics::sim::SimDevice;
        const bool actuator =
            f.device == SimDevice::kLeftWristForce || f.device == SimDevice::kRightWristForce ||
            f.device == SimDevice::kLeftFingerForce || f.device == SimDevice::kRightFingerForce;
        if (actuator && f.kind != haptics::sim::FaultKind::kDisconnect) {
          // An actuator only takes forces: it has no samples to drop, freeze or corrupt (such a
          // fault was accepted and did nothing).
          c.fail(p + ".kind", kind,
                 "disconnect, the one fault of an actuator (" + dev.get<std::string>() + ")");
        }
      }
      const double d = c.number(c.need(arr[i], p, "duration_s"), p + ".duration_s", 0.0, 600.0,
                                "a duration in seconds within [0, 600]");
      f.duration_ns = static_cast<std::int64_t>(std::llround(d * 1e9));
      if (arr[i].contains("magnitude")) {
        f.magnitude = c.number(arr[i]["magnitude"], p + ".magnitude", -100.0, 100.0,
                               "a number within +-100 (seconds for stall and timestamp_jump, "
                               "metres or radians for out_of_range)");
      }
      if (f.kind == haptics::sim::FaultKind::kStall && !(f.magnitude > 0.0 && f.magnitude <= 1.0)) {
        c.fail(p + ".magnitude", arr[i].value("magnitude", json(nullptr)),
               "the stall's length in seconds within (0, 1]");
      }
      s.faults.push_back(f);
    }
  }
  return s;
}

Script load_script(const std::string& path) {
  json j;
  try {
    j = read_json_file(path, "a script (docs/scripted-sessions.md)");
  } catch (const UsageError& e) {
    throw ScriptError(e.what());
  }
  return parse_script(j, path);
}

ScriptPlan::ScriptPlan(const Script& script) : hands_(script.hands), head_(script.head) {}

namespace {

template <class Key>
std::size_t segment(const std::vector<Key>& keys, double t, double& a) {
  // keys non-empty; returns i with keys[i].t_s <= t < keys[i+1].t_s and the fraction a.
  if (t <= keys.front().t_s) {
    a = 0.0;
    return 0;
  }
  const auto it = std::upper_bound(keys.begin(), keys.end(), t,
                                   [](double x, const Key& k) { return x < k.t_s; });
  const std::size_t i = static_cast<std::size_t>(it - keys.begin()) - 1;
  if (i + 1 >= keys.size()) {
    a = 0.0;
    return i;
  }
  a = (t - keys[i].t_s) / (keys[i + 1].t_s - keys[i].t_s);
  return i;
}

}  // namespace

void ScriptPlan::targets_at(std::int64_t t_ns, haptics::sim::UserTargets& out) const noexcept {
  out = haptics::sim::rest_targets();
  const double t = static_cast<double>(t_ns) * 1e-9;
  for (int h = 0; h < haptics::kHands; ++h) {
    const auto& keys = hands_[h];
    if (keys.empty()) {
      continue;
    }
    double a = 0.0;
    const std::size_t i = segment(keys, t, a);
    const HandKey& k0 = keys[i];
    const HandKey& k1 = i + 1 < keys.size() ? keys[i + 1] : keys[i];
    auto& target = out.hands[h];
    target.T_world_hand = Eigen::Isometry3d::Identity();
    target.T_world_hand.linear() = k0.orientation.slerp(a, k1.orientation).toRotationMatrix();
    target.T_world_hand.translation() = k0.position_m + (k1.position_m - k0.position_m) * a;
    for (int j = 0; j < haptics::kGloveAngles; ++j) {
      target.angles_rad[j] = k0.angles_rad[j] + (k1.angles_rad[j] - k0.angles_rad[j]) * a;
    }
    target.buttons = k0.buttons;
  }
  if (!head_.empty()) {
    double a = 0.0;
    const std::size_t i = segment(head_, t, a);
    const HeadKey& k0 = head_[i];
    const HeadKey& k1 = i + 1 < head_.size() ? head_[i + 1] : head_[i];
    out.T_world_head = Eigen::Isometry3d::Identity();
    out.T_world_head.linear() = k0.orientation.slerp(a, k1.orientation).toRotationMatrix();
    out.T_world_head.translation() = k0.position_m + (k1.position_m - k0.position_m) * a;
  }
}

}  // namespace sb::app

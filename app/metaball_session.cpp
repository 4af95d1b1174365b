#include "app/metaball_session.h"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <numbers>
#include <stdexcept>

#include "app/atomic_file.h"
#include "app/json_input.h"
#include "modeling/shown.h"

namespace sb::app {

namespace mb = modeling::metaballs;
using nlohmann::json;

namespace {

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& field, const json& value,
                         const std::string& expected) const {
    std::string v = value.is_discarded() ? std::string("missing") : value.dump();
    if (v.size() > 60) {
      v = v.substr(0, 57) + "...";
    }
    throw std::invalid_argument(file_ + ": " + field + " = " + v + ", expected " + expected);
  }

  const json& member(const json& obj, const std::string& field, const std::string& key,
                     const std::string& expected) const {
    if (!obj.contains(key)) {
      fail(field, json(json::value_t::discarded), expected);
    }
    return obj.at(key);
  }

  double number(const json& v, const std::string& field, const std::string& expected,
                bool positive) const {
    if (!v.is_number() || !std::isfinite(v.get<double>()) ||
        (positive && !(v.get<double>() > 0.0))) {
      fail(field, v, expected);
    }
    return v.get<double>();
  }

  Eigen::Vector3d vec3(const json& v, const std::string& field) const {
    if (!v.is_array() || v.size() != 3) {
      fail(field, v, "an array of 3 finite numbers");
    }
    Eigen::Vector3d out;
    for (int i = 0; i < 3; ++i) {
      out[i] = number(v[static_cast<std::size_t>(i)], field, "an array of 3 finite numbers",
                      false);
    }
    return out;
  }
  // A position in model units, within +-kMaxCoordinate (beyond it the grid that follows the
  // primitives has cells of infinite size, and the whole surface vanished with exit code 0).
  Eigen::Vector3d position(const json& v, const std::string& field) const {
    const Eigen::Vector3d p = vec3(v, field);
    if (!(p.cwiseAbs().maxCoeff() <= kMaxCoordinate)) {
      fail(field, v, "an array of 3 numbers within +-1e6 model units");
    }
    return p;
  }
  // A positive number at most `max` (influences, the iso level, the support radius).
  double positive(const json& v, const std::string& field, double max) const {
    const std::string expected = "a number > 0 and at most " + modeling::shown(max);
    const double x = number(v, field, expected, true);
    if (!(x <= max)) {
      fail(field, v, expected);
    }
    return x;
  }
  // Only the fields the format defines (a typo such as "metaball" was read as no metaballs).
  void only(const json& obj, const std::string& field,
            std::initializer_list<const char*> keys) const {
    for (const auto& [key, value] : obj.items()) {
      if (std::find_if(keys.begin(), keys.end(), [&](const char* k) { return key == k; }) ==
          keys.end()) {
        std::string list;
        for (const char* k : keys) {
          list += (list.empty() ? "" : ", ") + std::string(k);
        }
        fail(field.empty() ? key : field + "." + key, value, "a known field (" + list + ")");
      }
    }
  }
  static constexpr double kMaxCoordinate = 1e6;
  static constexpr double kMaxStrength = 1e9;

  const json& array(const json& obj, const std::string& field, const std::string& key) const {
    if (!obj.contains(key)) {
      static const json empty = json::array();
      return empty;
    }
    const json& a = obj.at(key);
    if (!a.is_array()) {
      fail(field, a, "an array");
    }
    return a;
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

json vec_json(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

mb::Skeleton MetaballSession::skeleton() const { return mb::Skeleton(model, joints); }

mb::FieldModel MetaballSession::model_at(double time_s) const {
  if (joints.empty() || timeline.empty()) {
    return model;
  }
  const auto sk = skeleton();
  return sk.apply(model, timeline.sample(time_s));
}

MetaballSession metaball_session_from_json(const json& j, const std::string& file) {
  const Reader r(file);
  MetaballSession s;
  if (!j.is_object()) {
    r.fail("(document)", j, "a JSON object");
  }
  const json& format = r.member(j, "format", "format", std::string("\"") +
                                                           kMetaballSessionFormat + "\"");
  if (!format.is_string() || format.get<std::string>() != kMetaballSessionFormat) {
    r.fail("format", format, std::string("\"") + kMetaballSessionFormat + "\"");
  }
  const json& version = r.member(j, "version", "version", "1");
  if (!version.is_number_integer() || version.get<long long>() != kMetaballSessionVersion) {
    r.fail("version", version, "1");
  }
  r.only(j, "",
         {"format", "version", "iso_level", "kernel", "support_radius", "unit_m", "resolution",
          "metaballs", "metalines", "skeleton", "animation"});
  s.model.iso_level = r.positive(r.member(j, "iso_level", "iso_level", "a number > 0"), "iso_level",
                                 Reader::kMaxStrength);
  if (j.contains("kernel")) {
    const json& k = j.at("kernel");
    if (k == "inverse-square") {
      s.model.kernel = mb::Kernel::kInverseSquare;
    } else if (k == "bounded") {
      s.model.kernel = mb::Kernel::kBounded;
      s.model.support_radius =
          r.positive(r.member(j, "support_radius", "support_radius", "a number > 0"),
                     "support_radius", Reader::kMaxCoordinate);
    } else {
      r.fail("kernel", k, "\"inverse-square\" or \"bounded\"");
    }
  }
  if (j.contains("unit_m")) {
    s.unit_m = r.number(j.at("unit_m"), "unit_m", "a length in metres > 0 and at most 1000", true);
    if (s.unit_m > kMaxUnitM) {
      r.fail("unit_m", j.at("unit_m"), "a length in metres > 0 and at most 1000");
    }
  }
  if (j.contains("resolution")) {
    const json& res = j.at("resolution");
    if (!res.is_number_integer() || res.get<long long>() < 2 || res.get<long long>() > 1024) {
      r.fail("resolution", res, "an integer from 2 to 1024");
    }
    s.resolution = res.get<int>();
  }
  const json& balls = r.array(j, "metaballs", "metaballs");
  for (std::size_t i = 0; i < balls.size(); ++i) {
    const std::string f = "metaballs[" + std::to_string(i) + "]";
    const json& b = balls[i];
    if (!b.is_object()) {
      r.fail(f, b, "an object with centre and influence");
    }
    r.only(b, f, {"centre", "influence"});
    mb::Metaball m;
    m.centre = r.position(r.member(b, f + ".centre", "centre", "an array of 3 finite numbers"),
                          f + ".centre");
    m.influence = r.positive(r.member(b, f + ".influence", "influence", "a number > 0"),
                             f + ".influence", Reader::kMaxStrength);
    s.model.balls.push_back(m);
  }
  const json& lines = r.array(j, "metalines", "metalines");
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string f = "metalines[" + std::to_string(i) + "]";
    const json& l = lines[i];
    if (!l.is_object()) {
      r.fail(f, l, "an object with a, b and influence");
    }
    r.only(l, f, {"a", "b", "influence"});
    mb::Metaline m;
    m.a = r.position(r.member(l, f + ".a", "a", "an array of 3 finite numbers"), f + ".a");
    m.b = r.position(r.member(l, f + ".b", "b", "an array of 3 finite numbers"), f + ".b");
    m.influence = r.positive(r.member(l, f + ".influence", "influence", "a number > 0"),
                             f + ".influence", Reader::kMaxStrength);
    s.model.lines.push_back(m);
  }
  // Skeleton: joints name their parent; the anchor is a metaball centre or a metaline end.
  std::vector<std::string> parent_names;
  if (j.contains("skeleton")) {
    const json& sk = j.at("skeleton");
    if (!sk.is_object()) {
      r.fail("skeleton", sk, "an object with joints");
    }
    const json& joints = r.array(sk, "skeleton.joints", "joints");
    for (std::size_t i = 0; i < joints.size(); ++i) {
      const std::string f = "skeleton.joints[" + std::to_string(i) + "]";
      const json& jt = joints[i];
      if (!jt.is_object()) {
        r.fail(f, jt, "an object with name, parent and metaball or metaline");
      }
      mb::Joint joint;
      const json& name = r.member(jt, f + ".name", "name", "a non-empty string");
      if (!name.is_string() || name.get<std::string>().empty()) {
        r.fail(f + ".name", name, "a non-empty string");
      }
      joint.name = name.get<std::string>();
      for (const auto& other : s.joints) {
        if (other.name == joint.name) {
          r.fail(f + ".name", name, "a name no other joint has");
        }
      }
      const json& parent = r.member(jt, f + ".parent", "parent", "a joint name or null");
      if (parent.is_null()) {
        parent_names.emplace_back();
      } else if (parent.is_string() && !parent.get<std::string>().empty()) {
        parent_names.push_back(parent.get<std::string>());
      } else {
        r.fail(f + ".parent", parent, "a joint name or null (the root)");
      }
      if (jt.contains("metaball") == jt.contains("metaline")) {
        r.fail(f, jt, "exactly one of \"metaball\" (index) or \"metaline\" (index, with end)");
      }
      if (jt.contains("metaball")) {
        const json& idx = jt.at("metaball");
        if (!idx.is_number_unsigned() || idx.get<std::size_t>() >= s.model.balls.size()) {
          r.fail(f + ".metaball", idx,
                 "a metaball index below " + std::to_string(s.model.balls.size()));
        }
        joint.anchor = {mb::Anchor::Kind::kBallCentre, idx.get<std::size_t>()};
      } else {
        const json& idx = jt.at("metaline");
        if (!idx.is_number_unsigned() || idx.get<std::size_t>() >= s.model.lines.size()) {
          r.fail(f + ".metaline", idx,
                 "a metaline index below " + std::to_string(s.model.lines.size()));
        }
        const json& end = r.member(jt, f + ".end", "end", "\"a\" or \"b\"");
        if (end != "a" && end != "b") {
          r.fail(f + ".end", end, "\"a\" or \"b\"");
        }
        joint.anchor = {end == "a" ? mb::Anchor::Kind::kLineA : mb::Anchor::Kind::kLineB,
                        idx.get<std::size_t>()};
      }
      s.joints.push_back(joint);
    }
    for (std::size_t i = 0; i < s.joints.size(); ++i) {
      if (parent_names[i].empty()) {
        continue;
      }
      bool found = false;
      for (std::size_t k = 0; k < s.joints.size(); ++k) {
        if (s.joints[k].name == parent_names[i]) {
          s.joints[i].parent = k;
          found = true;
        }
      }
      if (!found) {
        r.fail("skeleton.joints[" + std::to_string(i) + "].parent", json(parent_names[i]),
               "the name of another joint");
      }
    }
  }
  try {
    mb::validate(s.model);
    (void)s.skeleton();
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(file + ": " + e.what());
  }
  // Animation: key frames with the root's translation and joint rotations by name.
  if (j.contains("animation")) {
    const json& an = j.at("animation");
    if (!an.is_object()) {
      r.fail("animation", an, "an object with keyframes");
    }
    const json& keys = r.array(an, "animation.keyframes", "keyframes");
    if (!keys.empty() && s.joints.empty()) {
      r.fail("animation.keyframes", keys, "no key frames when there is no skeleton");
    }
    double last = -std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const std::string f = "animation.keyframes[" + std::to_string(i) + "]";
      const json& k = keys[i];
      if (!k.is_object()) {
        r.fail(f, k, "an object with time_s");
      }
      mb::KeyFrame key;
      key.time_s = r.number(r.member(k, f + ".time_s", "time_s", "a finite number of seconds"),
                            f + ".time_s", "a finite number of seconds", false);
      if (key.time_s <= last) {
        r.fail(f + ".time_s", k.at("time_s"), "a time after the previous key frame's");
      }
      last = key.time_s;
      key.pose.rotations.assign(s.joints.size(), Eigen::Quaterniond::Identity());
      if (k.contains("root_translation")) {
        key.pose.root_translation = r.position(k.at("root_translation"), f + ".root_translation");
      }
      if (k.contains("rotations")) {
        const json& rot = k.at("rotations");
        if (!rot.is_object()) {
          r.fail(f + ".rotations", rot, "an object from joint name to rotation");
        }
        for (const auto& [name, value] : rot.items()) {
          const std::string rf = f + ".rotations." + name;
          std::optional<std::size_t> idx;
          for (std::size_t q = 0; q < s.joints.size(); ++q) {
            if (s.joints[q].name == name) {
              idx = q;
            }
          }
          if (!idx) {
            r.fail(rf, json(name), "the name of a joint");
          }
          if (!value.is_object()) {
            r.fail(rf, value, "{\"quaternion\": [w, x, y, z]} or {\"axis\": [x, y, z], "
                              "\"angle_deg\": a}");
          }
          Eigen::Quaterniond q;
          if (value.contains("quaternion")) {
            const json& qa = value.at("quaternion");
            if (!qa.is_array() || qa.size() != 4) {
              r.fail(rf + ".quaternion", qa, "[w, x, y, z], not all zero");
            }
            double c[4];
            for (std::size_t e = 0; e < 4; ++e) {
              c[e] = r.number(qa[e], rf + ".quaternion", "[w, x, y, z], not all zero", false);
            }
            q = Eigen::Quaterniond(c[0], c[1], c[2], c[3]);
            // (A norm that overflows, components beyond about 1e154, would normalise to zero:
            // no rotation at all where one was asked for.)
            if (!(q.norm() > 1e-9) || !std::isfinite(q.norm())) {
              r.fail(rf + ".quaternion", qa, "[w, x, y, z], not all zero, of a finite length");
            }
            // Keep a unit quaternion bit for bit (so that a saved session reloads the same).
            if (std::abs(q.norm() - 1.0) > 1e-12) {
              q.normalize();
            }
          } else {
            const Eigen::Vector3d axis =
                r.vec3(r.member(value, rf + ".axis", "axis", "an array of 3 finite numbers"),
                       rf + ".axis");
            if (!(axis.norm() > 1e-12) || !std::isfinite(axis.norm())) {
              r.fail(rf + ".axis", value.at("axis"), "a non-zero axis of a finite length");
            }
            const json& angle =
                r.member(value, rf + ".angle_deg", "angle_deg", "a finite number of degrees");
            const double deg =
                r.number(angle, rf + ".angle_deg", "a finite number of degrees", false);
            if (!(std::abs(deg) <= 1e6)) {  // (deg * pi overflowed to a rotation by inf)
              r.fail(rf + ".angle_deg", angle, "an angle within +-1e6 degrees");
            }
            q = Eigen::Quaterniond(
                Eigen::AngleAxisd(deg * std::numbers::pi / 180.0, axis.normalized()));
          }
          key.pose.rotations[*idx] = q;
        }
      }
      s.timeline.set_key(std::move(key));
    }
  }
  return s;
}

json metaball_session_to_json(const MetaballSession& s) {
  json j;
  j["format"] = kMetaballSessionFormat;
  j["version"] = kMetaballSessionVersion;
  j["iso_level"] = s.model.iso_level;
  j["kernel"] = s.model.kernel == mb::Kernel::kBounded ? "bounded" : "inverse-square";
  if (s.model.kernel == mb::Kernel::kBounded) {
    j["support_radius"] = s.model.support_radius;
  }
  j["unit_m"] = s.unit_m;
  j["resolution"] = s.resolution;
  j["metaballs"] = json::array();
  for (const auto& b : s.model.balls) {
    j["metaballs"].push_back({{"centre", vec_json(b.centre)}, {"influence", b.influence}});
  }
  j["metalines"] = json::array();
  for (const auto& l : s.model.lines) {
    j["metalines"].push_back(
        {{"a", vec_json(l.a)}, {"b", vec_json(l.b)}, {"influence", l.influence}});
  }
  if (!s.joints.empty()) {
    json joints = json::array();
    for (const auto& jt : s.joints) {
      json o;
      o["name"] = jt.name;
      o["parent"] = jt.parent ? json(s.joints[*jt.parent].name) : json(nullptr);
      if (jt.anchor.kind == mb::Anchor::Kind::kBallCentre) {
        o["metaball"] = jt.anchor.primitive;
      } else {
        o["metaline"] = jt.anchor.primitive;
        o["end"] = jt.anchor.kind == mb::Anchor::Kind::kLineA ? "a" : "b";
      }
      joints.push_back(o);
    }
    j["skeleton"] = {{"joints", joints}};
  }
  if (!s.timeline.empty()) {
    json keys = json::array();
    for (const auto& k : s.timeline.keys()) {
      json o;
      o["time_s"] = k.time_s;
      o["root_translation"] = vec_json(k.pose.root_translation);
      json rot = json::object();
      for (std::size_t q = 0; q < k.pose.rotations.size() && q < s.joints.size(); ++q) {
        const auto& r = k.pose.rotations[q];
        if (r.w() == 1.0 && r.vec().isZero(0.0)) {
          continue;
        }
        rot[s.joints[q].name] = {{"quaternion", json::array({r.w(), r.x(), r.y(), r.z()})}};
      }
      o["rotations"] = rot;
      keys.push_back(o);
    }
    j["animation"] = {{"keyframes", keys}};
  }
  return j;
}

MetaballSession load_metaball_session(const std::filesystem::path& path) {
  const json j =
      read_json_file(path.string(), std::string("a ") + kMetaballSessionFormat + " JSON file");
  return metaball_session_from_json(j, path.string());
}

void save_metaball_session(const MetaballSession& s, const std::filesystem::path& path) {
  write_file_atomically(path, metaball_session_to_json(s).dump(2) + "\n");
}

}  // namespace sb::app

#include "modeling/scraping/rake.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>

#include <nlohmann/json.hpp>

namespace sb::modeling::scraping {

namespace {

using V3 = Eigen::Vector3d;
using nlohmann::json;

// Deepest nesting of arrays and objects a file may have (these need 4).
constexpr int kMaxDepth = 64;

constexpr double kPi = 3.14159265358979323846;

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void require(bool ok, const std::string& field, double value, const std::string& expected) {
  if (!ok) {
    throw std::invalid_argument("rake " + field + " = " + num(value) + ": expected " + expected);
  }
}

// Reads one template file; every failure names the file, the field, what was found and what was
// expected.
class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw RakeFileError(file_ + ": " + field + ": " + what);
  }
  static std::string shown(const json& j) {
    std::string s = j.dump();
    return s.size() > 40 ? s.substr(0, 40) + "..." : s;
  }
  const json& member(const json& obj, const std::string& field, const std::string& key) const {
    const auto it = obj.find(key);
    if (it == obj.end()) {
      fail(field.empty() ? key : field + "." + key, "missing");
    }
    return *it;
  }
  double number(const json& j, const std::string& field, double lo, double hi,
                const std::string& expected) const {
    if (!j.is_number()) {
      fail(field, "found " + shown(j) + "; expected " + expected);
    }
    const double v = j.get<double>();
    if (!std::isfinite(v) || v < lo || v > hi) {
      fail(field, "found " + shown(j) + "; expected " + expected);
    }
    return v;
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

V3 unit_or_zero(const V3& v) {
  const double n = v.norm();
  return n > 1e-12 ? V3(v / n) : V3::Zero();
}

bool make_frame(const V3& origin, const V3& x_dir, const V3& up, Eigen::Isometry3d& out) {
  const V3 x = unit_or_zero(x_dir);
  if (x.isZero()) {
    return false;
  }
  const V3 y = unit_or_zero(up - up.dot(x) * x);
  if (y.isZero()) {
    return false;
  }
  Eigen::Matrix3d r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = x.cross(y);
  out.setIdentity();
  out.linear() = r;
  out.translation() = origin;
  return true;
}

}  // namespace

const char* to_string(ProfileKind kind) {
  switch (kind) {
    case ProfileKind::kStraight:
      return "straight";
    case ProfileKind::kArc:
      return "arc";
    case ProfileKind::kTemplate:
      return "polyline";
  }
  return "?";
}

RakeProfile RakeProfile::straight(double width_m) {
  require(width_m > 0.0 && std::isfinite(width_m), "profile.width_m", width_m,
          "a finite width > 0");
  RakeProfile p;
  p.kind_ = ProfileKind::kStraight;
  p.width_m_ = width_m;
  return p;
}

RakeProfile RakeProfile::arc(double width_m, double sagitta_m) {
  require(width_m > 0.0 && std::isfinite(width_m), "profile.width_m", width_m,
          "a finite width > 0");
  require(sagitta_m > 0.0 && sagitta_m <= 0.5 * width_m, "profile.sagitta_m", sagitta_m,
          "0 < sagitta <= width / 2");
  RakeProfile p;
  p.kind_ = ProfileKind::kArc;
  p.width_m_ = width_m;
  p.sagitta_m_ = sagitta_m;
  const double half = 0.5 * width_m;
  p.arc_radius_m_ = (half * half + sagitta_m * sagitta_m) / (2.0 * sagitta_m);
  p.max_reach_m_ = sagitta_m;
  return p;
}

RakeProfile RakeProfile::polyline(std::vector<Eigen::Vector2d> points) {
  if (points.size() < 2) {
    throw std::invalid_argument("rake profile.points: found " + std::to_string(points.size()) +
                                " points; expected at least 2");
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::string field = "profile.points[" + std::to_string(i) + "]";
    if (!points[i].allFinite()) {
      throw std::invalid_argument("rake " + field + ": expected finite numbers");
    }
    require(points[i].y() >= 0.0, field + ".reach_m", points[i].y(), "a reach >= 0");
    if (i > 0) {
      require(points[i].x() > points[i - 1].x(), field + ".u_m", points[i].x(),
              "u strictly greater than the previous point's " + num(points[i - 1].x()));
    }
  }
  RakeProfile p;
  p.kind_ = ProfileKind::kTemplate;
  p.width_m_ = points.back().x() - points.front().x();
  const double shift = points.front().x() + 0.5 * p.width_m_;
  for (auto& q : points) {
    q.x() -= shift;
    p.max_reach_m_ = std::max(p.max_reach_m_, q.y());
  }
  p.points_ = std::move(points);
  return p;
}

double RakeProfile::reach_m(double u_m) const noexcept {
  const double half = 0.5 * width_m_;
  const double u = std::clamp(u_m, -half, half);
  switch (kind_) {
    case ProfileKind::kStraight:
      return 0.0;
    case ProfileKind::kArc: {
      const double r = arc_radius_m_;
      return sagitta_m_ - (r - std::sqrt(std::max(0.0, r * r - u * u)));
    }
    case ProfileKind::kTemplate: {
      const auto it = std::upper_bound(points_.begin(), points_.end(), u,
                                       [](double x, const Eigen::Vector2d& q) { return x < q.x(); });
      if (it == points_.begin()) {
        return points_.front().y();
      }
      if (it == points_.end()) {
        return points_.back().y();
      }
      const Eigen::Vector2d& b = *it;
      const Eigen::Vector2d& a = *(it - 1);
      const double t = (u - a.x()) / (b.x() - a.x());
      return a.y() + t * (b.y() - a.y());
    }
  }
  return 0.0;
}

void validate(const Rake& rake) {
  require(rake.height_m > 0.0 && std::isfinite(rake.height_m), "height_m", rake.height_m,
          "a finite height > 0");
  require(rake.height_m > rake.profile.max_reach_m(), "height_m", rake.height_m,
          "more than the profile's largest reach " + num(rake.profile.max_reach_m()));
  require(rake.rake_angle_rad >= 0.0 && rake.rake_angle_rad < 0.5 * kPi, "rake_angle_rad",
          rake.rake_angle_rad, "an angle in [0, pi/2)");
  require(rake.clearance_angle_rad >= 0.0, "clearance_angle_rad", rake.clearance_angle_rad,
          "an angle >= 0");
  require(rake.rake_angle_rad + rake.clearance_angle_rad < 0.5 * kPi, "clearance_angle_rad",
          rake.clearance_angle_rad, "rake + clearance < pi/2 (a wedge is left)");
  require(std::isfinite(rake.grip_half_span_m), "grip_half_span_m", rake.grip_half_span_m,
          "a finite length (<= 0: the blade's ends)");
}

Rake load_rake(const std::string& path) {
  const Reader r(path);
  std::ifstream in(path);
  if (!in || std::filesystem::is_directory(path)) {
    r.fail("file", "cannot be opened; expected a readable rake template (JSON)");
  }
  json doc;
  // Nesting is limited so that copying a value or showing it in a message (both recursive in
  // nlohmann::json) stays shallow.
  const auto shallow = [&r](int depth, json::parse_event_t, json&) {
    if (depth > kMaxDepth) {
      r.fail("file", "arrays and objects nested deeper than " + std::to_string(kMaxDepth) +
                         " levels; expected a rake template");
    }
    return true;
  };
  try {
    doc = json::parse(in, shallow);
  } catch (const json::exception& e) {
    r.fail("file", std::string("not valid JSON (") + e.what() + "); expected a JSON object");
  }
  if (!doc.is_object()) {
    r.fail("file", "found " + Reader::shown(doc) + "; expected a JSON object");
  }
  const json& format = r.member(doc, "", "format");
  if (format != "sculptbench.rake") {
    r.fail("format", "found " + Reader::shown(format) + "; expected \"sculptbench.rake\"");
  }
  const json& version = r.member(doc, "", "version");
  if (!version.is_number_integer() || version.get<long>() != 1) {
    r.fail("version", "found " + Reader::shown(version) + "; expected 1");
  }
  const json& prof = r.member(doc, "", "profile");
  if (!prof.is_object()) {
    r.fail("profile", "found " + Reader::shown(prof) + "; expected an object");
  }
  const json& kind = r.member(prof, "profile", "kind");
  const double kBig = 10.0;  // metres: no rake is wider than this
  Rake rake;
  try {
    if (kind == "straight") {
      rake.profile = RakeProfile::straight(r.number(r.member(prof, "profile", "width_m"),
                                                    "profile.width_m", 1e-6, kBig,
                                                    "a width in metres, > 0"));
    } else if (kind == "arc") {
      const double w = r.number(r.member(prof, "profile", "width_m"), "profile.width_m", 1e-6,
                                kBig, "a width in metres, > 0");
      const double s = r.number(r.member(prof, "profile", "sagitta_m"), "profile.sagitta_m",
                                1e-9, 0.5 * w, "a sagitta in (0, width/2] = (0, " +
                                                   num(0.5 * w) + "] m");
      rake.profile = RakeProfile::arc(w, s);
    } else if (kind == "polyline") {
      const json& pts = r.member(prof, "profile", "points");
      if (!pts.is_array() || pts.size() < 2) {
        r.fail("profile.points",
               "found " + Reader::shown(pts) + "; expected an array of at least 2 [u_m, reach_m]");
      }
      std::vector<Eigen::Vector2d> points;
      for (std::size_t i = 0; i < pts.size(); ++i) {
        const std::string field = "profile.points[" + std::to_string(i) + "]";
        const json& q = pts[i];
        if (!q.is_array() || q.size() != 2) {
          r.fail(field, "found " + Reader::shown(q) + "; expected [u_m, reach_m]");
        }
        const double u = r.number(q[0], field + "[0]", -kBig, kBig, "u in metres");
        const double reach =
            r.number(q[1], field + "[1]", 0.0, kBig, "a reach in metres, >= 0");
        if (!points.empty() && u <= points.back().x()) {
          r.fail(field + "[0]", "found " + Reader::shown(q[0]) +
                                    "; expected u greater than the previous point's " +
                                    num(points.back().x()));
        }
        points.emplace_back(u, reach);
      }
      rake.profile = RakeProfile::polyline(std::move(points));
    } else {
      r.fail("profile.kind",
             "found " + Reader::shown(kind) + "; expected \"straight\", \"arc\" or \"polyline\"");
    }
    if (doc.contains("height_m")) {
      rake.height_m = r.number(doc["height_m"], "height_m", 1e-6, kBig, "a height in metres, > 0");
    }
    if (doc.contains("rake_angle_rad")) {
      rake.rake_angle_rad = r.number(doc["rake_angle_rad"], "rake_angle_rad", 0.0,
                                     0.5 * kPi - 1e-9, "an angle in [0, pi/2) rad");
    }
    if (doc.contains("clearance_angle_rad")) {
      rake.clearance_angle_rad =
          r.number(doc["clearance_angle_rad"], "clearance_angle_rad", 0.0, 0.5 * kPi - 1e-9,
                   "an angle in [0, pi/2) rad");
    }
    validate(rake);
  } catch (const RakeFileError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    throw RakeFileError(path + ": " + e.what());
  }
  return rake;
}

bool blade_pose_from_wrists(const Eigen::Isometry3d& T_world_left_wrist,
                            const Eigen::Isometry3d& T_world_right_wrist, const WristGrip& grip,
                            Eigen::Isometry3d& T_world_blade) noexcept {
  const V3 left = T_world_left_wrist * grip.grip_in_wrist_m;
  const V3 right = T_world_right_wrist * grip.grip_in_wrist_m;
  const V3 up = T_world_left_wrist.linear() * grip.up_in_wrist +
                T_world_right_wrist.linear() * grip.up_in_wrist;
  Eigen::Isometry3d out;
  if (!make_frame(0.5 * (left + right), right - left, up, out)) {
    return false;
  }
  T_world_blade = out;
  return true;
}

bool blade_pose_from_joints(const V3& p_left_joint_m, const V3& p_right_joint_m,
                            const V3& cutting_dir, const V3& up, double rake_angle_rad,
                            const Eigen::Isometry3d& previous,
                            Eigen::Isometry3d& T_world_blade) noexcept {
  const V3 x = unit_or_zero(p_right_joint_m - p_left_joint_m);
  if (x.isZero()) {
    return false;
  }
  const V3 origin = 0.5 * (p_left_joint_m + p_right_joint_m);
  const V3 n = unit_or_zero(up - up.dot(x) * x);
  if (n.isZero()) {
    return false;
  }
  V3 c = cutting_dir - cutting_dir.dot(x) * x;
  c -= c.dot(n) * n;
  c = unit_or_zero(c);
  Eigen::Isometry3d out;
  if (c.isZero() || cutting_dir.norm() < 1e-9) {
    // Not cutting across the edge: keep the previous roll about the (new) edge.
    if (!make_frame(origin, x, previous.linear().col(1), out)) {
      return false;
    }
  } else {
    const V3 y = std::cos(rake_angle_rad) * n - std::sin(rake_angle_rad) * c;
    if (!make_frame(origin, x, y, out)) {
      return false;
    }
  }
  T_world_blade = out;
  return true;
}

double effective_rake_angle(const Eigen::Isometry3d& T_world_blade,
                            const V3& velocity_m_per_s) noexcept {
  const V3 x = T_world_blade.linear().col(0);
  const V3 y = T_world_blade.linear().col(1);
  const V3 c = unit_or_zero(velocity_m_per_s - velocity_m_per_s.dot(x) * x);
  if (c.isZero()) {
    return 0.0;
  }
  const V3 m = unit_or_zero(y - y.dot(c) * c);
  if (m.isZero()) {
    return 0.5 * kPi;
  }
  return std::atan2(-y.dot(c), y.dot(m));
}

Eigen::Isometry3d interpolate_pose(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                                   double s) noexcept {
  const Eigen::Quaterniond qa(a.linear());
  const Eigen::Quaterniond qb(b.linear());
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = qa.slerp(s, qb).normalized().toRotationMatrix();
  out.translation() = (1.0 - s) * a.translation() + s * b.translation();
  return out;
}

}  // namespace sb::modeling::scraping

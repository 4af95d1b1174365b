#include "calibration/registration.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "calibration/rigid_fit.h"

namespace sb::calibration {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double angle = w.norm();
  if (angle < 1e-12) {
    return Eigen::Matrix3d::Identity() + skew(w);
  }
  return Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
}

Eigen::Vector3d world_point(const TrackerRegistration& t, const Eigen::Isometry3d& T_base_tracker) {
  return t.T_world_base * (T_base_tracker * t.p_tracker);
}

double max_rotation_spread_deg(const std::vector<Eigen::Isometry3d>& poses) {
  double worst = 0.0;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    for (std::size_t j = i + 1; j < poses.size(); ++j) {
      const Eigen::AngleAxisd d(poses[i].linear().transpose() * poses[j].linear());
      worst = std::max(worst, std::abs(d.angle()) * kRadToDeg);
    }
  }
  return worst;
}

std::optional<RegistrationError> check_touches(const std::vector<TouchSample>& touches,
                                               const RegistrationOptions& o,
                                               const std::string& who) {
  if (static_cast<int>(touches.size()) < o.min_touches) {
    return RegistrationError{who + ": " + std::to_string(touches.size()) + " touch samples; take at least " +
                             std::to_string(o.min_touches) + " (for example each screen corner once, twice with a turned wrist)"};
  }
  std::vector<Eigen::Isometry3d> poses;
  for (std::size_t i = 0; i < touches.size(); ++i) {
    const auto& t = touches[i];
    if (!t.T_base_tracker.matrix().allFinite() || !t.p_world.allFinite()) {
      return RegistrationError{who + ": sample " + std::to_string(i) +
                               " holds a non-finite value; the tracker dropped out, take it again"};
    }
    poses.push_back(t.T_base_tracker);
  }
  const double spread = max_rotation_spread_deg(poses);
  if (spread < o.min_rotation_spread_deg) {
    return RegistrationError{who + ": the tracker turned only " + std::to_string(spread) +
                             " degrees across the samples; turn the wrist (or head) by at least " +
                             std::to_string(o.min_rotation_spread_deg) +
                             " degrees between touches so the touching point can be located"};
  }
  return std::nullopt;
}

// Closed-form start for one tracker: alternate a rigid fit (offset fixed) with the offset's
// linear least squares (transform fixed).
std::optional<RegistrationError> initialise(const std::vector<TouchSample>& touches,
                                            const RegistrationOptions& o, const std::string& who,
                                            TrackerRegistration& out) {
  out.p_tracker.setZero();
  std::vector<Eigen::Vector3d> src(touches.size()), dst(touches.size());
  for (std::size_t i = 0; i < touches.size(); ++i) {
    dst[i] = touches[i].p_world;
  }
  for (int round = 0; round < 30; ++round) {
    for (std::size_t i = 0; i < touches.size(); ++i) {
      src[i] = touches[i].T_base_tracker * out.p_tracker;
    }
    RigidFit fit;
    if (auto err = fit_rigid(src, dst, fit, o.min_spread_ratio)) {
      return RegistrationError{who + ": " + err->reason};
    }
    out.T_world_base = fit.T_target_source;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    const Eigen::Matrix3d r = out.T_world_base.linear();
    const Eigen::Vector3d t = out.T_world_base.translation();
    for (const auto& s : touches) {
      const Eigen::Matrix3d ri = s.T_base_tracker.linear();
      sum += (r * ri).transpose() * (s.p_world - t - r * s.T_base_tracker.translation());
    }
    out.p_tracker = sum / static_cast<double>(touches.size());
  }
  return std::nullopt;
}

// Levenberg-Marquardt over any number of trackers. Parameters per tracker: rotation increment
// (3), translation (3), offset (3).
struct Join {
  int a, b;
  const Eigen::Isometry3d* pose_a;
  const Eigen::Isometry3d* pose_b;
};

struct Problem {
  std::vector<TrackerRegistration>* trackers;
  // Touch: tracker index, sample.
  std::vector<std::pair<int, const TouchSample*>> touches;
  // Join: the touching points of two trackers coincide.
  std::vector<Join> joins;
};

void accumulate_point(const TrackerRegistration& tr, const Eigen::Isometry3d& pose, int k,
                      double sign, Eigen::Matrix<double, 3, Eigen::Dynamic>& j) {
  const Eigen::Vector3d a = tr.T_world_base.linear() * (pose * tr.p_tracker);
  j.block<3, 3>(0, 9 * k) += sign * -skew(a);
  j.block<3, 3>(0, 9 * k + 3) += sign * Eigen::Matrix3d::Identity();
  j.block<3, 3>(0, 9 * k + 6) += sign * tr.T_world_base.linear() * pose.linear();
}

double cost(const Problem& p) {
  double c = 0.0;
  const auto& t = *p.trackers;
  for (const auto& [k, s] : p.touches) {
    c += (world_point(t[static_cast<std::size_t>(k)], s->T_base_tracker) - s->p_world).squaredNorm();
  }
  for (const auto& j : p.joins) {
    c += (world_point(t[static_cast<std::size_t>(j.a)], *j.pose_a) -
          world_point(t[static_cast<std::size_t>(j.b)], *j.pose_b)).squaredNorm();
  }
  return c;
}

int solve(Problem& p, int max_iterations, double& min_eigen_ratio) {
  auto& t = *p.trackers;
  const int n = 9 * static_cast<int>(t.size());
  double lambda = 1e-6;
  double current = cost(p);
  int it = 0;
  Eigen::MatrixXd jtj(n, n);
  Eigen::VectorXd jtr(n);
  for (; it < max_iterations; ++it) {
    jtj.setZero();
    jtr.setZero();
    Eigen::Matrix<double, 3, Eigen::Dynamic> j(3, n);
    for (const auto& [k, s] : p.touches) {
      j.setZero();
      accumulate_point(t[static_cast<std::size_t>(k)], s->T_base_tracker, k, 1.0, j);
      const Eigen::Vector3d r = world_point(t[static_cast<std::size_t>(k)], s->T_base_tracker) - s->p_world;
      jtj += j.transpose() * j;
      jtr += j.transpose() * r;
    }
    for (const auto& jn : p.joins) {
      const auto& ta = t[static_cast<std::size_t>(jn.a)];
      const auto& tb = t[static_cast<std::size_t>(jn.b)];
      j.setZero();
      accumulate_point(ta, *jn.pose_a, jn.a, 1.0, j);
      accumulate_point(tb, *jn.pose_b, jn.b, -1.0, j);
      const Eigen::Vector3d r = world_point(ta, *jn.pose_a) - world_point(tb, *jn.pose_b);
      jtj += j.transpose() * j;
      jtr += j.transpose() * r;
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(jtj);
    const double emax = eig.eigenvalues().maxCoeff();
    min_eigen_ratio = emax > 0 ? eig.eigenvalues().minCoeff() / emax : 0.0;

    bool improved = false;
    for (int attempt = 0; attempt < 10 && !improved; ++attempt) {
      Eigen::MatrixXd a = jtj;
      a.diagonal() += lambda * (jtj.diagonal().array() + 1e-12).matrix();
      const Eigen::VectorXd dx = a.ldlt().solve(-jtr);
      std::vector<TrackerRegistration> saved = t;
      for (std::size_t k = 0; k < t.size(); ++k) {
        const auto b = static_cast<Eigen::Index>(9 * k);
        Eigen::Matrix3d r = exp_so3(dx.segment<3>(b)) * t[k].T_world_base.linear();
        // Re-orthonormalise to stay on the rotation group.
        const Eigen::Quaterniond q(r);
        t[k].T_world_base.linear() = q.normalized().toRotationMatrix();
        t[k].T_world_base.translation() += dx.segment<3>(b + 3);
        t[k].p_tracker += dx.segment<3>(b + 6);
      }
      const double next = cost(p);
      if (next < current) {
        improved = true;
        const double gain = current - next;
        current = next;
        lambda = std::max(lambda / 10.0, 1e-12);
        if (gain < 1e-18 || dx.norm() < 1e-12) {
          return it + 1;
        }
      } else {
        t = saved;
        lambda *= 10.0;
      }
    }
    if (!improved) {
      break;
    }
  }
  return it;
}

void residuals(const TrackerRegistration& t, const std::vector<TouchSample>& touches,
               std::vector<double>& out) {
  out.clear();
  for (const auto& s : touches) {
    out.push_back((world_point(t, s.T_base_tracker) - s.p_world).norm());
  }
}

void summarise(const std::vector<const std::vector<double>*>& all, double& rms, double& max) {
  double sum = 0.0;
  std::size_t n = 0;
  max = 0.0;
  for (const auto* v : all) {
    for (const double e : *v) {
      sum += e * e;
      max = std::max(max, e);
      ++n;
    }
  }
  rms = n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

std::optional<RegistrationError> check_conditioning(double min_eigen_ratio, const std::string& who) {
  if (min_eigen_ratio < 1e-12) {
    return RegistrationError{who + ": the samples do not determine every unknown (ill-conditioned, ratio " +
                             std::to_string(min_eigen_ratio) +
                             "); touch points farther apart and turn the wrist between touches"};
  }
  return std::nullopt;
}

}  // namespace

std::optional<RegistrationError> register_tracker(const std::vector<TouchSample>& touches,
                                                  SingleRegistrationResult& out,
                                                  const RegistrationOptions& options) {
  if (auto err = check_touches(touches, options, "tracker")) {
    return err;
  }
  std::vector<TrackerRegistration> trackers(1);
  if (auto err = initialise(touches, options, "tracker", trackers[0])) {
    return err;
  }
  Problem p{&trackers, {}, {}};
  for (const auto& s : touches) {
    p.touches.emplace_back(0, &s);
  }
  double ratio = 0.0;
  out.iterations = solve(p, options.max_iterations, ratio);
  if (auto err = check_conditioning(ratio, "tracker")) {
    return err;
  }
  out.tracker = trackers[0];
  residuals(out.tracker, touches, out.residuals_m);
  summarise({&out.residuals_m}, out.rms_m, out.max_m);
  return std::nullopt;
}

std::optional<RegistrationError> register_two_hands(const std::vector<TouchSample>& left,
                                                    const std::vector<TouchSample>& right,
                                                    const std::vector<JoinSample>& joins,
                                                    RegistrationResult& out,
                                                    const RegistrationOptions& options) {
  if (auto err = check_touches(left, options, "left hand")) {
    return err;
  }
  if (auto err = check_touches(right, options, "right hand")) {
    return err;
  }
  for (std::size_t i = 0; i < joins.size(); ++i) {
    if (!joins[i].T_left_base_tracker.matrix().allFinite() ||
        !joins[i].T_right_base_tracker.matrix().allFinite()) {
      return RegistrationError{"joined hands: sample " + std::to_string(i) +
                               " holds a non-finite value; the tracker dropped out, take it again"};
    }
  }
  std::vector<TrackerRegistration> trackers(2);
  if (auto err = initialise(left, options, "left hand", trackers[0])) {
    return err;
  }
  if (auto err = initialise(right, options, "right hand", trackers[1])) {
    return err;
  }
  Problem p{&trackers, {}, {}};
  for (const auto& s : left) {
    p.touches.emplace_back(0, &s);
  }
  for (const auto& s : right) {
    p.touches.emplace_back(1, &s);
  }
  for (const auto& s : joins) {
    p.joins.push_back({0, 1, &s.T_left_base_tracker, &s.T_right_base_tracker});
  }
  double ratio = 0.0;
  out.iterations = solve(p, options.max_iterations, ratio);
  if (auto err = check_conditioning(ratio, "both hands")) {
    return err;
  }
  out.left = trackers[0];
  out.right = trackers[1];
  residuals(out.left, left, out.touch_residuals_left_m);
  residuals(out.right, right, out.touch_residuals_right_m);
  out.join_residuals_m.clear();
  for (const auto& s : joins) {
    out.join_residuals_m.push_back(
        (world_point(out.left, s.T_left_base_tracker) - world_point(out.right, s.T_right_base_tracker)).norm());
  }
  summarise({&out.touch_residuals_left_m, &out.touch_residuals_right_m, &out.join_residuals_m},
            out.rms_m, out.max_m);
  return std::nullopt;
}

std::optional<RegistrationError> register_workstation(const std::vector<TouchSample>& left,
                                                      const std::vector<TouchSample>& right,
                                                      const std::vector<JoinSample>& joins,
                                                      const std::vector<HeadTouchSample>& head,
                                                      WorkstationRegistrationResult& out,
                                                      const RegistrationOptions& options) {
  // Start from the hands alone, then the head from the hands' estimate.
  if (auto err = register_two_hands(left, right, joins, out.hands, options)) {
    return err;
  }
  std::vector<TouchSample> head_touches;
  std::vector<Eigen::Isometry3d> head_poses;
  for (std::size_t i = 0; i < head.size(); ++i) {
    const auto& s = head[i];
    if (!s.T_head_base_tracker.matrix().allFinite() || !s.T_hand_base_tracker.matrix().allFinite() ||
        (s.hand != 0 && s.hand != 1)) {
      return RegistrationError{"head: sample " + std::to_string(i) +
                               " holds a non-finite value or no hand; take it again"};
    }
    const TrackerRegistration& hand = s.hand == 0 ? out.hands.left : out.hands.right;
    head_touches.push_back({s.T_head_base_tracker, world_point(hand, s.T_hand_base_tracker)});
  }
  if (auto err = check_touches(head_touches, options, "head")) {
    return err;
  }
  std::vector<TrackerRegistration> trackers = {out.hands.left, out.hands.right, {}};
  if (auto err = initialise(head_touches, options, "head", trackers[2])) {
    return err;
  }
  Problem p{&trackers, {}, {}};
  for (const auto& s : left) p.touches.emplace_back(0, &s);
  for (const auto& s : right) p.touches.emplace_back(1, &s);
  for (const auto& s : joins) p.joins.push_back({0, 1, &s.T_left_base_tracker, &s.T_right_base_tracker});
  for (const auto& s : head) p.joins.push_back({2, s.hand, &s.T_head_base_tracker, &s.T_hand_base_tracker});
  double ratio = 0.0;
  out.hands.iterations += solve(p, options.max_iterations, ratio);
  if (auto err = check_conditioning(ratio, "workstation")) {
    return err;
  }
  out.hands.left = trackers[0];
  out.hands.right = trackers[1];
  out.head = trackers[2];
  residuals(out.hands.left, left, out.hands.touch_residuals_left_m);
  residuals(out.hands.right, right, out.hands.touch_residuals_right_m);
  out.hands.join_residuals_m.clear();
  for (const auto& s : joins) {
    out.hands.join_residuals_m.push_back(
        (world_point(out.hands.left, s.T_left_base_tracker) - world_point(out.hands.right, s.T_right_base_tracker)).norm());
  }
  out.head_residuals_m.clear();
  for (const auto& s : head) {
    out.head_residuals_m.push_back((world_point(out.head, s.T_head_base_tracker) -
                                    world_point(trackers[static_cast<std::size_t>(s.hand)], s.T_hand_base_tracker)).norm());
  }
  summarise({&out.hands.touch_residuals_left_m, &out.hands.touch_residuals_right_m,
             &out.hands.join_residuals_m, &out.head_residuals_m},
            out.hands.rms_m, out.hands.max_m);
  return std::nullopt;
}

std::optional<RegistrationError> register_screen(const std::vector<Eigen::Vector3d>& c,
                                                 ScreenRectangle& out,
                                                 const ScreenOptions& options) {
  if (c.size() != 4) {
    return RegistrationError{"screen: " + std::to_string(c.size()) +
                             " corners; touch exactly 4: lower-left, lower-right, upper-right, upper-left"};
  }
  for (const auto& p : c) {
    if (!p.allFinite()) {
      return RegistrationError{"screen: a corner holds a non-finite value; touch it again"};
    }
  }
  const Eigen::Vector3d centre = (c[0] + c[1] + c[2] + c[3]) / 4.0;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : c) {
    cov += (p - centre) * (p - centre).transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Eigen::Vector3d normal = eig.eigenvectors().col(0);
  // Axes from the touched sides: x along the bottom and top edges, y up the left and right.
  Eigen::Vector3d x = (c[1] - c[0]) + (c[2] - c[3]);
  x -= normal * normal.dot(x);
  if (x.norm() < 1e-9) {
    return RegistrationError{"screen: the corners do not span a rectangle; touch them in order lower-left, lower-right, upper-right, upper-left"};
  }
  x.normalize();
  Eigen::Vector3d y = normal.cross(x);
  if (y.dot((c[3] - c[0]) + (c[2] - c[1])) < 0) {
    normal = -normal;
    y = -y;
  }
  out.planarity_error_m = 0.0;
  for (const auto& p : c) {
    out.planarity_error_m = std::max(out.planarity_error_m, std::abs(normal.dot(p - centre)));
  }
  out.corner_angle_error_deg = 0.0;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d a = c[static_cast<std::size_t>((i + 1) % 4)] - c[static_cast<std::size_t>(i)];
    const Eigen::Vector3d b = c[static_cast<std::size_t>((i + 3) % 4)] - c[static_cast<std::size_t>(i)];
    const double angle = std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * kRadToDeg;
    out.corner_angle_error_deg = std::max(out.corner_angle_error_deg, std::abs(angle - 90.0));
  }
  // Least-squares rectangle in the plane: half-extents are the mean projections.
  double hw = 0.0, hh = 0.0;
  const double sx[4] = {-1, 1, 1, -1};
  const double sy[4] = {-1, -1, 1, 1};
  for (int i = 0; i < 4; ++i) {
    hw += sx[i] * x.dot(c[static_cast<std::size_t>(i)] - centre) / 4.0;
    hh += sy[i] * y.dot(c[static_cast<std::size_t>(i)] - centre) / 4.0;
  }
  out.width_m = 2.0 * hw;
  out.height_m = 2.0 * hh;
  out.lower_left = centre - hw * x - hh * y;
  out.lower_right = centre + hw * x - hh * y;
  out.upper_right = centre + hw * x + hh * y;
  out.upper_left = centre - hw * x + hh * y;
  const Eigen::Vector3d fitted[4] = {out.lower_left, out.lower_right, out.upper_right, out.upper_left};
  out.fit_error_m = 0.0;
  for (int i = 0; i < 4; ++i) {
    out.fit_error_m = std::max(out.fit_error_m, (fitted[i] - c[static_cast<std::size_t>(i)]).norm());
  }
  if (out.width_m < options.min_side_m || out.height_m < options.min_side_m) {
    return RegistrationError{"screen: the rectangle is " + std::to_string(out.width_m) + " m x " +
                             std::to_string(out.height_m) +
                             " m; touch the corners in order lower-left, lower-right, upper-right, upper-left"};
  }
  if (out.planarity_error_m > options.max_planarity_error_m) {
    return RegistrationError{"screen: a corner lies " + std::to_string(out.planarity_error_m * 1000.0) +
                             " mm off the plane of the others (at most " +
                             std::to_string(options.max_planarity_error_m * 1000.0) +
                             " mm); touch each corner exactly on the glass"};
  }
  if (out.corner_angle_error_deg > options.max_angle_error_deg) {
    return RegistrationError{"screen: a corner angle is off a right angle by " +
                             std::to_string(out.corner_angle_error_deg) + " degrees (at most " +
                             std::to_string(options.max_angle_error_deg) +
                             "); touch the corners precisely, in order"};
  }
  return std::nullopt;
}

}  // namespace sb::calibration

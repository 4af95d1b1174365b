#include "haptics/posture.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace sb::haptics {
namespace {

constexpr int kFlexJoints[kFingers][3] = {{kThumbMcp, kThumbIp, kThumbIp},
                                          {kIndexMcp, kIndexPip, kIndexDip},
                                          {kMiddleMcp, kMiddlePip, kMiddleDip},
                                          {kRingMcp, kRingPip, kRingDip},
                                          {kLittleMcp, kLittlePip, kLittleDip}};

}  // namespace

const char* posture_name(Posture p) noexcept {
  switch (p) {
    case Posture::kFist: return "fist";
    case Posture::kPointing: return "point";
    case Posture::kTwoFingers: return "two";
    case Posture::kOpen: return "open";
    case Posture::kUnknown: break;
  }
  return "unknown";
}

PostureCalibration nominal_posture_calibration() noexcept {
  PostureCalibration c;
  for (int f = 0; f < kFingers; ++f) {
    for (int j : kFlexJoints[f]) {
      c.open_rad[j] = 0.05;
    }
  }
  c.closed_rad = c.open_rad;
  c.closed_rad[kThumbMcp] = 0.7;
  c.closed_rad[kThumbIp] = 0.9;
  for (int f = 1; f < kFingers; ++f) {
    c.closed_rad[kFlexJoints[f][0]] = 1.4;
    c.closed_rad[kFlexJoints[f][1]] = 1.6;
    c.closed_rad[kFlexJoints[f][2]] = 1.1;
  }
  return c;
}

PostureCalibration calibrate_posture(const std::vector<GloveAngles>& open_samples,
                                     const std::vector<GloveAngles>& closed_samples) {
  if (open_samples.empty() || closed_samples.empty()) {
    throw std::invalid_argument("posture calibration: needs open and closed samples, got " +
                                std::to_string(open_samples.size()) + " and " +
                                std::to_string(closed_samples.size()));
  }
  auto mean = [](const std::vector<GloveAngles>& v, const char* which) {
    GloveAngles m{};
    for (const auto& a : v) {
      for (int j = 0; j < kGloveAngles; ++j) {
        if (!std::isfinite(a[j])) {
          throw std::invalid_argument(std::string("posture calibration: ") + which +
                                      " sample has a non-finite " + glove_joint_name(j));
        }
        m[j] += a[j] / static_cast<double>(v.size());
      }
    }
    return m;
  };
  PostureCalibration c{mean(open_samples, "open"), mean(closed_samples, "closed")};
  for (int f = 1; f < kFingers; ++f) {
    int spanning = 0;
    for (int j : kFlexJoints[f]) {
      spanning += c.closed_rad[j] - c.open_rad[j] >= kMinCalibrationSpanRad ? 1 : 0;
    }
    if (spanning < 2) {
      throw std::invalid_argument(std::string("posture calibration: ") +
                                  glove_joint_name(kFlexJoints[f][0]) +
                                  " finger barely moves between open and closed (expected a span "
                                  "of at least 0.2 rad on two joints)");
    }
  }
  return c;
}

PostureRecognizer::PostureRecognizer(const PostureCalibration& calibration,
                                     const PostureParameters& params)
    : cal_(calibration), params_(params) {
  if (!(params_.extended_below <= params_.curled_above) || params_.dwell_samples < 1) {
    throw std::invalid_argument(
        "posture parameters: extended_below must not exceed curled_above, dwell_samples >= 1");
  }
  reset();
}

void PostureRecognizer::reset() noexcept {
  extended_.fill(-1);
  candidate_ = Posture::kUnknown;
  candidate_count_ = 0;
  current_ = PostureResult{};
}

std::array<double, kFingers> PostureRecognizer::curls(const GloveAngles& a) const noexcept {
  std::array<double, kFingers> c{};
  for (int f = 0; f < kFingers; ++f) {
    double sum = 0.0;
    int n = 0;
    for (int j : kFlexJoints[f]) {
      const double span = cal_.closed_rad[j] - cal_.open_rad[j];
      if (span >= kMinCalibrationSpanRad) {
        sum += (a[j] - cal_.open_rad[j]) / span;
        ++n;
      }
    }
    c[f] = n > 0 ? std::clamp(sum / n, -0.5, 1.5) : 0.5;
  }
  return c;
}

PostureResult PostureRecognizer::update(const GloveAngles& a) noexcept {
  for (double v : a) {
    if (!std::isfinite(v)) {
      return PostureResult{};
    }
  }
  const auto c = curls(a);
  const double mid = 0.5 * (params_.extended_below + params_.curled_above);
  double confidence = 1.0;
  for (int f = 1; f < kFingers; ++f) {
    int& e = extended_[f];
    if (e < 0) {
      e = c[f] < mid ? 1 : 0;
    } else if (e == 1 && c[f] > params_.curled_above) {
      e = 0;
    } else if (e == 0 && c[f] < params_.extended_below) {
      e = 1;
    }
    // How clearly the curl agrees with the finger's state: 1 at the far reference, 0 at the
    // middle of the band or on the wrong side of it.
    const double margin = e == 1 ? (mid - c[f]) / mid : (c[f] - mid) / (1.0 - mid);
    confidence = std::min(confidence, std::clamp(margin, 0.0, 1.0));
  }
  const bool i = extended_[1] == 1;
  const bool m = extended_[2] == 1;
  const bool r = extended_[3] == 1;
  const bool l = extended_[4] == 1;
  Posture p = Posture::kUnknown;
  if (!i && !m && !r && !l) {
    p = Posture::kFist;
  } else if (i && !m && !r && !l) {
    p = Posture::kPointing;
  } else if (i && m && !r && !l) {
    p = Posture::kTwoFingers;
  } else if (i && m && r && l) {
    p = Posture::kOpen;
  }
  if (confidence < params_.min_confidence && p != current_.posture) {
    p = Posture::kUnknown;
  }
  if (p == candidate_) {
    ++candidate_count_;
  } else {
    candidate_ = p;
    candidate_count_ = 1;
  }
  if (candidate_count_ >= params_.dwell_samples) {
    current_.posture = candidate_;
  }
  current_.confidence = current_.posture == p ? confidence : 0.0;
  current_.curl = c;
  return current_;
}

}  // namespace sb::haptics

// Posture recognition from the 22 glove angles: closed fist, index pointing, index and middle
// out, open hand, or unknown, with a confidence.
//
// Each finger's curl is its flexion joints' position between the user's own open and closed
// references (per-user calibration, from a few samples of each), 0 open, 1 closed. A finger
// changes between extended and curled only past hysteresis thresholds, and a new posture is
// reported only after it has held for a few samples, so noise near a boundary does not
// flicker. The thumb is not used to classify (it varies too much between people).
//
// Threading: a recognizer belongs to one thread; update() never allocates, so the haptic loop
// or the simulation may call it.
#pragma once

#include <array>
#include <vector>

#include "haptics/devices/glove.h"

namespace sb::haptics {

enum class Posture : std::uint8_t { kUnknown, kFist, kPointing, kTwoFingers, kOpen };
const char* posture_name(Posture p) noexcept;  // "unknown", "fist", "point", "two", "open"

// Named defaults, each tested in tests/haptics/test_posture.cpp.
inline constexpr double kExtendedBelowCurl = 0.35;  // a curled finger extends below this
inline constexpr double kCurledAboveCurl = 0.65;    // an extended finger curls above this
inline constexpr int kPostureDwellSamples = 3;
inline constexpr double kMinPostureConfidence = 0.2;
// Joints whose open-closed span is smaller than this are ignored (they carry no curl).
inline constexpr double kMinCalibrationSpanRad = 0.2;

struct PostureCalibration {
  GloveAngles open_rad{};
  GloveAngles closed_rad{};
};

// A nominal calibration (flat hand, full fist of an average hand).
PostureCalibration nominal_posture_calibration() noexcept;
// Means of the samples. Throws std::invalid_argument when either set is empty, a value is not
// finite, or fewer than two flexion joints of any finger span kMinCalibrationSpanRad.
PostureCalibration calibrate_posture(const std::vector<GloveAngles>& open_samples,
                                     const std::vector<GloveAngles>& closed_samples);

struct PostureParameters {
  double extended_below = kExtendedBelowCurl;
  double curled_above = kCurledAboveCurl;
  int dwell_samples = kPostureDwellSamples;
  double min_confidence = kMinPostureConfidence;
};

struct PostureResult {
  Posture posture = Posture::kUnknown;
  double confidence = 0.0;             // in [0, 1]
  std::array<double, kFingers> curl{};  // thumb .. little
};

class PostureRecognizer {
 public:
  // Throws std::invalid_argument when extended_below > curled_above or dwell < 1.
  explicit PostureRecognizer(const PostureCalibration& calibration = nominal_posture_calibration(),
                             const PostureParameters& params = {});

  // One glove sample; non-finite angles give kUnknown with confidence 0 and change nothing.
  PostureResult update(const GloveAngles& angles_rad) noexcept;
  void reset() noexcept;
  const PostureResult& current() const noexcept { return current_; }
  // Curl of each finger for these angles, without state.
  std::array<double, kFingers> curls(const GloveAngles& angles_rad) const noexcept;

 private:
  PostureCalibration cal_;
  PostureParameters params_;
  std::array<int, kFingers> extended_{};  // -1 unknown, 0 curled, 1 extended
  Posture candidate_ = Posture::kUnknown;
  int candidate_count_ = 0;
  PostureResult current_{};
};

}  // namespace sb::haptics

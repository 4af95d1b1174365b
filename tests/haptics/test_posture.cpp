// Posture recognition: synthetic angle sets with noise, per-user calibration, hysteresis
// against flicker, and a recorded sequence from the simulated glove.
#include <gtest/gtest.h>

#include <random>

#include "haptics/posture.h"
#include "haptics/sim/hand_postures.h"
#include "haptics/sim/sim_workstation.h"

namespace sb::haptics {
namespace {

GloveAngles noisy(const GloveAngles& a, std::mt19937_64& rng, double sigma) {
  std::normal_distribution<double> n(0.0, sigma);
  GloveAngles out = a;
  for (double& v : out) {
    v += n(rng);
  }
  return out;
}

GloveAngles shape(const char* name, const sim::HandProfile& profile = {}) {
  sim::PostureShape s;
  EXPECT_TRUE(sim::named_posture(name, s)) << name;
  return sim::posture_angles(s, profile);
}

PostureCalibration calibrate_for(const sim::HandProfile& profile, std::mt19937_64& rng) {
  std::vector<GloveAngles> open;
  std::vector<GloveAngles> closed;
  for (int i = 0; i < 30; ++i) {
    open.push_back(noisy(shape("open", profile), rng, 0.02));
    closed.push_back(noisy(shape("fist", profile), rng, 0.02));
  }
  return calibrate_posture(open, closed);
}

TEST(Posture, NamedThresholds) {
  EXPECT_DOUBLE_EQ(kExtendedBelowCurl, 0.35);
  EXPECT_DOUBLE_EQ(kCurledAboveCurl, 0.65);
  EXPECT_EQ(kPostureDwellSamples, 3);
  EXPECT_DOUBLE_EQ(kMinPostureConfidence, 0.2);
  EXPECT_DOUBLE_EQ(kMinCalibrationSpanRad, 0.2);
}

TEST(Posture, ClassifiesSyntheticSetsWithNoiseForDifferentUsers) {
  std::mt19937_64 rng(3);
  const std::pair<const char*, Posture> cases[] = {{"fist", Posture::kFist},
                                                   {"point", Posture::kPointing},
                                                   {"two", Posture::kTwoFingers},
                                                   {"open", Posture::kOpen}};
  for (const sim::HandProfile& profile :
       {sim::HandProfile{}, sim::HandProfile{.curl_scale = 0.7, .spread_scale = 0.6},
        sim::HandProfile{.curl_scale = 1.15, .open_flex_rad = 0.2}}) {
    const PostureCalibration cal = calibrate_for(profile, rng);
    for (const auto& [name, expected] : cases) {
      PostureRecognizer rec(cal);
      int right = 0;
      for (int i = 0; i < 200; ++i) {
        const auto r = rec.update(noisy(shape(name, profile), rng, 0.05));
        right += (i >= kPostureDwellSamples && r.posture == expected) ? 1 : 0;
      }
      EXPECT_EQ(right, 200 - kPostureDwellSamples) << name << " curl_scale " << profile.curl_scale;
      EXPECT_GT(rec.current().confidence, 0.5) << name;
    }
  }
}

TEST(Posture, PerUserCalibrationMattersForASmallHand) {
  // A user who curls only to 45 % of the nominal fist: with the nominal calibration the
  // fingers never pass the "curled" threshold; with their own calibration they do.
  const sim::HandProfile weak{.curl_scale = 0.45};
  std::mt19937_64 rng(5);
  PostureRecognizer nominal;
  PostureRecognizer own(calibrate_for(weak, rng));
  for (int i = 0; i < 10; ++i) {
    nominal.update(shape("fist", weak));
    own.update(shape("fist", weak));
  }
  EXPECT_NE(nominal.current().posture, Posture::kFist);
  EXPECT_EQ(own.current().posture, Posture::kFist);
}

TEST(Posture, NoiseNearABoundaryDoesNotFlicker) {
  // The index hovers at the middle of the hysteresis band (curl 0.5), others curled.
  const auto run = [](const PostureParameters& params) {
    std::mt19937_64 rng(11);
    PostureRecognizer rec(nominal_posture_calibration(), params);
    sim::PostureShape s;
    sim::named_posture("fist", s);
    int changes = 0;
    Posture last = Posture::kUnknown;
    for (int i = 0; i < 1000; ++i) {
      s.curl[1] = 0.5;
      const auto r = rec.update(noisy(sim::posture_angles(s), rng, 0.06));
      if (i > 0 && r.posture != last) {
        ++changes;
      }
      last = r.posture;
    }
    return changes;
  };
  EXPECT_LE(run({}), 1);
  // Without hysteresis and dwell the same input flickers: the test can fail.
  EXPECT_GT(run({.extended_below = 0.5, .curled_above = 0.5, .dwell_samples = 1, .min_confidence = 0.0}), 50);
}

TEST(Posture, ConfidenceIsLowInsideTheBand) {
  PostureRecognizer rec;
  sim::PostureShape s;
  sim::named_posture("fist", s);
  for (int i = 0; i < 5; ++i) {
    rec.update(sim::posture_angles(s));
  }
  const double clear = rec.current().confidence;
  s.curl[2] = 0.55;
  const auto r = rec.update(sim::posture_angles(s));
  EXPECT_EQ(r.posture, Posture::kFist);
  EXPECT_LT(r.confidence, 0.3 * clear);
}

TEST(Posture, NonFiniteAnglesGiveUnknownAndKeepTheState) {
  PostureRecognizer rec;
  for (int i = 0; i < 5; ++i) {
    rec.update(shape("point"));
  }
  GloveAngles bad = shape("point");
  bad[kIndexPip] = NAN;
  EXPECT_EQ(rec.update(bad).posture, Posture::kUnknown);
  EXPECT_EQ(rec.current().posture, Posture::kPointing);
}

TEST(Posture, CalibrationRejectsEmptyOrDegenerateSets) {
  EXPECT_THROW(calibrate_posture({}, {shape("fist")}), std::invalid_argument);
  EXPECT_THROW(calibrate_posture({shape("open")}, {shape("open")}), std::invalid_argument);
  EXPECT_THROW(PostureRecognizer(nominal_posture_calibration(),
                                 {.extended_below = 0.7, .curled_above = 0.3}),
               std::invalid_argument);
}

// A recorded sequence: the simulated glove (noise, quantisation, transitions) through
// open -> fist -> point -> two -> open, 0.6 s each.
struct Sequence final : sim::UserPlan {
  void targets_at(std::int64_t t_ns, sim::UserTargets& out) const noexcept override {
    static constexpr const char* kOrder[] = {"open", "fist", "point", "two", "open"};
    out = sim::rest_targets();
    const int k = std::min(4, static_cast<int>(t_ns / 600'000'000));
    sim::PostureShape s;
    sim::named_posture(kOrder[k], s);
    out.hands[kRightHand].angles_rad = sim::posture_angles(s);
  }
};

TEST(Posture, RecognisesARecordedGloveSequence) {
  VirtualClock clock;
  sim::SimWorkstation sim(clock, {});
  Sequence plan;
  sim.set_plan(&plan);
  std::vector<GloveSample> recorded;
  GloveSample s;
  for (int i = 0; i < 3000; ++i) {
    clock.advance_ns(1'000'000);
    if (sim.devices().hands[kRightHand].glove->read(s) &&
        (recorded.empty() || recorded.back().sequence != s.sequence)) {
      recorded.push_back(s);
    }
  }
  ASSERT_GT(recorded.size(), 400U);
  PostureRecognizer rec;
  std::vector<Posture> distinct;
  auto at = [&](double t_s) {
    Posture p = Posture::kUnknown;
    rec.reset();
    for (const auto& g : recorded) {
      if (static_cast<double>(g.t_ns) * 1e-9 > t_s) {
        break;
      }
      p = rec.update(g.angles_rad).posture;
    }
    return p;
  };
  EXPECT_EQ(at(0.5), Posture::kOpen);
  EXPECT_EQ(at(1.1), Posture::kFist);
  EXPECT_EQ(at(1.7), Posture::kPointing);
  EXPECT_EQ(at(2.3), Posture::kTwoFingers);
  EXPECT_EQ(at(2.9), Posture::kOpen);
  rec.reset();
  for (const auto& g : recorded) {
    const Posture p = rec.update(g.angles_rad).posture;
    if (p != Posture::kUnknown && (distinct.empty() || distinct.back() != p)) {
      distinct.push_back(p);
    }
  }
  const std::vector<Posture> expected = {Posture::kOpen, Posture::kFist, Posture::kPointing,
                                         Posture::kTwoFingers, Posture::kOpen};
  EXPECT_EQ(distinct, expected);
}

}  // namespace
}  // namespace sb::haptics

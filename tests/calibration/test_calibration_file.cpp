// The calibration file: round trip, and every kind of bad file a clear error, never a crash or a
// wrong force.
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "calibration/calibration_file.h"

namespace sb::calibration {
namespace {
namespace fs = std::filesystem;

Calibration sample() {
  Calibration c;
  c.devices["left"] = {"sim.left.wrist_tracker", "SIM-L-1", "m-1234"};
  c.devices["right"] = {"sim.right.wrist_tracker", "SIM-R-1", "m-5678"};
  TrackerRegistration t;
  t.T_world_base.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  t.T_world_base.translation() = Eigen::Vector3d(0.1, -0.2, 0.3);
  t.p_tracker = {0.01, 0.02, 0.03};
  c.trackers["left"] = t;
  c.trackers["right"] = t;
  c.registration_rms_m = 0.0004;
  ScreenRectangle s;
  s.lower_left = {-0.5, -0.3, 0};
  s.lower_right = {0.5, -0.3, 0};
  s.upper_right = {0.5, 0.3, 0};
  s.upper_left = {-0.5, 0.3, 0};
  c.screen = s;
  GridSpec spec;
  spec.min_m = {-0.3, -0.2, -0.2};
  spec.max_m = {0.3, 0.3, 0.2};
  spec.nodes = {3, 3, 2};
  std::vector<Eigen::Vector3d> v;
  for (int i = 0; i < 18; ++i) {
    v.emplace_back(0.0, 5.0 + 0.1 * i, 0.0);
  }
  c.gravity.emplace("left", GravityField(spec, v));
  c.user_arm_share = 0.25;
  c.user_arm_weight_n = 30.0;
  apply_user_arm_share(c);  // as calibrate leaves it
  return c;
}

class CalibrationFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) / ("sb_calib_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  std::string text_of(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  fs::path put(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  void expect_error(const fs::path& p, const std::string& needle) {
    try {
      load_calibration(p);
      ADD_FAILURE() << "accepted " << p;
    } catch (const CalibrationFileError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    }
  }
  fs::path dir_;
};

TEST_F(CalibrationFile, RoundTripKeepsEverything) {
  const Calibration c = sample();
  save_calibration(c, dir_ / "calib.json");
  const Calibration back = load_calibration(dir_ / "calib.json");
  EXPECT_EQ(back.devices, c.devices);
  EXPECT_TRUE(back.trackers.at("left").T_world_base.isApprox(c.trackers.at("left").T_world_base, 1e-12));
  EXPECT_TRUE(back.trackers.at("left").p_tracker.isApprox(c.trackers.at("left").p_tracker));
  ASSERT_TRUE(back.screen.has_value());
  EXPECT_NEAR(back.screen->width_m, 1.0, 1e-12);
  const Eigen::Vector3d p(0.05, 0.02, -0.1);
  EXPECT_TRUE(back.gravity.at("left").evaluate(p).isApprox(c.gravity.at("left").evaluate(p), 1e-12));
  EXPECT_DOUBLE_EQ(back.user_arm_share, 0.25);
  // The share of the user's arm is carried by the loaded fields too (it used to be lost here, so
  // a session using the file carried none of it).
  EXPECT_EQ(back.gravity.at("left").extra_force_n, Eigen::Vector3d(0.0, 7.5, 0.0));
  EXPECT_TRUE(back.T_world_base("head").isApprox(Eigen::Isometry3d::Identity()));
}

TEST_F(CalibrationFile, CorruptTruncatedAndWrongFilesAreClearErrors) {
  save_calibration(sample(), dir_ / "good.json");
  const std::string good = text_of(dir_ / "good.json");
  expect_error(put("truncated.json", good.substr(0, good.size() / 2)), "not valid JSON");
  expect_error(put("empty.json", ""), "not valid JSON");
  expect_error(dir_ / "missing.json", "cannot be opened");
  expect_error(put("format.json", R"({"format": "something-else", "version": 1})"), "expected \"sculptbench-calibration\"");
  expect_error(put("version.json", R"({"format": "sculptbench-calibration", "version": 7})"), "version");
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  expect_error(put("nan.json", edit("\"user_arm_share\": 0.25", "\"user_arm_share\": \"lots\"")),
               "gravity.user_arm_share");
  expect_error(put("share.json", edit("\"user_arm_share\": 0.25", "\"user_arm_share\": 4")), "expected 0..1");
  expect_error(put("nodes.json", edit("\"nodes\": [\n        3,", "\"nodes\": [\n        300,")), "nodes");
  expect_error(put("forces.json", edit("\"forces_n\": [\n        [", "\"forces_n\": [\n        [1e999, ")),
               "not valid JSON");
  // A holding force that pushes down, or more than any supported device can: such a field used
  // to drive both wrists down at the guard's limit with no warning.
  expect_error(
      put("down.json", edit("\"forces_n\": [\n        [\n          0.0,\n          5.0,",
                            "\"forces_n\": [\n        [\n          0.0,\n          -5.0,")),
      "gravity.left.forces_n[0]");
  expect_error(
      put("huge.json", edit("\"forces_n\": [\n        [\n          0.0,\n          5.0,",
                            "\"forces_n\": [\n        [\n          1e300,\n          5.0,")),
      "at most 250 N");
  // A non-rigid matrix must never become a transform.
  std::string s = good;
  const auto at = s.find("\"T_world_base\": [");
  const auto num = s.find_first_of("-0123456789", at + 17);
  const auto end = s.find_first_of(",]", num);
  s.replace(num, end - num, "3.0");
  expect_error(put("scaled.json", s), "rigid transform");
}

// A section of the wrong type was skipped without a word (registration or gravity silently
// off); a finite but absurd offset made every screen registered with it NaN, written as nulls
// over the good file, which was then refused everywhere.
TEST_F(CalibrationFile, WrongSectionsAndAbsurdValuesAreRefusedAndNaNIsNeverWritten) {
  save_calibration(sample(), dir_ / "good.json");
  nlohmann::json good = nlohmann::json::parse(text_of(dir_ / "good.json"));
  const auto with = [&](const std::string& name, const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json j = good;
    edit(j);
    return put(name, j.dump());
  };
  for (const char* section : {"devices", "registration", "gravity", "screen"}) {
    expect_error(with(std::string(section) + ".json", [&](auto& j) { j[section] = "str"; }),
                 std::string(section) + ": found \"str\"; expected an object");
  }
  EXPECT_FALSE(load_calibration(with("no_screen.json", [](auto& j) {
                 j["screen"] = nullptr;
               })).screen.has_value());
  expect_error(
      with("offset.json", [](auto& j) { j["registration"]["right"]["p_tracker_m"][0] = 1e308; }),
      "registration.right.p_tracker_m");
  expect_error(with("corner.json", [](auto& j) { j["screen"]["upper_left"][1] = 1e9; }),
               "screen.upper_left");
  expect_error(
      with("frame.json", [](auto& j) { j["registration"]["left"]["T_world_base"][0][3] = 1e6; }),
      "translation beyond");
  expect_error(with("grid.json", [](auto& j) { j["gravity"]["left"]["max_m"][2] = 1e200; }),
               "gravity.left.max_m");
  // Saving a calibration that holds a NaN fails and leaves the file there as it was.
  Calibration bad = sample();
  bad.trackers["left"].p_tracker.x() = std::numeric_limits<double>::quiet_NaN();
  const std::string before = text_of(dir_ / "good.json");
  try {
    save_calibration(bad, dir_ / "good.json");
    ADD_FAILURE() << "saved a NaN";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("registration.left.p_tracker_m[0] is not a finite number"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(text_of(dir_ / "good.json"), before);
}

TEST_F(CalibrationFile, MismatchedDevicesAreWarnedAbout) {
  const Calibration c = sample();
  EXPECT_TRUE(check_devices(c, c.devices).empty());
  auto other = c.devices;
  other["left"].serial = "SIM-L-2";
  other["right"].mounting = "m-0000";
  const auto w = check_devices(c, other);
  ASSERT_EQ(w.size(), 2U);
  EXPECT_NE(w[0].find("SIM-L-2"), std::string::npos) << w[0];
  EXPECT_NE(w[1].find("mounting"), std::string::npos) << w[1];
  other.erase("right");
  EXPECT_EQ(check_devices(c, other).size(), 2U);
}

TEST_F(CalibrationFile, SaveIsAtomic) {
  save_calibration(sample(), dir_ / "calib.json");
  save_calibration(sample(), dir_ / "calib.json");
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) {
    ++n;
  }
  EXPECT_EQ(n, 1U);
  EXPECT_THROW(save_calibration(sample(), dir_ / "no" / "calib.json"), std::runtime_error);
}

}  // namespace
}  // namespace sb::calibration

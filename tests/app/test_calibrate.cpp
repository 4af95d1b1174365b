// `sculptbench calibrate` end to end: a simulated workstation with an unknown random mounting,
// the calibration file it writes, and the errors for bad input.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "calibration/calibration_file.h"
#include "cli_runner.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;

std::string put(const std::string& dir, const std::string& name, const std::string& text) {
  std::ofstream(dir + "/" + name) << text;
  return dir + "/" + name;
}

TEST(CalibrateCli, RandomMountingIsRecoveredAndTheFileLoads) {
  const std::string dir = fresh_dir("calibrate");
  const std::string config = std::string(SB_SOURCE_DIR) + "/examples/devices/sim-random-mounting.json";
  const auto r = run_sculptbench({"calibrate", "--config", config, "--procedure", "all", "--out",
                                  dir + "/calib.json", "--json", "--comfort-points", "4"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find(">> Touch reference mark"), std::string::npos) << "guidance goes to the console";
  const auto j = nlohmann::json::parse(r.out);
  for (const char* hand : {"left", "right"}) {
    const auto& e = j["error_vs_simulator_truth"][hand];
    EXPECT_LT(e["translation_mm"].get<double>(), 1.0) << hand;
    EXPECT_LT(e["rotation_deg"].get<double>(), 0.2) << hand;
    EXPECT_GT(j["comfort"][hand]["reduction"].get<double>(), 0.95) << hand;
  }
  EXPECT_GT(j["registration"]["touch_residuals_left_mm"].size(), 10U);
  EXPECT_LT(j["registration"]["rms_mm"].get<double>(), 1.0);
  const auto c = calibration::load_calibration(dir + "/calib.json");
  EXPECT_EQ(c.trackers.size(), 3U);
  EXPECT_EQ(c.gravity.size(), 2U);
  ASSERT_TRUE(c.screen.has_value());

  // Screen only, starting from that file.
  const auto s = run_sculptbench({"calibrate", "--config", config, "--procedure", "screen", "--in",
                                  dir + "/calib.json", "--out", dir + "/calib2.json"});
  EXPECT_EQ(s.exit_code, 0) << s.err;
  // The same file with the default (other) mounting: warned about.
  const auto w = run_sculptbench({"calibrate", "--procedure", "screen", "--in", dir + "/calib.json",
                                  "--out", dir + "/calib3.json"});
  EXPECT_NE(w.err.find("recalibrate"), std::string::npos) << w.err;
}

TEST(CalibrateCli, ScriptUsesAMatchingCalibrationAndWarnsAboutAnother) {
  const std::string dir = fresh_dir("calibrate_script");
  const std::string config = std::string(SB_SOURCE_DIR) + "/examples/devices/sim-random-mounting.json";
  const std::string script = std::string(SB_SOURCE_DIR) + "/examples/scripts/press-sphere.json";
  ASSERT_EQ(run_sculptbench({"calibrate", "--config", config, "--procedure", "all", "--out",
                             dir + "/calib.json", "--comfort-points", "1"})
                .exit_code,
            0);
  // Same devices: the calibration is used, gravity compensation included, and the guard engages
  // although compensation commands a steady force from the first tick.
  auto r = run_sculptbench({"script", script, "--config", config, "--calibration", dir + "/calib.json",
                            "--out", dir + "/with", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["calibration"], dir + "/calib.json");
  EXPECT_TRUE(j["calibration_warnings"].empty());
  EXPECT_EQ(j["hands"]["left"]["guard"], "active");
  EXPECT_GT(j["hands"]["left"]["max_force_n"].get<double>(), 5.0);  // the arm's weight carried
  // Other mounting (the default one): warned about, not used.
  r = run_sculptbench({"script", script, "--calibration", dir + "/calib.json", "--out", dir + "/other", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["calibration"].is_null());
  EXPECT_NE(r.err.find("recalibrate"), std::string::npos) << r.err;
  // Named but missing (a typo): bad input, not a session without the compensation asked for.
  r = run_sculptbench({"script", script, "--calibration", dir + "/nope.json", "--out", dir + "/none"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nope.json: no such file"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir + "/none/summary.json"));
  // None: warned about, unless --nominal says the nominal frames are meant; --nominal with a
  // calibration is bad usage.
  r = run_sculptbench({"script", script, "--out", dir + "/nominal_warned", "--json"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.err.find("no calibration given"), std::string::npos) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out)["calibration_warnings"].empty());
  r = run_sculptbench({"script", script, "--nominal", "--out", dir + "/nominal", "--json"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.err.find("calibration"), std::string::npos) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["calibration"].is_null());
  EXPECT_TRUE(j["calibration_warnings"].empty());
  r = run_sculptbench({"script", script, "--nominal", "--calibration", dir + "/calib.json", "--out", dir + "/both"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--nominal"), std::string::npos) << r.err;
  // Corrupt: bad input.
  std::ofstream(dir + "/corrupt.json") << "{\"format\": \"sculptbench-calibration\", \"version\": 1, \"registration\": {\"left\": 3}}";
  r = run_sculptbench({"script", script, "--calibration", dir + "/corrupt.json", "--out", dir + "/bad"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("registration.left"), std::string::npos) << r.err;
}

TEST(CalibrateCli, BadInputIsExitCodeTwo) {
  const std::string dir = fresh_dir("calibrate_bad");
  const auto no_reg = run_sculptbench({"calibrate", "--procedure", "screen", "--out", dir + "/c.json"});
  EXPECT_EQ(no_reg.exit_code, 2) << no_reg.err;
  EXPECT_NE(no_reg.err.find("registered right hand"), std::string::npos) << no_reg.err;

  const auto bad_cfg = run_sculptbench(
      {"calibrate", "--config", put(dir, "d.json", R"({"format": "sculptbench-devices", "version": 1, "sim": {"mounting": "sideways"}})"),
       "--out", dir + "/c.json"});
  EXPECT_EQ(bad_cfg.exit_code, 2);
  EXPECT_NE(bad_cfg.err.find("sim.mounting"), std::string::npos) << bad_cfg.err;
  const auto number_workstation = run_sculptbench(
      {"calibrate", "--config", put(dir, "d2.json", R"({"format": "sculptbench-devices", "version": 1, "workstation": 3})"),
       "--out", dir + "/c.json"});
  EXPECT_EQ(number_workstation.exit_code, 2);
  EXPECT_NE(number_workstation.err.find("workstation: found 3"), std::string::npos) << number_workstation.err;
  const auto null_format = run_sculptbench(
      {"calibrate", "--config", put(dir, "d3.json", R"({"format": null, "version": 1})"), "--out", dir + "/c.json"});
  EXPECT_EQ(null_format.exit_code, 2);
  EXPECT_NE(null_format.err.find("format: found null"), std::string::npos) << null_format.err;

  const auto corrupt = run_sculptbench({"calibrate", "--procedure", "gravity", "--in",
                                        put(dir, "bad.json", "{\"format\": \"sculptbench-calibration\", \"vers"),
                                        "--out", dir + "/c.json"});
  EXPECT_EQ(corrupt.exit_code, 2);
  EXPECT_NE(corrupt.err.find("not valid JSON"), std::string::npos) << corrupt.err;

  const auto no_dir = run_sculptbench({"calibrate", "--out", dir + "/missing/c.json"});
  EXPECT_EQ(no_dir.exit_code, 2);
  EXPECT_FALSE(fs::exists(dir + "/c.json"));
}

}  // namespace
}  // namespace sb::testing

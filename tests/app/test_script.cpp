// `sculptbench script`: runs the shipped example scripts, replays a recording bit-exactly, and
// rejects bad scripts with exit code 2 and a message naming file, field, value and expectation.
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_runner.h"

namespace sb::testing {
namespace {
namespace fs = std::filesystem;

std::string example(const char* name) {
  return (fs::path(SB_SOURCE_DIR) / "examples" / "scripts" / name).string();
}

TEST(ScriptCommand, RunsTheExamplesAndWritesSamplesForcesAndARecording) {
  for (const char* name : {"press-sphere.json", "faults.json", "attractor.json"}) {
    const std::string out = fresh_dir(std::string("script_") + name);
    const auto r = run_sculptbench({"script", example(name), "--out", out, "--json"});
    ASSERT_EQ(r.exit_code, 0) << name << ": " << r.err;
    const auto summary = nlohmann::json::parse(r.out);
    EXPECT_GT(summary["ticks"].get<int>(), 1000) << name;
    for (const char* f : {"recording.sbrec", "samples_trackers.csv", "samples_gloves.csv",
                          "samples_buttons.csv", "forces.csv", "events.csv", "postures.csv",
                          "summary.json"}) {
      EXPECT_TRUE(fs::exists(fs::path(out) / f)) << name << " " << f;
    }
    EXPECT_EQ(summary["recording"]["dropped_records"].get<int>(), 0);
    for (const char* hand : {"left", "right"}) {
      EXPECT_LE(summary["hands"][hand]["max_force_n"].get<double>(), 80.0);
    }
  }
}

TEST(ScriptCommand, PressSphereFeelsTheSphereAndRecognisesPostures) {
  const std::string out = fresh_dir("script_press_detail");
  const auto r = run_sculptbench({"script", example("press-sphere.json"), "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto s = nlohmann::json::parse(r.out);
  // Pressing 2-4 cm into an 800 N/m sphere: several newtons, well within the guard.
  EXPECT_GT(s["hands"]["right"]["max_force_n"].get<double>(), 5.0);
  EXPECT_LT(s["hands"]["right"]["max_force_n"].get<double>(), 45.0);
  std::set<std::string> seen;
  for (const auto& p : s["postures"]) {
    seen.insert(p["hand"].get<std::string>() + ":" + p["posture"].get<std::string>());
  }
  EXPECT_TRUE(seen.count("right:point")) << s["postures"].dump();
  EXPECT_TRUE(seen.count("right:fist")) << s["postures"].dump();
  EXPECT_TRUE(seen.count("left:two")) << s["postures"].dump();
  ASSERT_EQ(s["events_for_later_capabilities"].size(), 1U);
  EXPECT_EQ(s["events_for_later_capabilities"][0]["name"], "metaballs.add");

  // events.csv is CSV (RFC 4180): every row four fields, the parameters' JSON intact. (Its
  // quotes were not doubled: a reader split one row into up to 11 fields.)
  std::ifstream csv(fs::path(out) / "events.csv");
  const std::string text{std::istreambuf_iterator<char>(csv), std::istreambuf_iterator<char>()};
  std::vector<std::vector<std::string>> rows(1, std::vector<std::string>(1));
  bool quoted = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') {
        rows.back().back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        rows.back().back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      rows.back().emplace_back();
    } else if (c == '\n') {
      rows.emplace_back(1);
    } else {
      rows.back().back() += c;
    }
  }
  EXPECT_FALSE(quoted);
  rows.pop_back();  // after the last line break
  ASSERT_GT(rows.size(), 2U);
  EXPECT_EQ(rows[0], (std::vector<std::string>{"t_ns", "name", "handled_by", "params"}));
  for (std::size_t i = 1; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), 4U) << "row " << i;
    EXPECT_TRUE(nlohmann::json::parse(rows[i][3]).is_object()) << rows[i][3];
  }
}

TEST(ScriptCommand, FaultsScriptTripsAndReArms) {
  const std::string out = fresh_dir("script_faults_detail");
  const auto r = run_sculptbench({"script", example("faults.json"), "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto s = nlohmann::json::parse(r.out);
  EXPECT_GE(s["overruns"].get<int>(), 1);
  EXPECT_GT(s["faulty_samples"].get<int>(), 0);
  const std::string trips = s["hands"]["right"]["trip_faults"].get<std::string>();
  EXPECT_NE(trips.find("loop_overrun"), std::string::npos) << trips;
  // The finger guards trip apart from the wrist's; the summary says what tripped them and
  // forces.csv has the finger path's fault bits (the glove's NaN): neither said anything.
  EXPECT_NE(s["hands"]["right"]["finger_trip_faults"].get<std::string>().find("loop_overrun"),
            std::string::npos)
      << s["hands"]["right"].dump();
  // The disconnect at 2.0 s shows in the per-tick fault bits (16 = disconnected) of the right
  // hand, and the loop kept running through it.
  std::ifstream forces(fs::path(out) / "forces.csv");
  std::string line;
  int disconnected_ticks = 0;
  int finger_fault_ticks = 0;
  while (std::getline(forces, line)) {
    if (!line.empty() && line.back() != 's' && line.substr(line.rfind(',') + 1) != "0") {
      ++finger_fault_ticks;  // the last column, finger_faults
    }
    std::stringstream row(line);
    std::string t, hand, guard, faults;
    std::getline(row, t, ',');
    std::getline(row, hand, ',');
    std::getline(row, guard, ',');
    std::getline(row, faults, ',');
    if (hand == "right" && faults != "faults" && (std::stoul(faults) & 16U)) {
      ++disconnected_ticks;
    }
  }
  EXPECT_GE(disconnected_ticks, 190);
  EXPECT_GT(finger_fault_ticks, 0);
  // The 20 ms stall at 0.8 s made the loop drop the 19 slots it missed, and the session still
  // ended at the script's 3 s (it ran 19 ticks past them when it counted ticks instead).
  EXPECT_EQ(s["skipped_ticks"].get<int>(), 19);
  EXPECT_EQ(s["ticks"].get<int>() + s["skipped_ticks"].get<int>(), 3000);
  const std::string all = read_file(fs::path(out) / "forces.csv");
  const std::string last_row = all.substr(all.rfind('\n', all.size() - 2) + 1);
  EXPECT_EQ(last_row.substr(0, last_row.find(',')), "3000000000") << last_row;
}

TEST(ScriptCommand, ReplayOfARecordingGivesIdenticalForces) {
  for (const char* name : {"press-sphere.json", "faults.json"}) {
    const std::string live = fresh_dir(std::string("script_live_") + name);
    const std::string again = fresh_dir(std::string("script_replay_") + name);
    ASSERT_EQ(run_sculptbench({"script", example(name), "--out", live}).exit_code, 0);
    const auto r = run_sculptbench({"script", example(name), "--out", again, "--replay",
                                    (fs::path(live) / "recording.sbrec").string()});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    const std::string a = read_file(fs::path(live) / "forces.csv");
    const std::string b = read_file(fs::path(again) / "forces.csv");
    EXPECT_GT(a.size(), 10000U);
    EXPECT_TRUE(a == b) << name << ": replayed forces differ";
    EXPECT_EQ(read_file(fs::path(live) / "postures.csv"), read_file(fs::path(again) / "postures.csv"));
  }
}

// The virtual user starts where the script's first key frames put the hands and the head, at
// rest: the head sat at its rest pose and leapt to a first key frame 0.36 m away at 12 m/s,
// which the loop counted as faulty tracker samples in scripts that inject no fault.
TEST(ScriptCommand, TheVirtualUserStartsAtTheScriptsFirstKeyFrames) {
  const std::string dir = fresh_dir("script_first_keys");
  const std::string path = dir + "/far.json";
  std::ofstream(path) << R"({"format": "sculptbench-script", "version": 1, "name": "far", "seed": 3,
    "duration_s": 0.3, "loop_rate_hz": 1000,
    "hands": {"right": [{"t_s": 0.0, "position_m": [0.3, 0.15, 0.3], "posture": "relaxed"}],
              "left": [{"t_s": 0.0, "position_m": [-0.3, -0.1, 0.1], "posture": "open"}]},
    "head": [{"t_s": 0.0, "position_m": [0.25, 0.2, 0.45]}]})";
  const std::string out = dir + "/out";
  const auto r = run_sculptbench({"script", path, "--out", out, "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["faulty_samples"].get<int>(), 0);
  // Each tracker's samples over the first 0.1 s stay within a few millimetres of its first.
  std::ifstream csv(out + "/samples_trackers.csv");
  std::string line;
  std::getline(csv, line);  // header
  std::map<std::string, std::array<double, 3>> first;
  std::map<std::string, double> moved;
  while (std::getline(csv, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) {
      f.push_back(cell);
    }
    ASSERT_GE(f.size(), 8U) << line;
    if (std::stoll(f[0]) > 100000000) {
      break;
    }
    const std::array<double, 3> p{std::stod(f[5]), std::stod(f[6]), std::stod(f[7])};
    const auto [it, fresh] = first.emplace(f[1], p);
    const double d = std::hypot(p[0] - it->second[0], p[1] - it->second[1], p[2] - it->second[2]);
    moved[f[1]] = std::max(moved[f[1]], d);
  }
  ASSERT_EQ(moved.size(), 3U);
  for (const auto& [device, d] : moved) {
    EXPECT_LT(d, 0.005) << device;
  }
}

TEST(ScriptCommand, SameScriptSameResult) {
  const std::string a = fresh_dir("script_det_a");
  const std::string b = fresh_dir("script_det_b");
  ASSERT_EQ(run_sculptbench({"script", example("faults.json"), "--out", a}).exit_code, 0);
  ASSERT_EQ(run_sculptbench({"script", example("faults.json"), "--out", b}).exit_code, 0);
  EXPECT_EQ(read_file(fs::path(a) / "samples_trackers.csv"), read_file(fs::path(b) / "samples_trackers.csv"));
  EXPECT_EQ(read_file(fs::path(a) / "recording.sbrec"), read_file(fs::path(b) / "recording.sbrec"));
}

TEST(ScriptCommand, BadScriptsExitTwoNamingFileFieldValueAndExpectation) {
  const std::string dir = fresh_dir("script_bad");
  struct Case {
    std::string body;
    std::string needle;
  };
  const Case cases[] = {
      {R"({"format":"sculptbench-script","version":3,"duration_s":1})",
       ".version: 3: expected 1 or 2"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"sketch":{}})",
       ".sketch: {}: expected no sketch tool in version 1"},
      {R"({"format":"sculptbench-script","version":2,"duration_s":1,"sketch":{"resolution":4}})",
       ".sketch.resolution: 4: expected an integer"},
      {R"({"format":"other","version":1,"duration_s":1})", ".format: \"other\": expected"},
      {R"({"format":"sculptbench-script","version":1})", ".duration_s"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"hands":{"right":[{"t_s":0,"posture":"fisst"}]}})",
       ".hands.right[0].posture: \"fisst\": expected one of"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"hands":{"right":[{"t_s":0.5},{"t_s":0.2}]}})",
       ".hands.right[1].t_s: 0.2: expected a time later"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"hands":{"left":[{"t_s":0,"glove_rad":{"index_pop":1}}]}})",
       ".hands.left[0].glove_rad.index_pop"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"faults":[{"t_s":0,"device":"right.wrist","kind":"gremlin","duration_s":1}]})",
       ".faults[0].kind: \"gremlin\""},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"extra":1})",
       ".extra: 1: expected one of the known fields"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"events":[{"t_s":0,"name":"haptics.sphere","params":{"radius_m":-1}}]})",
       ".events[0].params.radius_m: -1: expected a number within [0.005, 1] (haptics.sphere)"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"events":[{"t_s":0,"name":"haptics.arm","params":{"hand":3}}]})",
       ".events[0].params.hand: 3: expected \"left\", \"right\" or \"both\""},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"events":[{"t_s":0,"name":"haptics.attractor","params":{"hand":null}}]})",
       "params.hand: null"},
      // A misspelt parameter (it was the default, silently) and a misspelt event (it passed as
      // a later capability's).
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"events":[{"t_s":0,"name":"haptics.sphere","params":{"stiffnes_n_per_m":900}}]})",
       ".events[0].params.stiffnes_n_per_m: 900: expected one of the known fields"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"events":[{"t_s":0,"name":"haptics.spere"}]})",
       ".events[0].name: \"haptics.spere\": expected one of haptics.sphere"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"events":[{"t_s":0,"name":"haptics.clear","params":{"all":true}}]})",
       ".events[0].params"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1,"faults":[{"t_s":0.1,"device":"right.finger_force","kind":"dropout","duration_s":0.1}]})",
       ".faults[0].kind: \"dropout\": expected disconnect, the one fault of an actuator"},
      {R"({not json)", "not valid JSON"},
      // Syntax errors say where, as a compiler does (line:column), without nlohmann's tags;
      // a number past a double's range is found in the text; an empty file says so; bytes
      // quoted from the file are shown as \xNN where they are not printable.
      {"{\"format\": \"sculptbench-script\",\n  \"version\": }",
       ".json:2:14: not valid JSON: syntax error"},
      {R"({"format":"sculptbench-script","version":1,"duration_s":1e999})",
       ".json:1:57: the number 1e999 is beyond a double's range"},
      {"", ".json: empty; expected a script"},
      {" \n\t", ".json: only white space; expected a script"},
      {"{\"format\": \"\xff\"}", "last read: '\"\\xff'"},
  };
  int i = 0;
  for (const auto& c : cases) {
    const std::string file = (fs::path(dir) / ("bad" + std::to_string(i++) + ".json")).string();
    std::ofstream(file) << c.body;
    const auto r = run_sculptbench({"script", file, "--out", (fs::path(dir) / "o").string()});
    EXPECT_EQ(r.exit_code, 2) << c.body << "\n" << r.err;
    EXPECT_NE(r.err.find(file), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << "wanted '" << c.needle << "' in " << r.err;
  }
}

}  // namespace
}  // namespace sb::testing

namespace sb::testing {
namespace {

TEST(DevicesCommand, ListsAttachedAndConfiguredDevicesWithCapabilities) {
  const auto r = run_sculptbench({"devices", "--json", "--map",
                                  (fs::path(SB_SOURCE_DIR) / "examples/devices/diy-glove-hid.json").string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  ASSERT_TRUE(j["hid"].is_array());
  ASSERT_TRUE(j["serial_ports"].is_array());
  EXPECT_EQ(j["hardware_attached"].get<bool>(), !j["hid"].empty() || !j["serial_ports"].empty());
  ASSERT_GE(j["configured"].size(), 2U);
  const auto& sim = j["configured"][0];
  EXPECT_EQ(sim["name"], "sim");
  ASSERT_EQ(sim["devices"].size(), 11U);
  bool wrist_force = false;
  for (const auto& d : sim["devices"]) {
    if (d["kind"] == "wrist_force") {
      wrist_force = true;
      EXPECT_EQ(d["max_force_n"].get<double>(), 80.0);
      EXPECT_EQ(d["dof_actuated"].get<int>(), 3);
    }
  }
  EXPECT_TRUE(wrist_force);
  EXPECT_EQ(j["configured"][1]["name"], "diy-glove-hid");
  // The example declares where its tracker's samples are plausible.
  EXPECT_EQ(j["configured"][1]["tracker_workspace_m"]["max"][0].get<double>(), 0.6);
  EXPECT_TRUE(j["configured"][1]["tracker_workspace_m"]["declared"].get<bool>());
  const auto text = run_sculptbench({"devices"});
  EXPECT_EQ(text.exit_code, 0);
  if (j["hid"].empty() && j["serial_ports"].empty()) {
    EXPECT_NE(text.out.find("no HID devices or serial ports attached"), std::string::npos) << text.out;
  }
}

TEST(DevicesCommand, BadMapExitsTwoNamingTheField) {
  const std::string dir = fresh_dir("devices_bad_map");
  const std::string file = (fs::path(dir) / "bad.json").string();
  std::ofstream(file) << R"({"format":"sculptbench-hid-map","version":1,"vendor_id":1,"product_id":2,
    "input_report_bytes":4,"inputs":[{"report_id":1,"byte_offset":2,"type":"u32le","meaning":"button","index":0}]})";
  const auto r = run_sculptbench({"devices", "--map", file});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("inputs[0].byte_offset: 2"), std::string::npos) << r.err;
  std::ofstream(file) << R"({"format":"sculptbench-hid-map","version":1,"vendor_id":1,"product_id":2,
    "input_report_bytes":4,"inputs":[{"report_id":1,"byte_offset":1,"type":"u24","meaning":"button","index":0}]})";
  const auto r2 = run_sculptbench({"devices", "--map", file});
  EXPECT_EQ(r2.exit_code, 2);
  EXPECT_NE(r2.err.find(".inputs[0].type: \"u24\""), std::string::npos) << r2.err;
  // Fields of the wrong JSON type are bad input too, not a failure of the program.
  const std::pair<const char*, const char*> wrong_types[] = {
      {R"({"format":true,"version":1})", ".format: true"},
      {R"({"format":"sculptbench-hid-map","version":"1"})", ".version: \"1\""},
      {R"({"format":"sculptbench-hid-map","version":1,"name":[],"vendor_id":1,"product_id":2})",
       ".name: []"},
      {R"({"format":"sculptbench-hid-map","version":1,"vendor_id":1,"product_id":2,"input_report_bytes":4,
          "inputs":[{"report_id":1,"byte_offset":1,"type":"u8","meaning":"button","index":0,"scale":"x"}]})",
       ".inputs[0].scale: \"x\": expected a number"},
      {R"({"format":"sculptbench-hid-map","version":1,"vendor_id":1,"product_id":2,"input_report_bytes":4,
          "inputs":[{"report_id":1,"byte_offset":1,"type":"u8","meaning":"position","index":0}],
          "tracker_workspace_m":{"min":[0,0,0]}})",
       ".tracker_workspace_m.max: null: expected an array of 3 numbers (metres)"},
      {R"({"format":"sculptbench-hid-map","version":1,"vendor_id":1,"product_id":2,"input_report_bytes":4,
          "inputs":[{"report_id":1,"byte_offset":1,"type":"u8","meaning":"position","index":0}],
          "tracker_workspace_m":{"min":[0,"a",0],"max":[1,1,1]}})",
       ".tracker_workspace_m.min[1]: \"a\": expected a number"},
      {R"({"format":"sculptbench-hid-map","version":1,"vendor_id":1,"product_id":2,"input_report_bytes":4,
          "inputs":[{"report_id":1,"byte_offset":1,"type":"u8","meaning":"position","index":0}],
          "tracker_workspace_m":{"min":[0,0,0],"max":[1,-1,1]}})",
       "tracker_workspace_m.min[1]: 0 (max -1): expected finite, at most the max"},
  };
  for (const auto& [body, needle] : wrong_types) {
    std::ofstream(file) << body;
    const auto r3 = run_sculptbench({"devices", "--map", file});
    EXPECT_EQ(r3.exit_code, 2) << body << "\n" << r3.err;
    EXPECT_NE(r3.err.find(needle), std::string::npos) << "wanted '" << needle << "' in " << r3.err;
  }
}

}  // namespace
}  // namespace sb::testing

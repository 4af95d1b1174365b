// Saving, loading, autosave and recovery of the session document: exact round trip, a crash in
// the middle of a save leaves the previous session loadable, bad files are named.
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "app/history.h"
#include "app/session_store.h"
#include "modeling/mesh/primitives.h"

namespace sb::app {
namespace {
namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() /
                     ("sb_session_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  return d;
}

void expect_same_mesh(const modeling::TriMesh& a, const modeling::TriMesh& b) {
  ASSERT_EQ(a.n_vertices(), b.n_vertices());
  ASSERT_EQ(a.n_faces(), b.n_faces());
  for (std::size_t i = 0; i < a.n_vertices(); ++i) {
    const auto v = modeling::TriMesh::VertexHandle(static_cast<int>(i));
    EXPECT_EQ(a.point(v), b.point(v));
  }
  for (std::size_t i = 0; i < a.n_faces(); ++i) {
    const auto f = modeling::TriMesh::FaceHandle(static_cast<int>(i));
    auto ia = a.cfv_begin(f);
    auto ib = b.cfv_begin(f);
    for (int k = 0; k < 3; ++k, ++ia, ++ib) {
      EXPECT_EQ(ia->idx(), ib->idx());
    }
  }
}

SessionDocument sample() {
  SessionDocument d;
  d.meshes.emplace("clay", modeling::make_icosphere(0.1, 3));
  d.meshes.emplace("ring-2", modeling::make_torus(0.2, 0.05, 24, 12));
  MetaballSession m;
  m.model.balls.push_back({Eigen::Vector3d(0.1, 0.2, 0.3), 2.0});
  m.model.iso_level = 1.0;
  d.metaballs = m;
  d.tools = {{"flow", {{"radius_m", 0.02}}}};
  d.calibration_file = "calibration.json";
  d.time_s = 12.5;
  d.history = {"metaballs.create", "flow.grab"};
  return d;
}

TEST(SessionStore, SavedSessionLoadsBackExactly) {
  const fs::path dir = fresh_dir("roundtrip");
  const SessionDocument d = sample();
  EXPECT_EQ(save_session(d, dir), 1U);
  const SessionDocument back = load_session(dir);
  ASSERT_EQ(back.meshes.size(), 2U);
  expect_same_mesh(back.meshes.at("clay"), d.meshes.at("clay"));
  expect_same_mesh(back.meshes.at("ring-2"), d.meshes.at("ring-2"));
  ASSERT_TRUE(back.metaballs.has_value());
  ASSERT_EQ(back.metaballs->model.balls.size(), 1U);
  EXPECT_EQ(back.metaballs->model.balls[0].centre, d.metaballs->model.balls[0].centre);
  EXPECT_EQ(back.tools, d.tools);
  EXPECT_EQ(back.calibration_file, "calibration.json");
  EXPECT_EQ(back.time_s, 12.5);
  EXPECT_EQ(back.history, d.history);
  // A second save is the next generation and leaves no file of the first behind.
  EXPECT_EQ(save_session(d, dir), 2U);
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(".1."), std::string::npos) << e.path();
    ++files;
  }
  EXPECT_EQ(files, 4);  // session.json, two meshes, the metaballs
  fs::remove_all(dir);
}

TEST(SessionStore, ACrashDuringASaveLeavesThePreviousSessionLoadable) {
  const fs::path dir = fresh_dir("crash");
  SessionDocument d = sample();
  save_session(d, dir);
  // A save that died after writing the next generation's mesh and a partial session.json
  // temporary: session.json itself still names the complete first generation.
  {
    std::ofstream(dir / "clay.2.om") << "half a mesh";
    std::ofstream(dir / ".session.json.tmp-999") << "{\"format\": \"sculpt";
  }
  const SessionDocument back = load_session(dir);
  expect_same_mesh(back.meshes.at("clay"), d.meshes.at("clay"));
  // The next good save replaces it all.
  d.meshes.erase("ring-2");
  save_session(d, dir);
  const SessionDocument again = load_session(dir);
  EXPECT_EQ(again.meshes.count("ring-2"), 0U);
  EXPECT_FALSE(fs::exists(dir / "clay.2.om") && fs::file_size(dir / "clay.2.om") < 20);
  fs::remove_all(dir);
}

TEST(SessionStore, BadSessionsAreRefusedNamingFileFieldAndValue) {
  const fs::path dir = fresh_dir("bad");
  EXPECT_THROW(load_session(dir), std::invalid_argument);  // nothing saved
  save_session(sample(), dir);
  const auto expect_error = [&](const std::string& text, const std::string& want) {
    std::ofstream(dir / "session.json") << text;
    try {
      load_session(dir);
      FAIL() << "expected an error for " << text;
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("session.json"), std::string::npos) << what;
      EXPECT_NE(what.find(want), std::string::npos) << what;
    }
  };
  expect_error("{\"format\": \"sculptbench-session\", \"ver", "not valid JSON");
  expect_error(R"({"format": "other", "version": 1})", "format");
  expect_error(R"({"format": "sculptbench-session", "version": 7, "time_s": 0, "meshes": []})",
               "version = 7");
  expect_error(R"({"format": "sculptbench-session", "version": 1, "time_s": 0,
                   "meshes": [{"name": "a", "file": "../../etc/passwd"}]})",
               "meshes[0].file");
  expect_error(R"({"format": "sculptbench-session", "version": 1, "time_s": 0,
                   "meshes": [{"name": "a b", "file": "x.om"}]})",
               "meshes[0].name");
  expect_error(R"({"format": "sculptbench-session", "version": 1, "time_s": "soon",
                   "meshes": []})",
               "time_s");
  expect_error(R"({"format": "sculptbench-session", "version": 1, "time_s": -25,
                   "meshes": []})",
               "time_s = -25");
  expect_error(R"({"format": "sculptbench-session", "version": 1, "generation": "banana",
                   "time_s": 0, "meshes": []})",
               "generation = \"banana\"");
  SessionDocument d;
  d.meshes.emplace("../x", modeling::make_icosphere(1.0, 0));
  EXPECT_THROW(save_session(d, dir), std::invalid_argument);
  fs::remove_all(dir);
}

// A session.json edited by hand: a generation behind the files it names does not have the next
// save replace those files before session.json itself (it wrote surface.4.om over the one named),
// one at the counter's end does not wrap to generation 0, and fields this version does not know
// are written back as they were (they were dropped).
TEST(SessionStore, AHandEditedGenerationNeverOverwritesTheFilesNamedAndUnknownFieldsStay) {
  const fs::path dir = fresh_dir("generation");
  SessionDocument d = sample();
  save_session(d, dir);
  save_session(d, dir);
  save_session(d, dir);  // generation 3: clay.3.om, ...
  const auto read_json = [&] {
    std::ifstream in(dir / "session.json");
    std::stringstream ss;
    ss << in.rdbuf();
    return nlohmann::json::parse(ss.str());
  };
  const auto edit = [&](const std::function<void(nlohmann::json&)>& change) {
    nlohmann::json j = read_json();
    change(j);
    std::ofstream(dir / "session.json") << j.dump(2);
  };
  edit([](nlohmann::json& j) {
    j["generation"] = 2;  // behind its files: the next would be 3, the files it names
    j["notes"] = {{"by", "hand"}};
  });
  const SessionDocument loaded = load_session(dir);
  const std::uint64_t g = save_session(loaded, dir);
  EXPECT_EQ(g, 4U);
  const nlohmann::json after = read_json();
  EXPECT_EQ(after["notes"]["by"], "hand");
  EXPECT_FALSE(fs::exists(dir / "clay.3.om"));  // the previous generation's, removed after
  expect_same_mesh(load_session(dir).meshes.at("clay"), d.meshes.at("clay"));
  edit([](nlohmann::json& j) { j["generation"] = std::numeric_limits<std::uint64_t>::max(); });
  EXPECT_EQ(save_session(load_session(dir), dir), 1U);  // wraps past 0, to a name not in use
  expect_same_mesh(load_session(dir).meshes.at("clay"), d.meshes.at("clay"));
  fs::remove_all(dir);
}

TEST(Autosaver, SavesOnChangeAtTheIntervalAndOnFlushAndRecovers) {
  const fs::path dir = fresh_dir("autosave");
  Autosaver saver(dir, 5.0);
  History h;
  SessionDocument d;
  d.meshes.emplace("clay", modeling::make_icosphere(0.1, 1));
  EXPECT_TRUE(saver.tick(5.0, h.revision(), d));   // first time: nothing saved yet
  EXPECT_FALSE(saver.tick(20.0, h.revision(), d));  // unchanged
  int value = 0;
  value = 1;
  h.record(make_snapshot_operation("set", value, 0));
  EXPECT_FALSE(saver.tick(8.0, h.revision(), d));  // changed, but too soon after 5.0
  d.time_s = 10.0;
  EXPECT_TRUE(saver.tick(10.0, h.revision(), d));
  EXPECT_EQ(load_session(dir).time_s, 10.0);
  h.undo();
  d.time_s = 11.0;
  EXPECT_FALSE(saver.tick(11.0, h.revision(), d));
  EXPECT_TRUE(saver.flush(h.revision(), d));  // on exit, whatever the interval
  EXPECT_FALSE(saver.flush(h.revision(), d));
  EXPECT_EQ(load_session(dir).time_s, 11.0);
  EXPECT_EQ(saver.saves(), 3);
  EXPECT_THROW(Autosaver(dir, 0.0), std::invalid_argument);
  fs::remove_all(dir);
}

// A save removes only the files the previous session.json named and temporary files of saves
// that died: a user's own files in the folder stay (they used to be removed if they ended in
// .json or .om), and so does the temporary file of another process that is saving now, and a
// temporary of a process that has ended but was not a save's (it used to be removed for its
// ".tmp-PID" alone).
TEST(SessionStore, ASaveRemovesOnlyWhatThePreviousSessionNamed) {
  const fs::path dir = fresh_dir("others");
  fs::create_directories(dir);
  std::ofstream(dir / "my_teddy.json") << "{}";
  std::ofstream(dir / "scan.om") << "mine";
  std::ofstream(dir / "notes.txt") << "mine";
  // A save by a process that has ended (no such pid), and one of a live process (pid 1).
  std::ofstream(dir / ".metaballs.2.json.tmp-999999999") << "{";
  std::ofstream(dir / ".clay.2.tmp-999999999.om") << "half";
  std::ofstream(dir / ".clay.3.tmp-1.om") << "half";
  std::ofstream(dir / ".notes.txt.tmp-999999999") << "mine";
  std::ofstream(dir / ".scan.tmp-999999999.om") << "mine";
  std::ofstream(dir / ".metaballs.json.tmp-999999999") << "mine";
  std::ofstream(dir / ".session.json.old.tmp-999999999") << "mine";
  SessionDocument d = sample();
  save_session(d, dir);
  save_session(d, dir);
  for (const char* mine : {"my_teddy.json", "scan.om", "notes.txt", ".clay.3.tmp-1.om",
                           ".notes.txt.tmp-999999999", ".scan.tmp-999999999.om",
                           ".metaballs.json.tmp-999999999", ".session.json.old.tmp-999999999"}) {
    EXPECT_TRUE(fs::exists(dir / mine)) << mine;
  }
  EXPECT_FALSE(fs::exists(dir / ".metaballs.2.json.tmp-999999999"));
  EXPECT_FALSE(fs::exists(dir / ".clay.2.tmp-999999999.om"));
  EXPECT_FALSE(fs::exists(dir / "clay.1.om"));  // the first generation's, named by it
  EXPECT_TRUE(fs::exists(dir / "clay.2.om"));
  fs::remove_all(dir);
}

TEST(SessionLock, ASecondHolderOfTheFolderIsRefusedUntilTheFirstLetsGo) {
  const fs::path dir = fresh_dir("lock") / "session";
  {
    const SessionLock first(dir);  // makes the folder
    EXPECT_TRUE(fs::is_directory(dir));
    try {
      const SessionLock second(dir);
      FAIL() << "a second lock on the folder was granted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("in use by another sculptbench session"), std::string::npos) << what;
      EXPECT_NE(what.find(std::to_string(::getpid())), std::string::npos) << what;
    }
  }
  EXPECT_NO_THROW(SessionLock again(dir));
  fs::remove_all(dir.parent_path());
}

// A save that fails (here: the folder cannot be made, a file stands where it should be) does not
// end the session: it is counted, reported, and tried again an interval later; the save on exit
// does throw.
TEST(Autosaver, AFailedSaveIsCountedAndTriedAgainAnIntervalLater) {
  const fs::path base = fresh_dir("autosave_fail");
  fs::create_directories(base);
  std::ofstream(base / "file") << "x";
  Autosaver saver(base / "file" / "session", 5.0);
  History h;
  int value = 0;
  value = 1;
  h.record(make_snapshot_operation("set", value, 0));
  const SessionDocument d = sample();
  EXPECT_TRUE(saver.due(5.0, h.revision()));
  EXPECT_FALSE(saver.tick(5.0, h.revision(), d));
  EXPECT_EQ(saver.failures(), 1);
  EXPECT_NE(saver.last_error().find("session"), std::string::npos) << saver.last_error();
  EXPECT_FALSE(saver.due(6.0, h.revision()));  // not every frame
  EXPECT_FALSE(saver.tick(10.0, h.revision(), d));
  EXPECT_EQ(saver.failures(), 2);
  EXPECT_FALSE(saver.save_now(11.0, h.revision(), d));
  EXPECT_EQ(saver.failures(), 3);
  EXPECT_EQ(saver.saves(), 0);
  EXPECT_THROW(saver.flush(h.revision(), d), std::runtime_error);
  // A recovered document is what the folder holds: nothing is due until it changes.
  const fs::path dir = fresh_dir("autosave_marked");
  Autosaver marked(dir, 5.0);
  marked.mark_saved(h.revision(), 0.0);
  EXPECT_FALSE(marked.due(100.0, h.revision()));
  h.undo();
  EXPECT_TRUE(marked.due(100.0, h.revision()));
  fs::remove_all(base);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace sb::app

// Recording and replay: a faulty session on the simulated workstation recorded through the
// haptic loop, saved, loaded, replayed through the same loop: identical samples and forces.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "haptics/recording/recording.h"
#include "loop_fixture.h"

namespace sb::haptics {
namespace {

using recording::Record;
using recording::RecordType;

constexpr std::int64_t kMs = 1'000'000;

struct Wave final : sim::UserPlan {
  void targets_at(std::int64_t t_ns, sim::UserTargets& out) const noexcept override {
    out = sim::rest_targets();
    const double t = static_cast<double>(t_ns) * 1e-9;
    out.hands[kRightHand].T_world_hand.translation().x() += 0.1 * std::sin(3.0 * t);
    out.hands[kRightHand].buttons = t > 0.5 ? 1U : 0U;
  }
};

testing::SceneFn spring_scene() {
  return [](const ForceQuery& q, ContactState&, ForceOutput& out) {
    for (int h = 0; h < kHands; ++h) {
      if (q.hands[h].tracked) {
        const Eigen::Vector3d p = q.hands[h].T_world_tracker.translation();
        const double depth = 0.23 - p.x();  // a wall at x = 0.23 m (right hand only)
        if (h == kRightHand && depth < 0.0) {
          out.hands[h].wrist_n = Eigen::Vector3d(800.0 * depth, 0, 0);
        }
        out.hands[h].fingers_n[1] = q.hands[h].glove_valid ? 0.5 : 0.0;
      }
    }
  };
}

// Runs one session on the given devices; returns the loop's reports.
std::vector<TickReport> run_session(const WorkstationDevices& devices, VirtualClock& clock,
                                    const Eigen::Isometry3d& T_world_right) {
  HapticLoop loop(clock, devices, HapticLoopConfig{.arm_on_start = true});
  loop.set_T_world_ref(kRightHand, T_world_right);
  SnapshotExchange<HapticScene> scenes;
  loop.set_scenes(&scenes);
  testing::ReportLog log;
  loop.set_observer(&log);
  const auto fn = spring_scene();
  LoopRunner runner(clock, LoopConfig{.rate_hz = 1000.0});
  runner.run(
      [&](const TickInfo& info) {
        if (info.index % 10 == 0) {
          auto s = std::make_shared<testing::FnScene>(fn);
          s->published_ns = clock.now_ns();
          scenes.publish(std::move(s));
        }
        if (info.index == 1500) {
          loop.request_arm();
        }
        loop.tick(info);
        return true;
      },
      2000);
  return log.reports;
}

TEST(Recording, ReplayGivesIdenticalSamplesAndForcesEvenThroughFaults) {
  sim::SimConfig c;
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kStall, 700 * kMs, kMs, 0.02});
  c.faults.push_back({sim::SimDevice::kRightWrist, sim::FaultKind::kDisconnect, 1000 * kMs, 100 * kMs, 0});
  c.faults.push_back({sim::SimDevice::kRightGlove, sim::FaultKind::kNaN, 400 * kMs, 30 * kMs, 0});
  VirtualClock live_clock;
  sim::SimWorkstation sim(live_clock, c);
  Wave wave;
  sim.set_plan(&wave);
  recording::RecordingSession rec(live_clock, sim.devices(), 8 << 20);
  const auto T = sim.ground_truth().mounts[kRightHand].T_world_base;
  const auto live = run_session(rec.devices(), live_clock, T);
  EXPECT_EQ(rec.dropped_records(), 0U);

  const auto path = (std::filesystem::temp_directory_path() / "sb_test_recording.sbrec").string();
  recording::save_recording(rec.recording(), path);
  const recording::Recording loaded = recording::load_recording(path);
  ASSERT_EQ(loaded.records.size(), rec.recording().records.size());
  // The session writes the same file from its buffer, and visits the same records one at a
  // time (a scripted session's outputs, without holding every record decoded).
  const auto bytes = [](const std::string& file) {
    std::ifstream f(file, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  };
  rec.save(path + ".direct");
  EXPECT_EQ(bytes(path + ".direct"), bytes(path));
  recording::Recording visited = rec.recording();
  visited.records.clear();
  rec.for_each([&](const Record& r) { visited.records.push_back(r); });
  EXPECT_EQ(visited.records.size(), rec.records());
  recording::save_recording(visited, path + ".visited");
  EXPECT_EQ(bytes(path + ".visited"), bytes(path));
  std::filesystem::remove(path + ".direct");
  std::filesystem::remove(path + ".visited");

  VirtualClock replay_clock;
  recording::ReplaySession replay(replay_clock, loaded);
  const auto again = run_session(replay.devices(), replay_clock, T);

  ASSERT_EQ(live.size(), again.size());
  int force_ticks = 0;
  for (std::size_t i = 0; i < live.size(); ++i) {
    ASSERT_EQ(live[i].t_ns, again[i].t_ns) << i;
    for (int h = 0; h < kHands; ++h) {
      ASSERT_EQ(live[i].hands[h].faults, again[i].hands[h].faults) << i;
      // Bit-exact: compare with ==, not with a tolerance.
      ASSERT_TRUE(live[i].hands[h].sent_ref_n == again[i].hands[h].sent_ref_n) << i;
      ASSERT_EQ(live[i].hands[h].fingers_sent_n, again[i].hands[h].fingers_sent_n) << i;
    }
    force_ticks += live[i].hands[kRightHand].sent_ref_n.norm() > 1.0 ? 1 : 0;
  }
  EXPECT_GT(force_ticks, 100);  // the session did push
  // Every force the live loop wrote was written again, identically.
  std::vector<Record> live_written;
  for (const Record& r : loaded.records) {
    if (r.type == RecordType::kWristForce || r.type == RecordType::kFingerForce) {
      live_written.push_back(r);
    }
  }
  ASSERT_EQ(live_written.size(), replay.written().size());
  for (std::size_t i = 0; i < live_written.size(); ++i) {
    ASSERT_EQ(live_written[i].t_ns, replay.written()[i].t_ns);
    ASSERT_TRUE(live_written[i].force_n == replay.written()[i].force_n);
    ASSERT_EQ(live_written[i].fingers_n, replay.written()[i].fingers_n);
  }
  // The stall and the disconnect were recorded.
  bool stall = false;
  bool disconnect = false;
  for (const Record& r : loaded.records) {
    stall = stall || r.type == RecordType::kStall;
    disconnect = disconnect || (r.type == RecordType::kConnection && !r.accepted);
  }
  EXPECT_TRUE(stall);
  EXPECT_TRUE(disconnect);
  std::filesystem::remove(path);
}

TEST(Recording, FullBufferDropsAndCountsInsteadOfAllocating) {
  VirtualClock clock;
  sim::SimWorkstation sim(clock, {});
  recording::RecordingSession rec(clock, sim.devices(), 1000);
  TrackerSample s;
  for (int i = 0; i < 50; ++i) {
    clock.advance_ns(kMs);
    rec.devices().hands[kLeftHand].wrist->read(s);
  }
  EXPECT_LE(rec.bytes(), 1000U);
  EXPECT_GT(rec.dropped_records(), 30U);
  // A file written from the full buffer says what was dropped.
  const auto path = (std::filesystem::temp_directory_path() / "sb_test_full.sbrec").string();
  rec.save(path);
  const recording::Recording loaded = recording::load_recording(path);
  EXPECT_EQ(loaded.dropped_records, rec.dropped_records());
  EXPECT_EQ(loaded.records.size(), rec.records());
  EXPECT_GT(loaded.records.size(), 0U);
  std::filesystem::remove(path);
}

TEST(Recording, LoadRejectsBadFilesNamingTheField) {
  const auto dir = std::filesystem::temp_directory_path();
  const auto bad = (dir / "sb_bad.sbrec").string();
  {
    std::ofstream f(bad, std::ios::binary);
    f << "not a recording at all";
  }
  try {
    recording::load_recording(bad);
    FAIL() << "accepted garbage";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("magic"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(bad), std::string::npos);
  }
  // A good file with a wrong version.
  VirtualClock clock;
  sim::SimWorkstation sim(clock, {});
  recording::RecordingSession rec(clock, sim.devices(), 1 << 16);
  TrackerSample s;
  rec.devices().hands[0].wrist->read(s);
  recording::save_recording(rec.recording(), bad);
  {
    std::fstream f(bad, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(8);
    const std::uint32_t v = 9;
    f.write(reinterpret_cast<const char*>(&v), 4);
  }
  try {
    recording::load_recording(bad);
    FAIL() << "accepted version 9";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("version is 9, expected 1"), std::string::npos) << e.what();
  }
  // A wrist actuator claiming 1000 N (the rating becomes its guard's: a replay of such a file
  // let 250 N through an 80 N wrist), or a rating of 0: refused naming the field.
  for (const double rating : {1000.0, 0.0}) {
    recording::Recording r = rec.recording();
    const std::size_t slot = 7;  // right.wrist_force
    ASSERT_TRUE(r.present[slot]);
    ASSERT_EQ(r.capabilities[slot].kind, DeviceKind::kWristForce);
    r.capabilities[slot].max_force_n = rating;
    recording::save_recording(r, bad);
    try {
      recording::load_recording(bad);
      FAIL() << "accepted a wrist rating of " << rating;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("max_force_n"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
  // Truncated.
  recording::save_recording(rec.recording(), bad);
  std::filesystem::resize_file(bad, std::filesystem::file_size(bad) - 5);
  EXPECT_THROW(recording::load_recording(bad), std::invalid_argument);
  // A record count far beyond what the file holds (one damaged byte): bad input, not an attempt
  // to reserve 2^60 records (std::length_error from the reservation, exit code 1).
  recording::save_recording(rec.recording(), bad);
  {
    std::ifstream in(bad, std::ios::binary);
    std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
    const std::uint64_t count = rec.recording().records.size();
    ASSERT_GT(count, 0U);
    std::string field(16, '\0');  // dropped records (0), then the record count
    std::memcpy(field.data() + 8, &count, 8);
    const auto at = bytes.find(field);
    ASSERT_NE(at, std::string::npos);
    bytes[at + 15] = '\x10';  // the count's top byte: about 2^60 records
    std::ofstream(bad, std::ios::binary | std::ios::trunc) << bytes;
  }
  try {
    recording::load_recording(bad);
    FAIL() << "accepted a record count of 2^60";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("record count"), std::string::npos) << e.what();
  }
  // No file, or a folder: bad input naming the path.
  for (const auto& path : {(dir / "sb_no_such.sbrec").string(), dir.string()}) {
    try {
      recording::load_recording(path);
      FAIL() << "loaded " << path;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  std::filesystem::remove(bad);
}

}  // namespace
}  // namespace sb::haptics

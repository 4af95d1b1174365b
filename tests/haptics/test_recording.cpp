// Recording and replay: a faulty session on the simulated workstation recorded through the
// haptic loop, saved, loaded, replayed through the same loop: identical samples and forces.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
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

// Every slot header field and record flag a replay would take on trust: each refused naming it,
// at the byte where it begins (offsets used to be those after the field, and the records'
// counted from the first record).
TEST(Recording, LoadChecksEverySlotHeaderFieldAndRecordFlag) {
  const auto bad = (std::filesystem::temp_directory_path() / "sb_bad_fields.sbrec").string();
  VirtualClock clock;
  sim::SimWorkstation sim(clock, {});
  recording::RecordingSession rec(clock, sim.devices(), 1 << 16);
  TrackerSample s;
  rec.devices().hands[0].wrist->read(s);
  const recording::Recording good = rec.recording();
  const auto refused = [&](const recording::Recording& r, const std::string& needle) {
    recording::save_recording(r, bad);
    try {
      recording::load_recording(bad);
      ADD_FAILURE() << "accepted: " << needle;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::size_t head = 10;  // the head tracker's slot
  const std::size_t wrist = 7;  // right.wrist_force
  ASSERT_TRUE(good.present[head] && good.present[wrist]);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto r = good;
  r.capabilities[head].sample_rate_hz = nan;
  refused(r, "sample_rate_hz is nan, expected a rate from 0 to 1e6 Hz");
  r = good;
  r.capabilities[head].command_rate_hz = -4.0;
  refused(r, "command_rate_hz is -4");
  r = good;
  r.capabilities[head].dof_sensed = -5;
  refused(r, "dof_sensed is -5, expected 0..64");
  r = good;
  r.capabilities[head].workspace_m.min().x() = nan;
  refused(r, "workspace min is not finite");
  r = good;
  r.capabilities[head].workspace_m.max().y() = r.capabilities[head].workspace_m.min().y() - 1.0;
  refused(r, "at least the workspace min");
  r = good;
  r.capabilities[head].name = "head\xff";
  refused(r, "name is not UTF-8");
  r = good;
  r.capabilities[wrist].kind = DeviceKind::kTracker;
  refused(r, "(tracker) in slot right.wrist_force, expected the slot's kind, wrist force");
  r = good;
  for (auto& record : r.records) {
    if (record.type == recording::RecordType::kTracker) {
      record.slot = static_cast<std::uint8_t>(wrist);
      break;
    }
  }
  refused(r, "record type is 1 (tracker) in slot right.wrist_force");
  // The version field begins at byte 8, after the magic.
  recording::save_recording(good, bad);
  std::string bytes;
  {
    std::ifstream in(bad, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  std::string changed = bytes;
  changed[8] = '\x09';
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << changed;
  try {
    recording::load_recording(bad);
    ADD_FAILURE() << "accepted version 9";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("byte 8: version is 9"), std::string::npos) << e.what();
  }
  // A flag byte of a record that is neither 0 nor 1: at its own file offset.
  const std::uint64_t count = good.records.size();
  std::string field(16, '\0');
  std::memcpy(field.data() + 8, &count, 8);
  std::size_t at = bytes.find(field);
  ASSERT_NE(at, std::string::npos);
  at += 16;  // the first record
  std::size_t flag = 0;
  while (at < bytes.size() && flag == 0) {
    const int type = static_cast<unsigned char>(bytes[at]);
    std::uint16_t len = 0;
    std::memcpy(&len, bytes.data() + at + 2, 2);
    const std::size_t payload = at + 12;
    if (type >= 1 && type <= 3)
      flag = payload + 16;  // valid, after sample t_ns and sequence
    else if (type == 4 || type == 5)
      flag = payload + len - 1;  // accepted, last
    else if (type == 6)
      flag = payload;  // connected
    at = payload + len;
  }
  ASSERT_NE(flag, 0U);
  changed = bytes;
  changed[flag] = '\x05';
  std::ofstream(bad, std::ios::binary | std::ios::trunc) << changed;
  try {
    recording::load_recording(bad);
    ADD_FAILURE() << "accepted a flag of 5";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("byte " + std::to_string(flag) + ": "), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find(" is 5, expected 0 or 1"), std::string::npos) << e.what();
  }
  std::filesystem::remove(bad);
}

}  // namespace
}  // namespace sb::haptics

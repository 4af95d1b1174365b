// The declarative HID device map: input reports into glove angles, poses and buttons, forces
// into output reports; valid and malformed reports.
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "haptics/hid/hid_map.h"

namespace sb::haptics::hid {
namespace {

HidDeviceMap glove_map() {
  HidDeviceMap m;
  m.name = "test-glove";
  m.vendor_id = 0x1234;
  m.product_id = 0x5678;
  m.input_report_bytes = 16;
  m.output_report_bytes = 6;
  m.output_report_id = 2;
  m.inputs = {
      {1, 1, FieldType::kU8, 0.01, 0.0, Meaning::kGloveAngle, kIndexPip},
      {1, 2, FieldType::kI16Le, 0.001, 0.0, Meaning::kPosition, 0},
      {1, 4, FieldType::kF32Le, 1.0, 0.0, Meaning::kPosition, 1},
      {1, 8, FieldType::kU8, 1.0, 0.0, Meaning::kButton, 3},
      {1, 9, FieldType::kI8, 1.0 / 127.0, 0.0, Meaning::kAxis, 0},
  };
  m.outputs = {
      {2, 1, FieldType::kU8, 10.0 / 255.0, 0.0, Meaning::kFingerPull, 1},
      {2, 2, FieldType::kI16Le, 0.01, 0.0, Meaning::kWristForce, 2},
  };
  return m;
}

TEST(HidMap, ParsesAValidInputReport) {
  const HidDeviceMap m = glove_map();
  ASSERT_NO_THROW(validate_hid_map(m));
  std::uint8_t r[16] = {1, 150};
  const std::int16_t x_mm = -250;
  std::memcpy(r + 2, &x_mm, 2);
  const float y = 0.125f;
  std::memcpy(r + 4, &y, 4);
  r[8] = 1;
  r[9] = static_cast<std::uint8_t>(static_cast<std::int8_t>(-127));
  HidInput in;
  ASSERT_EQ(parse_input_report(m, r, in), ReportStatus::kOk);
  EXPECT_TRUE(in.has_glove);
  EXPECT_NEAR(in.angles_rad[kIndexPip], 1.5, 1e-12);
  EXPECT_EQ(in.raw[kIndexPip], 150.0);
  EXPECT_NEAR(in.T_ref_tracker.translation().x(), -0.25, 1e-12);
  EXPECT_NEAR(in.T_ref_tracker.translation().y(), 0.125, 1e-12);
  EXPECT_EQ(in.buttons, 1U << 3);
  EXPECT_NEAR(in.axis_x, -1.0, 1e-12);
}

TEST(HidMap, RejectsMalformedReports) {
  const HidDeviceMap m = glove_map();
  HidInput in;
  std::uint8_t short_report[5] = {1, 2, 3, 4, 5};
  EXPECT_EQ(parse_input_report(m, short_report, in), ReportStatus::kTooShort);
  std::uint8_t wrong[16] = {7};
  EXPECT_EQ(parse_input_report(m, wrong, in), ReportStatus::kWrongId);
  std::uint8_t nan_report[16] = {1};
  const float nan = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(nan_report + 4, &nan, 4);
  EXPECT_EQ(parse_input_report(m, nan_report, in), ReportStatus::kNonFinite);
  HidDeviceMap q = glove_map();
  q.inputs.push_back({1, 10, FieldType::kU8, 1.0, 0.0, Meaning::kOrientation, 0});  // w only
  std::uint8_t bad_q[16] = {1};
  bad_q[10] = 3;  // |q| = 3
  EXPECT_EQ(parse_input_report(q, bad_q, in), ReportStatus::kBadOrientation);
}

TEST(HidMap, BuildsOutputReportsAndRefusesValuesThatDoNotFit) {
  const HidDeviceMap m = glove_map();
  std::uint8_t out[6];
  FingerForces pull{};
  pull[1] = 5.0;
  ASSERT_TRUE(build_output_report(m, pull, Eigen::Vector3d(0, 0, -12.34), out));
  EXPECT_EQ(out[0], 2);
  EXPECT_EQ(out[1], 128);  // 5 N of 10 N full scale in 255 steps
  std::int16_t z;
  std::memcpy(&z, out + 2, 2);
  EXPECT_EQ(z, -1234);
  pull[1] = 50.0;  // does not fit a u8 at this scale
  EXPECT_FALSE(build_output_report(m, pull, Eigen::Vector3d::Zero(), out));
  pull[1] = NAN;
  EXPECT_FALSE(build_output_report(m, pull, Eigen::Vector3d::Zero(), out));
}

// The tracker's plausible box: declared by the map, else what its position fields can decode (an
// i16 of millimetres on x, a float on y: unbounded there, held to 1e9 m). It was +-1e9 m on every
// axis whatever the map said, so the loop's out-of-workspace check never caught a HID tracker.
TEST(HidMap, TheTrackerWorkspaceIsTheMapsOrWhatItsPositionFieldsCanDecode) {
  HidDeviceMap m = glove_map();
  Eigen::AlignedBox3d w = tracker_workspace(m);
  EXPECT_DOUBLE_EQ(w.min().x(), -32.768);
  EXPECT_DOUBLE_EQ(w.max().x(), 32.767);
  EXPECT_DOUBLE_EQ(w.min().y(), -1e9);
  EXPECT_DOUBLE_EQ(w.max().y(), 1e9);
  EXPECT_EQ(w.min().z(), 0.0);  // no field: always 0
  EXPECT_EQ(w.max().z(), 0.0);
  m.has_tracker_workspace = true;
  m.tracker_workspace_m =
      Eigen::AlignedBox3d(Eigen::Vector3d(-0.5, -0.2, 0.0), Eigen::Vector3d(0.5, 0.8, 0.0));
  EXPECT_NO_THROW(validate_hid_map(m));
  w = tracker_workspace(m);
  EXPECT_EQ(w.min(), Eigen::Vector3d(-0.5, -0.2, 0.0));
  EXPECT_EQ(w.max(), Eigen::Vector3d(0.5, 0.8, 0.0));
  m.tracker_workspace_m.max().y() = -0.3;  // below its min
  try {
    validate_hid_map(m);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tracker_workspace_m.min[1]: -0.2 (max -0.3)"),
              std::string::npos)
        << e.what();
  }
  m.tracker_workspace_m.max().y() = std::nan("");
  EXPECT_THROW(validate_hid_map(m), std::invalid_argument);
  m.tracker_workspace_m.max().y() = 2000.0;
  EXPECT_THROW(validate_hid_map(m), std::invalid_argument);
}

TEST(HidMap, ValidationNamesTheField) {
  HidDeviceMap m = glove_map();
  m.inputs[2].byte_offset = 14;  // f32 at 14..17 in a 16-byte report
  try {
    validate_hid_map(m);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("inputs[2].byte_offset: 14"), std::string::npos) << e.what();
  }
  m = glove_map();
  m.inputs[0].index = 22;
  EXPECT_THROW(validate_hid_map(m), std::invalid_argument);
  m = glove_map();
  m.outputs[0].meaning = Meaning::kButton;
  EXPECT_THROW(validate_hid_map(m), std::invalid_argument);
  m = glove_map();
  m.outputs[1].scale = 0.0;
  EXPECT_THROW(validate_hid_map(m), std::invalid_argument);
  // An output field that cannot carry zero force, or a wrist force both ways: a command it could
  // not hold used to be dropped, leaving the last force on the device.
  m = glove_map();
  m.outputs[1].type = FieldType::kU8;  // wrist z in 0..2.55 N only
  try {
    validate_hid_map(m);
    FAIL() << "accepted an unsigned wrist force field";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("outputs[1].type: u8"), std::string::npos) << e.what();
  }
  m.outputs[1].offset = -1.0;  // raw 0..255 is -1..1.55 N: both ways
  EXPECT_NO_THROW(validate_hid_map(m));
  m = glove_map();
  m.outputs[0].offset = 1.0;  // a pull of 1..3.6 N: zero cannot be sent
  EXPECT_THROW(validate_hid_map(m), std::invalid_argument);
  FieldType t{};
  EXPECT_TRUE(field_type_from_name("i16le", t));
  EXPECT_FALSE(field_type_from_name("i24le", t));
  Meaning mm{};
  EXPECT_TRUE(meaning_from_name("glove_angle", mm));
}

}  // namespace
}  // namespace sb::haptics::hid

#include <chrono>
#include <deque>
#include <mutex>
#include <thread>

#include "haptics/hid/hid_device.h"

namespace sb::haptics::hid {
namespace {

// Reports queued by the test; writes captured; "gone" makes reads fail like an unplugged device.
class FakeSource final : public ReportSource {
 public:
  struct Shared {
    std::mutex m;
    std::deque<std::vector<std::uint8_t>> in;
    std::vector<std::vector<std::uint8_t>> out;
    bool gone = false;
  };
  explicit FakeSource(std::shared_ptr<Shared> s) : s_(std::move(s)) {}
  int read_report(std::uint8_t* buf, std::size_t size, int timeout_ms) override {
    {
      std::lock_guard<std::mutex> lock(s_->m);
      if (s_->gone) {
        return -1;
      }
      if (!s_->in.empty()) {
        const auto r = s_->in.front();
        s_->in.pop_front();
        const std::size_t n = std::min(size, r.size());
        std::memcpy(buf, r.data(), n);
        return static_cast<int>(n);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
    return 0;
  }
  int write_report(const std::uint8_t* buf, std::size_t size) override {
    std::lock_guard<std::mutex> lock(s_->m);
    s_->out.emplace_back(buf, buf + size);
    return static_cast<int>(size);
  }

 private:
  std::shared_ptr<Shared> s_;
};

template <class P>
bool eventually(P&& p) {
  for (int i = 0; i < 300; ++i) {
    if (p()) {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

TEST(HidMappedDevice, TurnsReportsIntoSamplesAndForcesIntoReports) {
  auto shared = std::make_shared<FakeSource::Shared>();
  SteadyClock clock;
  HidMappedDevice dev(clock, glove_map(), std::make_unique<FakeSource>(shared));
  {
    std::lock_guard<std::mutex> lock(shared->m);
    shared->in.push_back({9, 1, 2, 3});                 // wrong id and short: rejected
    std::vector<std::uint8_t> good(16, 0);
    good[0] = 1;
    good[1] = 100;
    good[8] = 1;
    shared->in.push_back(good);
  }
  GloveSample g;
  ASSERT_TRUE(eventually([&] { return dev.glove().read(g); }));
  EXPECT_NEAR(g.angles_rad[kIndexPip], 1.0, 1e-12);
  TrackerSample t;
  ASSERT_TRUE(dev.tracker().read(t));
  EXPECT_DOUBLE_EQ(dev.tracker().capabilities().workspace_m.max().x(), 32.767);
  ButtonSample b;
  ASSERT_TRUE(dev.buttons().read(b));
  EXPECT_EQ(b.pressed, 1U << 3);
  EXPECT_EQ(dev.stats().rejected, 1U);
  FingerForces pull{};
  pull[1] = 10.0;
  ASSERT_TRUE(dev.finger_force().write(pull, 0));
  // (A zero-force report goes out first, when the device starts.)
  ASSERT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> lock(shared->m);
    return !shared->out.empty() && shared->out.back()[1] == 255;
  }));
  {
    std::lock_guard<std::mutex> lock(shared->m);
    ASSERT_EQ(shared->out.back().size(), 6U);
    EXPECT_EQ(shared->out.back()[0], 2);
    EXPECT_EQ(shared->out.back()[1], 255);
  }
  // A wrist command the map cannot carry (its i16 field holds +-327 N): zero goes out instead of
  // the last force staying on, and the next write fails so that the loop's guard trips.
  ASSERT_TRUE(dev.wrist_force().write(Eigen::Vector3d(0, 0, 500.0), 0));
  ASSERT_TRUE(eventually([&] { return dev.stats().outputs_refused == 1U; }));
  {
    std::lock_guard<std::mutex> lock(shared->m);
    EXPECT_EQ(shared->out.back()[1], 0);  // the finger pull too
    EXPECT_EQ(shared->out.back()[2], 0);
    EXPECT_EQ(shared->out.back()[3], 0);
  }
  EXPECT_FALSE(dev.wrist_force().write(Eigen::Vector3d::Zero(), 0));
  EXPECT_FALSE(dev.finger_force().write(FingerForces{}, 0));
  EXPECT_TRUE(dev.wrist_force().write(Eigen::Vector3d::Zero(), 0));
  EXPECT_DOUBLE_EQ(dev.wrist_force().capabilities().max_force_n, kCyberForceWristRatingN);
  {
    std::lock_guard<std::mutex> lock(shared->m);
    shared->gone = true;
  }
  ASSERT_TRUE(eventually([&] { return !dev.connected(); }));
  EXPECT_FALSE(dev.glove().read(g));
  EXPECT_FALSE(dev.finger_force().write(pull, 0));
  EXPECT_DOUBLE_EQ(dev.finger_force().capabilities().max_force_n, 10.0);
  EXPECT_THROW(HidMappedDevice(clock, glove_map(), nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace sb::haptics::hid

#include "haptics/hid/hid_device.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include <hidapi.h>

namespace sb::haptics::hid {
namespace {

class HidapiSource final : public ReportSource {
 public:
  explicit HidapiSource(hid_device* d) : d_(d) {}
  ~HidapiSource() override {
    hid_close(d_);
    hid_exit();
  }
  int read_report(std::uint8_t* buf, std::size_t size, int timeout_ms) override {
    return hid_read_timeout(d_, buf, size, timeout_ms);
  }
  int write_report(const std::uint8_t* buf, std::size_t size) override { return hid_write(d_, buf, size); }

 private:
  hid_device* d_;
};

// TrackerSample holds an Eigen transform (not trivially copyable): the SeqLock carries words.
struct TrackerWords {
  std::int64_t t_ns = 0;
  std::uint64_t sequence = 0;
  std::array<double, 16> m{};
  bool valid = false;
};

struct Pulls {
  FingerForces fingers_n{};
  std::array<double, 3> wrist_n{};
};

}  // namespace

std::unique_ptr<ReportSource> open_hidapi_source(const HidDeviceMap& map) {
  if (hid_init() != 0) {
    return nullptr;
  }
  hid_device* d = hid_open(map.vendor_id, map.product_id, nullptr);
  if (d == nullptr) {
    hid_exit();
    return nullptr;
  }
  return std::make_unique<HidapiSource>(d);
}

class HidMappedDevice::Impl {
 public:
  template <class Base>
  class Dev;

  Impl(HidMappedDevice* owner, Clock& clock, HidDeviceMap map, std::unique_ptr<ReportSource> src)
      : owner_(owner), clock_(clock), map_(std::move(map)), source_(std::move(src)) {
    const std::string n = map_.name;
    glove_caps_ = {.name = n + ".glove", .kind = DeviceKind::kGlove, .dof_sensed = kGloveAngles};
    tracker_caps_ = {.name = n + ".tracker",
                     .kind = DeviceKind::kTracker,
                     .dof_sensed = 6,
                     .workspace_m = tracker_workspace(map_)};
    buttons_caps_ = {.name = n + ".buttons", .kind = DeviceKind::kButtons, .dof_sensed = kMaxButtons};
    // The rating as far as the map says: the largest force every field of the kind can carry
    // (both ways for the wrist's components), so that nothing the guard lets through is refused
    // by a field; at most the CyberForce's and CyberGrasp's ratings.
    double finger_max = std::numeric_limits<double>::infinity();
    double wrist_max = std::numeric_limits<double>::infinity();
    bool fingers = false;
    bool wrist = false;
    for (const HidField& f : map_.outputs) {
      double lo = 0.0;
      double hi = 0.0;
      field_value_range(f, lo, hi);
      if (f.meaning == Meaning::kFingerPull) {
        fingers = true;
        finger_max = std::min(finger_max, hi);
      } else {
        wrist = true;
        wrist_max = std::min({wrist_max, -lo, hi});
      }
    }
    finger_caps_ = {
        .name = n + ".finger_force",
        .kind = DeviceKind::kFingerForce,
        .dof_actuated = kFingers,
        .max_force_n = fingers ? std::clamp(finger_max, 0.0, kCyberGraspFingerRatingN) : 0.0};
    wrist_caps_ = {
        .name = n + ".wrist_force",
        .kind = DeviceKind::kWristForce,
        .dof_actuated = 3,
        .max_force_n = wrist ? std::clamp(wrist_max, 0.0, kCyberForceWristRatingN) : 0.0};
    thread_ = std::thread([this] { run(); });
  }
  ~Impl() {
    stop_.store(true);
    thread_.join();
  }

  void run() {
    std::vector<std::uint8_t> in(std::max<std::size_t>(map_.input_report_bytes, 64));
    std::vector<std::uint8_t> out(map_.output_report_bytes);
    std::uint64_t sent = 0;
    while (!stop_.load()) {
      const int n = source_->read_report(in.data(), in.size(), 10);
      if (n < 0) {
        owner_->connected_.store(false, std::memory_order_release);
        return;  // the device is gone; a new HidMappedDevice reconnects
      }
      if (n > 0) {
        ++reports_;
        HidInput h;
        if (parse_input_report(map_, std::span<const std::uint8_t>(in.data(), static_cast<std::size_t>(n)), h) !=
            ReportStatus::kOk) {
          ++rejected_;
        } else {
          const std::int64_t now = clock_.now_ns();
          ++sequence_;
          if (h.has_glove) {
            GloveSample g{now, sequence_, h.angles_rad, h.raw, true};
            glove_.store(g);
          }
          if (h.has_pose) {
            TrackerWords t{now, sequence_, {}, true};
            Eigen::Map<Eigen::Matrix4d>(t.m.data()) = h.T_ref_tracker.matrix();
            tracker_.store(t);
          }
          ButtonSample b{now, sequence_, h.buttons, h.axis_x, h.axis_y, true};
          buttons_.store(b);
        }
      }
      if (!map_.outputs.empty() && command_.version() != sent) {
        sent = command_.version();
        const Pulls p = command_.load();
        if (!build_output_report(map_, p.fingers_n,
                                 Eigen::Vector3d(p.wrist_n[0], p.wrist_n[1], p.wrist_n[2]), out)) {
          // A command the map cannot carry: never leave the last force on. Zero goes out instead
          // (every output field carries it, validate_hid_map) and the next write() fails, so the
          // loop's guard trips.
          ++outputs_refused_;
          refused_wrist_.store(true, std::memory_order_release);
          refused_fingers_.store(true, std::memory_order_release);
          build_output_report(map_, FingerForces{}, Eigen::Vector3d::Zero(), out);
        }
        if (source_->write_report(out.data(), out.size()) < 0) {
          owner_->connected_.store(false, std::memory_order_release);
          return;
        }
        ++outputs_sent_;
      }
    }
    // Stopping: zero force is the last thing the device is told.
    if (!map_.outputs.empty() &&
        build_output_report(map_, FingerForces{}, Eigen::Vector3d::Zero(), out)) {
      source_->write_report(out.data(), out.size());
    }
  }
  // A report was refused since the last write of the wrist / of the fingers (that write()
  // then fails once: both actuators' guards trip, as both were sent zero).
  bool take_wrist_refusal() noexcept {
    return refused_wrist_.exchange(false, std::memory_order_acq_rel);
  }
  bool take_finger_refusal() noexcept {
    return refused_fingers_.exchange(false, std::memory_order_acq_rel);
  }

  HidMappedDevice* owner_;
  Clock& clock_;
  HidDeviceMap map_;
  std::unique_ptr<ReportSource> source_;
  DeviceCapabilities glove_caps_, tracker_caps_, buttons_caps_, finger_caps_, wrist_caps_;
  SeqLock<GloveSample> glove_;
  SeqLock<TrackerWords> tracker_;
  SeqLock<ButtonSample> buttons_;
  SeqLock<Pulls> command_;
  Pulls pulls_{};  // loop thread: the last command, so finger and wrist writes combine
  std::uint64_t sequence_ = 0;
  std::atomic<std::uint64_t> reports_{0}, rejected_{0}, outputs_sent_{0}, outputs_refused_{0};
  std::atomic<bool> stop_{false};
  std::atomic<bool> refused_wrist_{false};
  std::atomic<bool> refused_fingers_{false};
  std::thread thread_;
};

namespace {

template <class Sample, class Base>
bool read_lock(const SeqLock<Sample>& lock, bool connected, Sample& out) noexcept {
  Sample s;
  if (!connected || !lock.try_read(s) || s.sequence == 0) {
    return false;
  }
  out = s;
  return true;
}

}  // namespace

class GloveDev final : public Glove {
 public:
  explicit GloveDev(HidMappedDevice::Impl* m) : m_(m) {}
  const DeviceCapabilities& capabilities() const noexcept override { return m_->glove_caps_; }
  bool read(GloveSample& out) noexcept override {
    return read_lock<GloveSample, Glove>(m_->glove_, m_->owner_->connected(), out);
  }
  bool connected() const noexcept override { return m_->owner_->connected(); }

 private:
  HidMappedDevice::Impl* m_;
};

class TrackerDev final : public Tracker {
 public:
  explicit TrackerDev(HidMappedDevice::Impl* m) : m_(m) {}
  const DeviceCapabilities& capabilities() const noexcept override { return m_->tracker_caps_; }
  bool read(TrackerSample& out) noexcept override {
    TrackerWords w;
    if (!read_lock<TrackerWords, Tracker>(m_->tracker_, m_->owner_->connected(), w)) {
      return false;
    }
    out.t_ns = w.t_ns;
    out.sequence = w.sequence;
    out.valid = w.valid;
    out.T_ref_tracker.matrix() = Eigen::Map<const Eigen::Matrix4d>(w.m.data());
    return true;
  }
  bool connected() const noexcept override { return m_->owner_->connected(); }

 private:
  HidMappedDevice::Impl* m_;
};

class ButtonsDev final : public Buttons {
 public:
  explicit ButtonsDev(HidMappedDevice::Impl* m) : m_(m) {}
  const DeviceCapabilities& capabilities() const noexcept override { return m_->buttons_caps_; }
  bool read(ButtonSample& out) noexcept override {
    return read_lock<ButtonSample, Buttons>(m_->buttons_, m_->owner_->connected(), out);
  }
  bool connected() const noexcept override { return m_->owner_->connected(); }

 private:
  HidMappedDevice::Impl* m_;
};

class FingerDev final : public FingerForceActuators {
 public:
  explicit FingerDev(HidMappedDevice::Impl* m) : m_(m) {}
  const DeviceCapabilities& capabilities() const noexcept override { return m_->finger_caps_; }
  bool write(const FingerForces& f, std::int64_t) noexcept override {
    for (double v : f) {
      if (!std::isfinite(v)) {
        return false;
      }
    }
    if (!m_->owner_->connected() || m_->take_finger_refusal()) {
      return false;
    }
    m_->pulls_.fingers_n = f;
    m_->command_.store(m_->pulls_);
    return true;
  }
  bool connected() const noexcept override { return m_->owner_->connected(); }

 private:
  HidMappedDevice::Impl* m_;
};

class WristDev final : public WristForceActuator {
 public:
  explicit WristDev(HidMappedDevice::Impl* m) : m_(m) {}
  const DeviceCapabilities& capabilities() const noexcept override { return m_->wrist_caps_; }
  bool write(const Eigen::Vector3d& f, std::int64_t) noexcept override {
    if (!f.allFinite() || !m_->owner_->connected() || m_->take_wrist_refusal()) {
      return false;
    }
    m_->pulls_.wrist_n = {f.x(), f.y(), f.z()};
    m_->command_.store(m_->pulls_);
    return true;
  }
  bool connected() const noexcept override { return m_->owner_->connected(); }

 private:
  HidMappedDevice::Impl* m_;
};

struct HidDevices {
  GloveDev glove;
  TrackerDev tracker;
  ButtonsDev buttons;
  FingerDev fingers;
  WristDev wrist;
};

HidMappedDevice::HidMappedDevice(Clock& clock, HidDeviceMap map, std::unique_ptr<ReportSource> source) {
  validate_hid_map(map);
  if (!source) {
    throw std::invalid_argument("hid device " + map.name + ": no report source (device not attached)");
  }
  impl_ = std::make_unique<Impl>(this, clock, std::move(map), std::move(source));
  devices_ = std::make_unique<HidDevices>(HidDevices{GloveDev(impl_.get()), TrackerDev(impl_.get()),
                                                     ButtonsDev(impl_.get()), FingerDev(impl_.get()),
                                                     WristDev(impl_.get())});
}

HidMappedDevice::~HidMappedDevice() = default;
Glove& HidMappedDevice::glove() noexcept { return devices_->glove; }
Tracker& HidMappedDevice::tracker() noexcept { return devices_->tracker; }
Buttons& HidMappedDevice::buttons() noexcept { return devices_->buttons; }
FingerForceActuators& HidMappedDevice::finger_force() noexcept { return devices_->fingers; }
WristForceActuator& HidMappedDevice::wrist_force() noexcept { return devices_->wrist; }

HidDeviceStats HidMappedDevice::stats() const noexcept {
  return {impl_->reports_.load(), impl_->rejected_.load(), impl_->outputs_sent_.load(),
          impl_->outputs_refused_.load()};
}

}  // namespace sb::haptics::hid

#include "haptics/recording/recording.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>

#include "haptics/force_guard.h"

namespace sb::haptics::recording {

static_assert(std::endian::native == std::endian::little,
              "recordings are little-endian; this code copies host words");

namespace {

constexpr const char* kSlotNames[kSlotCount] = {
    "left.wrist",       "right.wrist",       "left.glove",        "right.glove",
    "left.buttons",     "right.buttons",     "left.wrist_force",  "right.wrist_force",
    "left.finger_force", "right.finger_force", "head"};

constexpr std::size_t kRecordHeaderBytes = 1 + 1 + 2 + 8;

std::size_t payload_bytes(RecordType t) {
  switch (t) {
    case RecordType::kTracker: return 8 + 8 + 1 + 12 * 8;
    case RecordType::kGlove: return 8 + 8 + 1 + 2 * kGloveAngles * 8;
    case RecordType::kButtons: return 8 + 8 + 1 + 4 + 2 * 8;
    case RecordType::kWristForce: return 3 * 8 + 1;
    case RecordType::kFingerForce: return kFingers * 8 + 1;
    case RecordType::kConnection: return 1;
    case RecordType::kStall: return 8;
  }
  return 0;
}

// Writes into a fixed buffer; never allocates.
class Writer {
 public:
  Writer(std::uint8_t* p) : p_(p) {}
  template <class T>
  void put(const T& v) noexcept {
    std::memcpy(p_, &v, sizeof(T));
    p_ += sizeof(T);
  }
  void put_pose(const Eigen::Isometry3d& T) noexcept {
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) {
        put(T.linear()(r, c));
      }
    }
    for (int r = 0; r < 3; ++r) {
      put(T.translation()(r));
    }
  }

 private:
  std::uint8_t* p_;
};

class Reader {
 public:
  // `base`: the file offset of data[0] (messages give file offsets).
  Reader(const std::uint8_t* data, std::size_t size, std::string file, std::size_t base = 0)
      : data_(data), size_(size), file_(std::move(file)), base_(base) {}
  template <class T>
  T get(const char* field) {
    field_pos_ = pos_;
    if (pos_ + sizeof(T) > size_) {
      fail(field, "end of file", "more bytes");
    }
    T v;
    std::memcpy(&v, data_ + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  // A flag byte: 0 or 1.
  bool flag(const char* field) {
    const auto b = get<std::uint8_t>(field);
    if (b > 1) {
      fail(field, std::to_string(b), "0 or 1");
    }
    return b == 1;
  }
  Eigen::Isometry3d get_pose() {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) {
        T.linear()(r, c) = get<double>("pose");
      }
    }
    for (int r = 0; r < 3; ++r) {
      T.translation()(r) = get<double>("pose");
    }
    return T;
  }
  // At the file offset where the last field read begins.
  [[noreturn]] void fail(const std::string& field, const std::string& value,
                         const std::string& expected) const {
    fail_at(field_pos_, field, value, expected);
  }
  // At offset `pos` of the data.
  [[noreturn]] void fail_at(std::size_t pos, const std::string& field, const std::string& value,
                            const std::string& expected) const {
    throw std::invalid_argument(file_ + ": byte " + std::to_string(base_ + pos) + ": " + field +
                                " is " + value + ", expected " + expected);
  }
  std::size_t pos() const { return pos_; }
  std::size_t size() const { return size_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::size_t field_pos_ = 0;
  std::string file_;
  std::size_t base_;
};

// The device kind a slot holds (kSlotNames' order).
DeviceKind slot_kind(int slot) {
  switch (slot) {
    case kSlotLeftWrist:
    case kSlotRightWrist:
    case kSlotHead:
      return DeviceKind::kTracker;
    case kSlotLeftGlove:
    case kSlotRightGlove:
      return DeviceKind::kGlove;
    case kSlotLeftButtons:
    case kSlotRightButtons:
      return DeviceKind::kButtons;
    case kSlotLeftWristForce:
    case kSlotRightWristForce:
      return DeviceKind::kWristForce;
    default:
      return DeviceKind::kFingerForce;
  }
}

// The device kind whose samples or forces a record type carries; nullopt for connection and
// stall records, which any slot has.
std::optional<DeviceKind> record_kind(RecordType t) {
  switch (t) {
    case RecordType::kTracker:
      return DeviceKind::kTracker;
    case RecordType::kGlove:
      return DeviceKind::kGlove;
    case RecordType::kButtons:
      return DeviceKind::kButtons;
    case RecordType::kWristForce:
      return DeviceKind::kWristForce;
    case RecordType::kFingerForce:
      return DeviceKind::kFingerForce;
    default:
      return std::nullopt;
  }
}

const char* kind_name(DeviceKind k) {
  switch (k) {
    case DeviceKind::kTracker:
      return "tracker";
    case DeviceKind::kGlove:
      return "glove";
    case DeviceKind::kButtons:
      return "buttons";
    case DeviceKind::kWristForce:
      return "wrist force";
    default:
      return "finger force";
  }
}

bool valid_utf8(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t n = c < 0x80             ? 0
                          : (c & 0xE0) == 0xC0 ? 1
                          : (c & 0xF0) == 0xE0 ? 2
                          : (c & 0xF8) == 0xF0 ? 3
                                               : 4;
    if (n == 4 || (n > 0 && i + n >= s.size())) {
      return false;
    }
    for (std::size_t k = 1; k <= n; ++k) {
      if ((static_cast<unsigned char>(s[i + k]) & 0xC0) != 0x80) {
        return false;
      }
    }
    i += n + 1;
  }
  return true;
}

Record decode_one(Reader& r) {
  Record rec;
  const std::size_t start = r.pos();
  const auto type = r.get<std::uint8_t>("record type");
  if (type < 1 || type > 7) {
    r.fail("record type", std::to_string(type), "1..7");
  }
  rec.type = static_cast<RecordType>(type);
  rec.slot = r.get<std::uint8_t>("record slot");
  if (rec.slot >= kSlotCount) {
    r.fail("record slot", std::to_string(rec.slot), "0..10");
  }
  const auto len = r.get<std::uint16_t>("payload length");
  if (len != payload_bytes(rec.type)) {
    r.fail("payload length", std::to_string(len), std::to_string(payload_bytes(rec.type)));
  }
  if (const auto kind = record_kind(rec.type); kind && *kind != slot_kind(rec.slot)) {
    r.fail_at(start, "record type",
              std::to_string(type) + " (" + kind_name(*kind) + ") in slot " + kSlotNames[rec.slot],
              std::string("a record of the slot's kind, ") + kind_name(slot_kind(rec.slot)));
  }
  rec.t_ns = r.get<std::int64_t>("t_ns");
  switch (rec.type) {
    case RecordType::kTracker:
      rec.tracker.t_ns = r.get<std::int64_t>("sample t_ns");
      rec.tracker.sequence = r.get<std::uint64_t>("sequence");
      rec.tracker.valid = r.flag("valid");
      rec.tracker.T_ref_tracker = r.get_pose();
      break;
    case RecordType::kGlove:
      rec.glove.t_ns = r.get<std::int64_t>("sample t_ns");
      rec.glove.sequence = r.get<std::uint64_t>("sequence");
      rec.glove.valid = r.flag("valid");
      for (double& a : rec.glove.angles_rad) {
        a = r.get<double>("angle");
      }
      for (double& a : rec.glove.raw) {
        a = r.get<double>("raw");
      }
      break;
    case RecordType::kButtons:
      rec.buttons.t_ns = r.get<std::int64_t>("sample t_ns");
      rec.buttons.sequence = r.get<std::uint64_t>("sequence");
      rec.buttons.valid = r.flag("valid");
      rec.buttons.pressed = r.get<std::uint32_t>("pressed");
      rec.buttons.axis_x = r.get<double>("axis_x");
      rec.buttons.axis_y = r.get<double>("axis_y");
      break;
    case RecordType::kWristForce:
      for (int i = 0; i < 3; ++i) {
        rec.force_n[i] = r.get<double>("force_n");
      }
      rec.accepted = r.flag("accepted");
      break;
    case RecordType::kFingerForce:
      for (double& f : rec.fingers_n) {
        f = r.get<double>("finger force_n");
      }
      rec.accepted = r.flag("accepted");
      break;
    case RecordType::kConnection:
      rec.accepted = r.flag("connected");
      break;
    case RecordType::kStall: rec.until_ns = r.get<std::int64_t>("until_ns"); break;
  }
  return rec;
}

std::vector<Record> decode_all(const std::uint8_t* data, std::size_t size, const std::string& file,
                               std::uint64_t count, std::size_t base = 0) {
  Reader r(data, size, file, base);
  std::vector<Record> out;
  // (count is the file's word: no more records than its bytes can hold are reserved.)
  out.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(count, size / kRecordHeaderBytes)));
  while (r.pos() < r.size()) {
    out.push_back(decode_one(r));
  }
  return out;
}

}  // namespace

const char* slot_name(int slot) noexcept {
  return slot >= 0 && slot < kSlotCount ? kSlotNames[slot] : "";
}

// ------------------------------------------------------------------------------------------
// Recording.

class RecordingSession::Impl {
 public:
  Impl(Clock& clock, std::size_t capacity) : clock_(clock) { buffer_.resize(capacity); }

  std::uint8_t* begin_record(RecordType t, int slot, std::int64_t t_ns) noexcept {
    const std::size_t need = kRecordHeaderBytes + payload_bytes(t);
    if (used_ + need > buffer_.size()) {
      ++dropped_;
      return nullptr;
    }
    std::uint8_t* p = buffer_.data() + used_;
    used_ += need;
    ++count_;
    Writer w(p);
    w.put(static_cast<std::uint8_t>(t));
    w.put(static_cast<std::uint8_t>(slot));
    w.put(static_cast<std::uint16_t>(payload_bytes(t)));
    w.put(t_ns);
    return p + kRecordHeaderBytes;
  }

  void connection(int slot, bool c, bool& have, bool& last) noexcept {
    if (!have || c != last) {
      have = true;
      last = c;
      if (std::uint8_t* p = begin_record(RecordType::kConnection, slot, clock_.now_ns())) {
        Writer(p).put(static_cast<std::uint8_t>(c ? 1 : 0));
      }
    }
  }

  void stall(int slot, std::int64_t t0, std::int64_t t1) noexcept {
    if (t1 != t0) {
      if (std::uint8_t* p = begin_record(RecordType::kStall, slot, t0)) {
        Writer(p).put(t1);
      }
    }
  }

  struct SlotState {
    bool have_conn = false;
    bool conn = false;
    bool have_seq = false;
    std::uint64_t seq = 0;
  };

  // What each record type writes after the common fields. Sensing records start with the
  // sample's time, sequence and validity; force records end with whether the device took it.
  static void put_tracker(Writer& w, const TrackerSample& s) noexcept { w.put_pose(s.T_ref_tracker); }
  static void put_glove(Writer& w, const GloveSample& s) noexcept {
    for (double a : s.angles_rad) {
      w.put(a);
    }
    for (double a : s.raw) {
      w.put(a);
    }
  }
  static void put_buttons(Writer& w, const ButtonSample& s) noexcept {
    w.put(s.pressed);
    w.put(s.axis_x);
    w.put(s.axis_y);
  }
  static void put_wrist_force(Writer& w, const Eigen::Vector3d& f) noexcept {
    for (int i = 0; i < 3; ++i) {
      w.put(f[i]);
    }
  }
  static void put_finger_forces(Writer& w, const FingerForces& f) noexcept {
    for (double v : f) {
      w.put(v);
    }
  }

  // A recorded device passes every call through to the live one and records its connection
  // changes; the recorded devices differ only in the interface, the value type and its payload.
  template <class Base>
  class RecDevice : public Base {
   public:
    RecDevice(Impl* m, Base* inner, int slot) : m_(m), inner_(inner), slot_(slot) {}
    const DeviceCapabilities& capabilities() const noexcept override { return inner_->capabilities(); }
    bool connected() const noexcept override {
      const bool c = inner_->connected();
      m_->connection(slot_, c, st_.have_conn, st_.conn);
      return c;
    }

   protected:
    Impl* m_;
    Base* inner_;
    int slot_;
    mutable SlotState st_;
  };

  // A sensing device: the time the read took (a stall when the clock moved), and each new
  // sample (by sequence number) once.
  template <class Base, class Sample, RecordType kType, void (*kPut)(Writer&, const Sample&) noexcept>
  class RecReader final : public RecDevice<Base> {
   public:
    using RecDevice<Base>::RecDevice;
    bool read(Sample& out) noexcept override {
      Impl* m = this->m_;
      SlotState& st = this->st_;
      const std::int64_t t0 = m->clock_.now_ns();
      const bool got = this->inner_->read(out);
      const std::int64_t t1 = m->clock_.now_ns();
      m->stall(this->slot_, t0, t1);
      m->connection(this->slot_, this->inner_->connected(), st.have_conn, st.conn);
      if (got && (!st.have_seq || out.sequence != st.seq)) {
        st.have_seq = true;
        st.seq = out.sequence;
        if (std::uint8_t* p = m->begin_record(kType, this->slot_, t1)) {
          Writer w(p);
          w.put(out.t_ns);
          w.put(out.sequence);
          w.put(static_cast<std::uint8_t>(out.valid ? 1 : 0));
          kPut(w, out);
        }
      }
      return got;
    }
  };

  // A force actuator: every command written and whether the device took it.
  template <class Base, class Value, RecordType kType, void (*kPut)(Writer&, const Value&) noexcept>
  class RecWriter final : public RecDevice<Base> {
   public:
    using RecDevice<Base>::RecDevice;
    bool write(const Value& v, std::int64_t t_ns) noexcept override {
      Impl* m = this->m_;
      const bool ok = this->inner_->write(v, t_ns);
      if (std::uint8_t* p = m->begin_record(kType, this->slot_, m->clock_.now_ns())) {
        Writer w(p);
        kPut(w, v);
        w.put(static_cast<std::uint8_t>(ok ? 1 : 0));
      }
      return ok;
    }
  };

  using RecTracker = RecReader<Tracker, TrackerSample, RecordType::kTracker, &Impl::put_tracker>;
  using RecGlove = RecReader<Glove, GloveSample, RecordType::kGlove, &Impl::put_glove>;
  using RecButtons = RecReader<Buttons, ButtonSample, RecordType::kButtons, &Impl::put_buttons>;
  using RecWrist = RecWriter<WristForceActuator, Eigen::Vector3d, RecordType::kWristForce,
                             &Impl::put_wrist_force>;
  using RecFingers = RecWriter<FingerForceActuators, FingerForces, RecordType::kFingerForce,
                               &Impl::put_finger_forces>;

  Clock& clock_;
  std::vector<std::uint8_t> buffer_;
  std::size_t used_ = 0;
  std::uint64_t count_ = 0;
  std::uint64_t dropped_ = 0;
  std::array<bool, kSlotCount> present_{};
  std::array<DeviceCapabilities, kSlotCount> caps_{};
  std::vector<std::unique_ptr<Tracker>> trackers_;
  std::vector<std::unique_ptr<Glove>> gloves_;
  std::vector<std::unique_ptr<Buttons>> buttons_;
  std::vector<std::unique_ptr<WristForceActuator>> wrists_;
  std::vector<std::unique_ptr<FingerForceActuators>> fingers_;
  WorkstationDevices wrapped_{};
};

RecordingSession::RecordingSession(Clock& clock, const WorkstationDevices& live,
                                   std::size_t capacity_bytes)
    : impl_(std::make_unique<Impl>(clock, capacity_bytes)) {
  Impl& m = *impl_;
  auto note = [&m](int slot, const DeviceCapabilities& c) {
    m.present_[slot] = true;
    m.caps_[slot] = c;
  };
  for (int h = 0; h < kHands; ++h) {
    const HandDevices& d = live.hands[h];
    HandDevices& w = m.wrapped_.hands[h];
    const int side = h == kLeftHand ? 0 : 1;
    if (d.wrist) {
      note(kSlotLeftWrist + side, d.wrist->capabilities());
      m.trackers_.push_back(std::make_unique<Impl::RecTracker>(&m, d.wrist, kSlotLeftWrist + side));
      w.wrist = m.trackers_.back().get();
    }
    if (d.glove) {
      note(kSlotLeftGlove + side, d.glove->capabilities());
      m.gloves_.push_back(std::make_unique<Impl::RecGlove>(&m, d.glove, kSlotLeftGlove + side));
      w.glove = m.gloves_.back().get();
    }
    if (d.buttons) {
      note(kSlotLeftButtons + side, d.buttons->capabilities());
      m.buttons_.push_back(std::make_unique<Impl::RecButtons>(&m, d.buttons, kSlotLeftButtons + side));
      w.buttons = m.buttons_.back().get();
    }
    if (d.wrist_force) {
      note(kSlotLeftWristForce + side, d.wrist_force->capabilities());
      m.wrists_.push_back(std::make_unique<Impl::RecWrist>(&m, d.wrist_force, kSlotLeftWristForce + side));
      w.wrist_force = m.wrists_.back().get();
    }
    if (d.finger_force) {
      note(kSlotLeftFingerForce + side, d.finger_force->capabilities());
      m.fingers_.push_back(
          std::make_unique<Impl::RecFingers>(&m, d.finger_force, kSlotLeftFingerForce + side));
      w.finger_force = m.fingers_.back().get();
    }
  }
  if (live.head) {
    note(kSlotHead, live.head->capabilities());
    m.trackers_.push_back(std::make_unique<Impl::RecTracker>(&m, live.head, kSlotHead));
    m.wrapped_.head = m.trackers_.back().get();
  }
}

RecordingSession::~RecordingSession() = default;
WorkstationDevices RecordingSession::devices() noexcept { return impl_->wrapped_; }
std::uint64_t RecordingSession::dropped_records() const noexcept { return impl_->dropped_; }
std::size_t RecordingSession::bytes() const noexcept { return impl_->used_; }

Recording RecordingSession::recording() const {
  Recording r;
  r.present = impl_->present_;
  r.capabilities = impl_->caps_;
  r.dropped_records = impl_->dropped_;
  r.records = decode_all(impl_->buffer_.data(), impl_->used_, "recording buffer", impl_->count_);
  return r;
}

// ------------------------------------------------------------------------------------------
// Files.

namespace {
// The file's header: magic, version, the slots' capabilities, dropped and record counts.
std::vector<std::uint8_t> file_header(const std::array<bool, kSlotCount>& present,
                                      const std::array<DeviceCapabilities, kSlotCount>& caps,
                                      std::uint64_t dropped, std::uint64_t count) {
  std::vector<std::uint8_t> out;
  auto put = [&out](const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    out.insert(out.end(), b, b + n);
  };
  auto put_v = [&put](const auto& v) { put(&v, sizeof(v)); };
  put(kRecordingMagic, 8);
  put_v(kRecordingVersion);
  put_v(static_cast<std::uint32_t>(kSlotCount));
  for (int s = 0; s < kSlotCount; ++s) {
    put_v(static_cast<std::uint8_t>(present[s] ? 1 : 0));
    if (!present[s]) {
      continue;
    }
    const DeviceCapabilities& c = caps[s];
    put_v(static_cast<std::uint8_t>(c.kind));
    put_v(static_cast<std::uint16_t>(c.name.size()));
    put(c.name.data(), c.name.size());
    put_v(c.sample_rate_hz);
    put_v(c.command_rate_hz);
    put_v(static_cast<std::int32_t>(c.dof_sensed));
    put_v(static_cast<std::int32_t>(c.dof_actuated));
    put_v(c.max_force_n);
    for (int i = 0; i < 3; ++i) {
      put_v(c.workspace_m.min()[i]);
    }
    for (int i = 0; i < 3; ++i) {
      put_v(c.workspace_m.max()[i]);
    }
  }
  put_v(dropped);
  put_v(count);
  return out;
}

// Writes header and body to path atomically (a temporary file, flushed, renamed).
void write_recording_file(const std::string& path, const std::vector<std::uint8_t>& header,
                          const std::uint8_t* body, std::size_t body_bytes) {
  const std::string tmp = path + ".tmp";
  {
    errno = 0;
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(header.data()),
            static_cast<std::streamsize>(header.size()));
    f.write(reinterpret_cast<const char*>(body), static_cast<std::streamsize>(body_bytes));
    f.close();
    if (f.fail()) {
      const int error = errno;
      std::error_code ec;
      std::filesystem::remove(tmp, ec);  // a partial file (a full disk) is not left behind
      throw std::runtime_error(tmp + ": cannot write the recording" +
                               (error != 0 ? std::string(" (") + std::strerror(error) + ")" : ""));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    throw std::runtime_error(path + ": cannot rename the recording into place: " + ec.message());
  }
}

}  // namespace

void save_recording(const Recording& rec, const std::string& path) {
  std::vector<std::uint8_t> out;
  auto put = [&out](const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    out.insert(out.end(), b, b + n);
  };
  std::vector<std::uint8_t> body(kRecordHeaderBytes + 512);
  for (const Record& r : rec.records) {
    Writer w(body.data());
    w.put(static_cast<std::uint8_t>(r.type));
    w.put(r.slot);
    w.put(static_cast<std::uint16_t>(payload_bytes(r.type)));
    w.put(r.t_ns);
    switch (r.type) {
      case RecordType::kTracker:
        w.put(r.tracker.t_ns);
        w.put(r.tracker.sequence);
        w.put(static_cast<std::uint8_t>(r.tracker.valid));
        w.put_pose(r.tracker.T_ref_tracker);
        break;
      case RecordType::kGlove:
        w.put(r.glove.t_ns);
        w.put(r.glove.sequence);
        w.put(static_cast<std::uint8_t>(r.glove.valid));
        for (double a : r.glove.angles_rad) {
          w.put(a);
        }
        for (double a : r.glove.raw) {
          w.put(a);
        }
        break;
      case RecordType::kButtons:
        w.put(r.buttons.t_ns);
        w.put(r.buttons.sequence);
        w.put(static_cast<std::uint8_t>(r.buttons.valid));
        w.put(r.buttons.pressed);
        w.put(r.buttons.axis_x);
        w.put(r.buttons.axis_y);
        break;
      case RecordType::kWristForce:
        for (int i = 0; i < 3; ++i) {
          w.put(r.force_n[i]);
        }
        w.put(static_cast<std::uint8_t>(r.accepted));
        break;
      case RecordType::kFingerForce:
        for (double f : r.fingers_n) {
          w.put(f);
        }
        w.put(static_cast<std::uint8_t>(r.accepted));
        break;
      case RecordType::kConnection: w.put(static_cast<std::uint8_t>(r.accepted)); break;
      case RecordType::kStall: w.put(r.until_ns); break;
    }
    put(body.data(), kRecordHeaderBytes + payload_bytes(r.type));
  }
  write_recording_file(path,
                       file_header(rec.present, rec.capabilities, rec.dropped_records,
                                   static_cast<std::uint64_t>(rec.records.size())),
                       out.data(), out.size());
}

void RecordingSession::save(const std::string& path) const {
  // The buffer holds the records as the file does: written as they are, not decoded.
  write_recording_file(path,
                       file_header(impl_->present_, impl_->caps_, impl_->dropped_, impl_->count_),
                       impl_->buffer_.data(), impl_->used_);
}

void RecordingSession::for_each(const std::function<void(const Record&)>& fn) const {
  Reader r(impl_->buffer_.data(), impl_->used_, "recording buffer");
  while (r.pos() < r.size()) {
    fn(decode_one(r));
  }
}

std::uint64_t RecordingSession::records() const noexcept {
  return impl_->count_;
}

Recording load_recording(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw std::invalid_argument(
        path +
        (std::filesystem::is_directory(path, ec) ? ": is a folder, not a file" : ": no such file") +
        "; expected a sculptbench recording (docs/recording-format.md)");
  }
  std::ifstream f(path, std::ios::binary);
  if (!f) {
    throw std::runtime_error(path + ": cannot open the recording");
  }
  const std::vector<std::uint8_t> data((std::istreambuf_iterator<char>(f)),
                                       std::istreambuf_iterator<char>());
  Reader r(data.data(), data.size(), path);
  char magic[8];
  for (char& c : magic) {
    c = static_cast<char>(r.get<std::uint8_t>("magic"));
  }
  if (std::memcmp(magic, kRecordingMagic, 8) != 0) {
    r.fail("magic", "other bytes", "\"SBREC\\r\\n\\x1a\" (a sculptbench recording)");
  }
  Recording rec;
  rec.version = r.get<std::uint32_t>("version");
  if (rec.version != kRecordingVersion) {
    r.fail("version", std::to_string(rec.version), "1");
  }
  const auto slots = r.get<std::uint32_t>("slot count");
  if (slots != kSlotCount) {
    r.fail("slot count", std::to_string(slots), std::to_string(kSlotCount));
  }
  for (int s = 0; s < kSlotCount; ++s) {
    const auto present = r.get<std::uint8_t>("slot present");
    if (present > 1) {
      r.fail("slot present", std::to_string(present), "0 or 1");
    }
    rec.present[s] = present == 1;
    if (!rec.present[s]) {
      continue;
    }
    DeviceCapabilities& c = rec.capabilities[s];
    const auto kind = r.get<std::uint8_t>("device kind");
    if (kind > 4) {
      r.fail("device kind", std::to_string(kind), "0..4");
    }
    c.kind = static_cast<DeviceKind>(kind);
    if (c.kind != slot_kind(s)) {
      r.fail("device kind",
             std::to_string(kind) + " (" + kind_name(c.kind) + ") in slot " + kSlotNames[s],
             std::string("the slot's kind, ") + kind_name(slot_kind(s)));
    }
    const auto len = r.get<std::uint16_t>("name length");
    for (int i = 0; i < len; ++i) {
      c.name.push_back(static_cast<char>(r.get<std::uint8_t>("name")));
    }
    if (!valid_utf8(c.name)) {
      r.fail("name", "not UTF-8", "a UTF-8 device name");
    }
    const auto rate = [&r](const char* field) {
      const double v = r.get<double>(field);
      if (!(v >= 0.0 && v <= 1e6)) {
        char value[32];
        std::snprintf(value, sizeof value, "%g", v);
        r.fail(field, value, "a rate from 0 to 1e6 Hz");
      }
      return v;
    };
    c.sample_rate_hz = rate("sample_rate_hz");
    c.command_rate_hz = rate("command_rate_hz");
    const auto dof = [&r](const char* field) {
      const auto v = r.get<std::int32_t>(field);
      if (v < 0 || v > 64) {
        r.fail(field, std::to_string(v), "0..64");
      }
      return v;
    };
    c.dof_sensed = dof("dof_sensed");
    c.dof_actuated = dof("dof_actuated");
    c.max_force_n = r.get<double>("max_force_n");
    if (!(c.max_force_n >= 0.0) || !std::isfinite(c.max_force_n)) {
      r.fail("max_force_n", std::to_string(c.max_force_n), "a finite value >= 0");
    }
    // A replayed actuator's rating becomes its force guard's: within the hard caps, and not 0.
    const bool wrist = c.kind == DeviceKind::kWristForce;
    const bool finger = c.kind == DeviceKind::kFingerForce;
    const double cap = finger ? kMaxFingerRatingN : kMaxForceRatingN;
    if ((wrist || finger) && !(c.max_force_n > 0.0 && c.max_force_n <= cap)) {
      char expected[96];
      std::snprintf(expected, sizeof expected,
                    "%s rating above 0, at most %g N (the strongest supported)",
                    finger ? "a finger actuator's" : "a wrist actuator's", cap);
      char value[32];
      std::snprintf(value, sizeof value, "%.10g", c.max_force_n);
      r.fail("max_force_n", value, expected);
    }
    Eigen::Vector3d lo;
    Eigen::Vector3d hi;
    for (int i = 0; i < 3; ++i) {
      lo[i] = r.get<double>("workspace min");
      if (!std::isfinite(lo[i])) {
        r.fail("workspace min", "not finite", "finite metres");
      }
    }
    for (int i = 0; i < 3; ++i) {
      hi[i] = r.get<double>("workspace max");
      if (!(std::isfinite(hi[i]) && hi[i] >= lo[i])) {
        char value[32];
        std::snprintf(value, sizeof value, "%g", hi[i]);
        r.fail("workspace max", value, "finite metres, at least the workspace min");
      }
    }
    c.workspace_m = Eigen::AlignedBox3d(lo, hi);
  }
  rec.dropped_records = r.get<std::uint64_t>("dropped records");
  const auto count = r.get<std::uint64_t>("record count");
  const std::size_t body = r.pos();
  rec.records = decode_all(data.data() + body, data.size() - body, path, count, body);
  if (rec.records.size() != count) {
    r.fail("record count", std::to_string(count),
           std::to_string(rec.records.size()) + " (the records in the file)");
  }
  std::int64_t last = std::numeric_limits<std::int64_t>::min();
  for (std::size_t i = 0; i < rec.records.size(); ++i) {
    if (rec.records[i].t_ns < last) {
      throw std::invalid_argument(path + ": record " + std::to_string(i) + ": t_ns " +
                                  std::to_string(rec.records[i].t_ns) +
                                  " is earlier than the previous record's, expected time order");
    }
    last = rec.records[i].t_ns;
    if (!rec.present[rec.records[i].slot]) {
      throw std::invalid_argument(path + ": record " + std::to_string(i) + ": slot " +
                                  slot_name(rec.records[i].slot) +
                                  " is not among the recorded devices, expected a present slot");
    }
  }
  return rec;
}

// ------------------------------------------------------------------------------------------
// Replay.

class ReplaySession::Impl {
 public:
  struct Cursor {
    std::vector<std::size_t> index;  // records of this slot, in order
    std::size_t next = 0;
    bool connected = false;
    bool have_tracker = false;
    bool have_glove = false;
    bool have_buttons = false;
    TrackerSample tracker{};
    GloveSample glove{};
    ButtonSample buttons{};
  };

  Impl(Clock& clock, Recording rec) : clock_(clock), rec_(std::move(rec)) {
    for (std::size_t i = 0; i < rec_.records.size(); ++i) {
      cursors_[rec_.records[i].slot].index.push_back(i);
    }
  }

  // Applies every record of the slot up to the clock's time; a recorded stall blocks again.
  Cursor& advance(int slot) noexcept {
    Cursor& c = cursors_[slot];
    while (c.next < c.index.size()) {
      const Record& r = rec_.records[c.index[c.next]];
      if (r.t_ns > clock_.now_ns()) {
        break;
      }
      ++c.next;
      switch (r.type) {
        case RecordType::kStall: clock_.sleep_until_ns(r.until_ns); break;
        case RecordType::kConnection: c.connected = r.accepted; break;
        case RecordType::kTracker:
          c.tracker = r.tracker;
          c.have_tracker = true;
          break;
        case RecordType::kGlove:
          c.glove = r.glove;
          c.have_glove = true;
          break;
        case RecordType::kButtons:
          c.buttons = r.buttons;
          c.have_buttons = true;
          break;
        default: break;
      }
    }
    return c;
  }

  // Replayed sensing devices differ only in the interface, the sample type and which cursor
  // fields hold the newest sample.
  template <class Base, class Sample, Sample Cursor::*kSample, bool Cursor::*kHave>
  class RReader final : public Base {
   public:
    RReader(Impl* m, int slot) : m_(m), slot_(slot) {}
    const DeviceCapabilities& capabilities() const noexcept override { return m_->rec_.capabilities[slot_]; }
    bool read(Sample& out) noexcept override {
      Cursor& c = m_->advance(slot_);
      if (!c.connected || !(c.*kHave)) {
        return false;
      }
      out = c.*kSample;
      return true;
    }
    bool connected() const noexcept override { return m_->advance(slot_).connected; }

   private:
    Impl* m_;
    int slot_;
  };
  using RTracker = RReader<Tracker, TrackerSample, &Cursor::tracker, &Cursor::have_tracker>;
  using RGlove = RReader<Glove, GloveSample, &Cursor::glove, &Cursor::have_glove>;
  using RButtons = RReader<Buttons, ButtonSample, &Cursor::buttons, &Cursor::have_buttons>;

  class RWrist final : public WristForceActuator {
   public:
    RWrist(Impl* m, int slot) : m_(m), slot_(slot) {}
    const DeviceCapabilities& capabilities() const noexcept override { return m_->rec_.capabilities[slot_]; }
    bool write(const Eigen::Vector3d& f, std::int64_t) noexcept override {
      const bool ok = m_->advance(slot_).connected && f.allFinite();
      if (m_->written_.size() < m_->written_.capacity()) {
        Record r;
        r.type = RecordType::kWristForce;
        r.slot = static_cast<std::uint8_t>(slot_);
        r.t_ns = m_->clock_.now_ns();
        r.force_n = f;
        r.accepted = ok;
        m_->written_.push_back(r);
      }
      return ok;
    }
    bool connected() const noexcept override { return m_->advance(slot_).connected; }

   private:
    Impl* m_;
    int slot_;
  };

  class RFingers final : public FingerForceActuators {
   public:
    RFingers(Impl* m, int slot) : m_(m), slot_(slot) {}
    const DeviceCapabilities& capabilities() const noexcept override { return m_->rec_.capabilities[slot_]; }
    bool write(const FingerForces& f, std::int64_t) noexcept override {
      bool ok = m_->advance(slot_).connected;
      for (double v : f) {
        ok = ok && std::isfinite(v);
      }
      if (m_->written_.size() < m_->written_.capacity()) {
        Record r;
        r.type = RecordType::kFingerForce;
        r.slot = static_cast<std::uint8_t>(slot_);
        r.t_ns = m_->clock_.now_ns();
        r.fingers_n = f;
        r.accepted = ok;
        m_->written_.push_back(r);
      }
      return ok;
    }
    bool connected() const noexcept override { return m_->advance(slot_).connected; }

   private:
    Impl* m_;
    int slot_;
  };

  Clock& clock_;
  Recording rec_;
  std::array<Cursor, kSlotCount> cursors_{};
  std::vector<Record> written_;
  std::vector<std::unique_ptr<Tracker>> trackers_;
  std::vector<std::unique_ptr<Glove>> gloves_;
  std::vector<std::unique_ptr<Buttons>> buttons_;
  std::vector<std::unique_ptr<WristForceActuator>> wrists_;
  std::vector<std::unique_ptr<FingerForceActuators>> fingers_;
  WorkstationDevices devices_{};
};

ReplaySession::ReplaySession(Clock& clock, Recording recording)
    : impl_(std::make_unique<Impl>(clock, std::move(recording))) {
  Impl& m = *impl_;
  for (int h = 0; h < kHands; ++h) {
    const int side = h == kLeftHand ? 0 : 1;
    HandDevices& d = m.devices_.hands[h];
    if (m.rec_.present[kSlotLeftWrist + side]) {
      m.trackers_.push_back(std::make_unique<Impl::RTracker>(&m, kSlotLeftWrist + side));
      d.wrist = m.trackers_.back().get();
    }
    if (m.rec_.present[kSlotLeftGlove + side]) {
      m.gloves_.push_back(std::make_unique<Impl::RGlove>(&m, kSlotLeftGlove + side));
      d.glove = m.gloves_.back().get();
    }
    if (m.rec_.present[kSlotLeftButtons + side]) {
      m.buttons_.push_back(std::make_unique<Impl::RButtons>(&m, kSlotLeftButtons + side));
      d.buttons = m.buttons_.back().get();
    }
    if (m.rec_.present[kSlotLeftWristForce + side]) {
      m.wrists_.push_back(std::make_unique<Impl::RWrist>(&m, kSlotLeftWristForce + side));
      d.wrist_force = m.wrists_.back().get();
    }
    if (m.rec_.present[kSlotLeftFingerForce + side]) {
      m.fingers_.push_back(std::make_unique<Impl::RFingers>(&m, kSlotLeftFingerForce + side));
      d.finger_force = m.fingers_.back().get();
    }
  }
  if (m.rec_.present[kSlotHead]) {
    m.trackers_.push_back(std::make_unique<Impl::RTracker>(&m, kSlotHead));
    m.devices_.head = m.trackers_.back().get();
  }
  std::size_t forces = 0;
  for (const Record& r : m.rec_.records) {
    forces += (r.type == RecordType::kWristForce || r.type == RecordType::kFingerForce) ? 1 : 0;
  }
  m.written_.reserve(forces + 1024);
}

ReplaySession::~ReplaySession() = default;
WorkstationDevices ReplaySession::devices() noexcept { return impl_->devices_; }
const std::vector<Record>& ReplaySession::written() const noexcept { return impl_->written_; }
void ReplaySession::reserve_written(std::size_t n) { impl_->written_.reserve(n); }

}  // namespace sb::haptics::recording

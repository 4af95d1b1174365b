#include "haptics/hid/hid_map.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace sb::haptics::hid {
namespace {

constexpr const char* kTypeNames[] = {"u8", "i8", "u16le", "i16le", "u32le", "i32le", "f32le"};
constexpr const char* kMeaningNames[] = {"glove_angle", "position", "orientation", "button",
                                         "axis", "finger_pull", "wrist_force"};

double read_field(FieldType t, const std::uint8_t* p) noexcept {
  switch (t) {
    case FieldType::kU8: return p[0];
    case FieldType::kI8: return static_cast<std::int8_t>(p[0]);
    case FieldType::kU16Le: return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
    case FieldType::kI16Le: return static_cast<std::int16_t>(static_cast<std::uint16_t>(p[0] | (p[1] << 8)));
    case FieldType::kU32Le:
      return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
             (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
    case FieldType::kI32Le:
      return static_cast<std::int32_t>(static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                                       (static_cast<std::uint32_t>(p[2]) << 16) |
                                       (static_cast<std::uint32_t>(p[3]) << 24));
    case FieldType::kF32Le: {
      std::uint32_t bits = static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                           (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
      float f;
      std::memcpy(&f, &bits, 4);
      return f;
    }
  }
  return 0.0;
}

// The raw values a field type holds (a float: its finite range).
struct RawRange {
  double lo;
  double hi;
};
constexpr RawRange kRawRange[] = {{0, 255},          {-128, 127},
                                  {0, 65535},        {-32768, 32767},
                                  {0, 4294967295.0}, {-2147483648.0, 2147483647.0},
                                  {-3.4e38, 3.4e38}};

bool write_field(FieldType t, double v, std::uint8_t* p) noexcept {
  if (!std::isfinite(v)) {
    return false;
  }
  auto put = [p](std::uint32_t bits, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      p[i] = static_cast<std::uint8_t>((bits >> (8 * i)) & 0xff);
    }
  };
  if (t == FieldType::kF32Le) {
    const float f = static_cast<float>(v);
    std::uint32_t bits;
    std::memcpy(&bits, &f, 4);
    put(bits, 4);
    return true;
  }
  const double r = std::round(v);
  const RawRange& range = kRawRange[static_cast<int>(t)];
  if (r < range.lo || r > range.hi) {
    return false;
  }
  // Two's complement of the signed types, as the low bytes of an int64.
  put(static_cast<std::uint32_t>(static_cast<std::int64_t>(r)), field_type_bytes(t));
  return true;
}

int index_limit(Meaning m) noexcept {
  switch (m) {
    case Meaning::kGloveAngle: return kGloveAngles;
    case Meaning::kPosition: return 3;
    case Meaning::kOrientation: return 4;
    case Meaning::kButton: return kMaxButtons;
    case Meaning::kAxis: return 2;
    case Meaning::kFingerPull: return kFingers;
    case Meaning::kWristForce: return 3;
  }
  return 0;
}

}  // namespace

bool field_type_from_name(const std::string& name, FieldType& out) noexcept {
  for (int i = 0; i < 7; ++i) {
    if (name == kTypeNames[i]) {
      out = static_cast<FieldType>(i);
      return true;
    }
  }
  return false;
}

std::size_t field_type_bytes(FieldType t) noexcept {
  switch (t) {
    case FieldType::kU8: case FieldType::kI8: return 1;
    case FieldType::kU16Le: case FieldType::kI16Le: return 2;
    default: return 4;
  }
}

bool meaning_from_name(const std::string& name, Meaning& out) noexcept {
  for (int i = 0; i < 7; ++i) {
    if (name == kMeaningNames[i]) {
      out = static_cast<Meaning>(i);
      return true;
    }
  }
  return false;
}

const char* report_status_name(ReportStatus s) noexcept {
  switch (s) {
    case ReportStatus::kOk: return "ok";
    case ReportStatus::kWrongId: return "wrong_report_id";
    case ReportStatus::kTooShort: return "too_short";
    case ReportStatus::kNonFinite: return "non_finite";
    case ReportStatus::kBadOrientation: return "bad_orientation";
  }
  return "unknown";
}

void validate_hid_map(const HidDeviceMap& m) {
  auto fail = [&m](const std::string& field, const std::string& value, const std::string& expected) {
    throw std::invalid_argument("device map " + m.name + ": " + field + ": " + value + ": expected " + expected);
  };
  if (m.inputs.empty() && m.outputs.empty()) {
    fail("inputs/outputs", "none", "at least one field");
  }
  auto check = [&](const std::vector<HidField>& fields, const char* list, std::size_t bytes, bool output) {
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const HidField& f = fields[i];
      const std::string at = std::string(list) + "[" + std::to_string(i) + "]";
      if (f.byte_offset + field_type_bytes(f.type) > bytes) {
        fail(at + ".byte_offset", std::to_string(f.byte_offset),
             "a field inside the " + std::to_string(bytes) + "-byte report");
      }
      if (f.report_id != 0 && f.byte_offset == 0) {
        fail(at + ".byte_offset", "0", "> 0 (byte 0 holds the report id)");
      }
      if (f.index < 0 || f.index >= index_limit(f.meaning)) {
        fail(at + ".index", std::to_string(f.index), "0.." + std::to_string(index_limit(f.meaning) - 1));
      }
      const bool is_output = f.meaning == Meaning::kFingerPull || f.meaning == Meaning::kWristForce;
      if (is_output != output) {
        fail(at + ".meaning", kMeaningNames[static_cast<int>(f.meaning)],
             output ? "finger_pull or wrist_force" : "an input meaning");
      }
      if (!std::isfinite(f.scale) || !std::isfinite(f.offset) || (output && f.scale == 0.0)) {
        fail(at + ".scale", std::to_string(f.scale), "a finite, non-zero scale");
      }
      if (output) {
        // Zero force must be sendable (a fault and the end of a session send it), and a wrist
        // force both ways: otherwise a command the field cannot hold leaves the last force on.
        double lo = 0.0;
        double hi = 0.0;
        field_value_range(f, lo, hi);
        const bool wrist = f.meaning == Meaning::kWristForce;
        if (wrist ? !(lo < 0.0 && hi > 0.0) : !(lo <= 0.0 && hi > 0.0)) {
          char range[64];
          std::snprintf(range, sizeof range, " (forces %g..%g N)", lo, hi);
          fail(at + ".type", kTypeNames[static_cast<int>(f.type)] + std::string(range),
               wrist ? "a field that carries forces both ways: a signed type, or an offset "
                       "inside the raw range"
                     : "a field that carries zero and pulls above it");
        }
      }
    }
  };
  check(m.inputs, "inputs", m.input_report_bytes, false);
  check(m.outputs, "outputs", m.output_report_bytes, true);
  if (m.has_tracker_workspace) {
    for (int i = 0; i < 3; ++i) {
      const double lo = m.tracker_workspace_m.min()[i];
      const double hi = m.tracker_workspace_m.max()[i];
      // Named by the corner that is wrong: the max where it alone is out of bounds, else the min.
      const bool max_alone = std::abs(lo) <= kMaxWorkspaceM && !(std::abs(hi) <= kMaxWorkspaceM);
      const std::string at = std::string("tracker_workspace_m.") + (max_alone ? "max[" : "min[") +
                             std::to_string(i) + "]";
      if (!(std::abs(lo) <= kMaxWorkspaceM) || !(std::abs(hi) <= kMaxWorkspaceM) || !(lo <= hi)) {
        char value[64];
        if (max_alone) {
          std::snprintf(value, sizeof value, "%g", hi);
        } else {
          std::snprintf(value, sizeof value, "%g (max %g)", lo, hi);
        }
        fail(at, value,
             max_alone ? "finite, within +-1000 m" : "finite, at most the max, within +-1000 m");
      }
    }
  }
}

Eigen::AlignedBox3d tracker_workspace(const HidDeviceMap& m) {
  if (m.has_tracker_workspace) {
    return m.tracker_workspace_m;
  }
  Eigen::AlignedBox3d box(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  for (const HidField& f : m.inputs) {
    if (f.meaning == Meaning::kPosition && f.index >= 0 && f.index < 3) {
      double lo = 0.0;
      double hi = 0.0;
      field_value_range(f, lo, hi);
      box.min()[f.index] = std::min(box.min()[f.index], std::max(lo, -1e9));
      box.max()[f.index] = std::max(box.max()[f.index], std::min(hi, 1e9));
    }
  }
  return box;
}

ReportStatus parse_input_report(const HidDeviceMap& m, std::span<const std::uint8_t> r,
                                HidInput& out) noexcept {
  out = HidInput{};
  if (r.size() < m.input_report_bytes) {
    return ReportStatus::kTooShort;
  }
  if (!m.inputs.empty() && m.inputs.front().report_id != 0 && r[0] != m.inputs.front().report_id) {
    return ReportStatus::kWrongId;
  }
  double q[4] = {1.0, 0.0, 0.0, 0.0};
  bool has_q = false;
  for (const HidField& f : m.inputs) {
    const double v = read_field(f.type, r.data() + f.byte_offset) * f.scale + f.offset;
    if (!std::isfinite(v)) {
      return ReportStatus::kNonFinite;
    }
    switch (f.meaning) {
      case Meaning::kGloveAngle:
        out.has_glove = true;
        out.angles_rad[f.index] = v;
        out.raw[f.index] = read_field(f.type, r.data() + f.byte_offset);
        break;
      case Meaning::kPosition:
        out.has_pose = true;
        out.T_ref_tracker.translation()[f.index] = v;
        break;
      case Meaning::kOrientation:
        has_q = true;
        q[f.index] = v;
        break;
      case Meaning::kButton:
        if (v != 0.0) {
          out.buttons |= 1U << f.index;
        }
        break;
      case Meaning::kAxis: (f.index == 0 ? out.axis_x : out.axis_y) = std::clamp(v, -1.0, 1.0); break;
      default: break;
    }
  }
  if (has_q) {
    const Eigen::Quaterniond qq(q[0], q[1], q[2], q[3]);
    if (std::abs(qq.norm() - 1.0) > 0.05) {
      return ReportStatus::kBadOrientation;
    }
    out.has_pose = true;
    out.T_ref_tracker.linear() = qq.normalized().toRotationMatrix();
  }
  return ReportStatus::kOk;
}

void field_value_range(const HidField& f, double& lo, double& hi) noexcept {
  const RawRange& range = kRawRange[static_cast<int>(f.type)];
  const double a = f.offset + f.scale * range.lo;
  const double b = f.offset + f.scale * range.hi;
  lo = std::min(a, b);
  hi = std::max(a, b);
}

bool build_output_report(const HidDeviceMap& m, const FingerForces& pull_n,
                         const Eigen::Vector3d& wrist_n, std::span<std::uint8_t> out) noexcept {
  if (out.size() < m.output_report_bytes) {
    return false;
  }
  std::fill(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(m.output_report_bytes), 0);
  if (m.output_report_bytes > 0) {
    out[0] = m.output_report_id;
  }
  for (const HidField& f : m.outputs) {
    const double force = f.meaning == Meaning::kFingerPull ? pull_n[f.index] : wrist_n[f.index];
    if (!write_field(f.type, (force - f.offset) / f.scale, out.data() + f.byte_offset)) {
      return false;
    }
  }
  return true;
}

}  // namespace sb::haptics::hid

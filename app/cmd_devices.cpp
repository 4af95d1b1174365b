// `sculptbench devices [--map FILE.json ...] [--json]`: what is attached and configured: HID
// devices (hidapi), serial ports (libserialport), the simulated workstation (always there, the
// default without hardware) with every device's capabilities, and HID device maps given with
// --map (docs/hid-device-map.md), validated, with whether their device is attached.
#include <algorithm>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "app/command.h"
#include "app/json_input.h"
#include "haptics/hid/enumerate.h"
#include "haptics/hid/hid_map.h"
#include "haptics/runtime/clock.h"
#include "haptics/sim/sim_workstation.h"

namespace sb::app {
namespace {

using nlohmann::json;
namespace hid = haptics::hid;

const char* kind_name(haptics::DeviceKind k) {
  switch (k) {
    case haptics::DeviceKind::kTracker: return "tracker";
    case haptics::DeviceKind::kGlove: return "glove";
    case haptics::DeviceKind::kWristForce: return "wrist_force";
    case haptics::DeviceKind::kFingerForce: return "finger_force";
    case haptics::DeviceKind::kButtons: return "buttons";
  }
  return "unknown";
}

json caps_json(const haptics::DeviceCapabilities& c) {
  json j{{"name", c.name},          {"kind", kind_name(c.kind)},   {"sample_rate_hz", c.sample_rate_hz},
         {"command_rate_hz", c.command_rate_hz}, {"dof_sensed", c.dof_sensed}, {"dof_actuated", c.dof_actuated},
         {"max_force_n", c.max_force_n}};
  if (c.workspace_m.max().x() < 1e8) {
    j["workspace_m"] = {{"min", {c.workspace_m.min().x(), c.workspace_m.min().y(), c.workspace_m.min().z()}},
                        {"max", {c.workspace_m.max().x(), c.workspace_m.max().y(), c.workspace_m.max().z()}}};
  }
  return j;
}

[[noreturn]] void bad(const std::string& file, const std::string& field, const json& v, const std::string& expected) {
  std::string s = v.dump();
  if (s.size() > 60) {
    s = s.substr(0, 57) + "...";
  }
  throw UsageError(file + ": " + field + ": " + s + ": expected " + expected);
}

std::uint64_t uint_field(const std::string& file, const json& o, const std::string& path, const char* key,
                         std::uint64_t max) {
  if (!o.contains(key)) {
    bad(file, path + "." + key, nullptr, "a value (required)");
  }
  const json& v = o[key];
  if (v.is_string()) {
    try {
      const std::uint64_t x = std::stoull(v.get<std::string>(), nullptr, 0);
      if (x <= max) {
        return x;
      }
    } catch (const std::exception&) {
    }
  } else if (v.is_number_unsigned() && v.get<std::uint64_t>() <= max) {
    return v.get<std::uint64_t>();
  }
  bad(file, path + "." + key, v, "an integer 0.." + std::to_string(max) + " (or a \"0x..\" string)");
}

// A number field (default when absent).
double number_field(const std::string& file, const json& j, const std::string& path, const char* key,
                    double dflt) {
  if (!j.contains(key)) {
    return dflt;
  }
  if (!j[key].is_number()) {
    bad(file, path + "." + key, j[key], "a number");
  }
  return j[key].get<double>();
}

std::vector<hid::HidField> fields(const std::string& file, const json& j, const char* list) {
  std::vector<hid::HidField> out;
  if (!j.contains(list)) {
    return out;
  }
  if (!j[list].is_array()) {
    bad(file, std::string(".") + list, j[list], "an array of fields");
  }
  for (std::size_t i = 0; i < j[list].size(); ++i) {
    const json& f = j[list][i];
    const std::string p = std::string(".") + list + "[" + std::to_string(i) + "]";
    if (!f.is_object()) {
      bad(file, p, f, "a field object");
    }
    hid::HidField h;
    h.report_id = static_cast<std::uint8_t>(uint_field(file, f, p, "report_id", 255));
    h.byte_offset = uint_field(file, f, p, "byte_offset", 4096);
    if (!f.contains("type") || !f["type"].is_string() || !hid::field_type_from_name(f["type"].get<std::string>(), h.type)) {
      bad(file, p + ".type", f.value("type", json(nullptr)), "one of u8, i8, u16le, i16le, u32le, i32le, f32le");
    }
    if (!f.contains("meaning") || !f["meaning"].is_string() || !hid::meaning_from_name(f["meaning"].get<std::string>(), h.meaning)) {
      bad(file, p + ".meaning", f.value("meaning", json(nullptr)),
          "one of glove_angle, position, orientation, button, axis, finger_pull, wrist_force");
    }
    h.scale = number_field(file, f, p, "scale", 1.0);
    h.offset = number_field(file, f, p, "offset", 0.0);
    if (f.contains("joint")) {
      const int j2 = f["joint"].is_string() ? haptics::glove_joint_from_name(f["joint"].get<std::string>().c_str()) : -1;
      if (j2 < 0) {
        bad(file, p + ".joint", f["joint"], "a glove joint name (index_pip, ...)");
      }
      h.index = j2;
    } else {
      h.index = static_cast<int>(uint_field(file, f, p, "index", 64));
    }
    out.push_back(h);
  }
  return out;
}

hid::HidDeviceMap load_map(const std::string& file) {
  const json j = read_json_file(file, "a device map (docs/hid-device-map.md)");
  if (!j.is_object() || j.value("format", json(nullptr)) != "sculptbench-hid-map") {
    bad(file, ".format", j.is_object() ? j.value("format", json(nullptr)) : j, "\"sculptbench-hid-map\"");
  }
  if (j.value("version", json(nullptr)) != 1) {
    bad(file, ".version", j.value("version", json(nullptr)), "1");
  }
  hid::HidDeviceMap m;
  if (j.contains("name") && !j["name"].is_string()) {
    bad(file, ".name", j["name"], "a string");
  }
  m.name = j.value("name", file);
  m.vendor_id = static_cast<std::uint16_t>(uint_field(file, j, "", "vendor_id", 0xffff));
  m.product_id = static_cast<std::uint16_t>(uint_field(file, j, "", "product_id", 0xffff));
  m.input_report_bytes = j.contains("input_report_bytes") ? uint_field(file, j, "", "input_report_bytes", 4096) : 0;
  m.output_report_bytes = j.contains("output_report_bytes") ? uint_field(file, j, "", "output_report_bytes", 4096) : 0;
  m.output_report_id = j.contains("output_report_id")
                           ? static_cast<std::uint8_t>(uint_field(file, j, "", "output_report_id", 255))
                           : 0;
  m.inputs = fields(file, j, "inputs");
  m.outputs = fields(file, j, "outputs");
  if (j.contains("tracker_workspace_m")) {
    const json& w = j["tracker_workspace_m"];
    Eigen::Vector3d corner[2];
    const char* keys[2] = {"min", "max"};
    for (int k = 0; k < 2; ++k) {
      const std::string at = std::string(".tracker_workspace_m.") + keys[k];
      if (!w.is_object() || !w.contains(keys[k])) {
        bad(file, at, w.is_object() ? json(nullptr) : w, "an array of 3 numbers (metres)");
      }
      const json& c = w[keys[k]];
      if (!c.is_array() || c.size() != 3) {
        bad(file, at, c, "an array of 3 numbers (metres)");
      }
      for (int i = 0; i < 3; ++i) {
        if (!c[static_cast<std::size_t>(i)].is_number()) {
          bad(file, at + "[" + std::to_string(i) + "]", c[static_cast<std::size_t>(i)], "a number");
        }
        corner[k][i] = c[static_cast<std::size_t>(i)].get<double>();
      }
    }
    m.has_tracker_workspace = true;
    m.tracker_workspace_m = Eigen::AlignedBox3d(corner[0], corner[1]);
  }
  try {
    hid::validate_hid_map(m);
  } catch (const std::invalid_argument& e) {
    throw UsageError(file + ": " + e.what());
  }
  return m;
}

}  // namespace

void add_devices_command(CLI::App& app, CommandContext ctx) {
  auto* sub = app.add_subcommand("devices", "List HID devices, serial ports and configured devices");
  auto maps = std::make_shared<std::vector<std::string>>();
  sub->add_option("--map", *maps, "HID device map (JSON, format sculptbench-hid-map)");
  on_chosen(sub, ctx, [maps, ctx]() {
    const auto hids = hid::enumerate_hid_devices();
    const auto ports = hid::enumerate_serial_ports();
    json out;
    out["hid"] = json::array();
    for (const auto& d : hids) {
      char vid[8];
      char pid[8];
      std::snprintf(vid, sizeof vid, "0x%04x", d.vendor_id);
      std::snprintf(pid, sizeof pid, "0x%04x", d.product_id);
      out["hid"].push_back({{"path", d.path}, {"vendor_id", vid}, {"product_id", pid},
                            {"manufacturer", d.manufacturer}, {"product", d.product},
                            {"serial", d.serial}, {"interface", d.interface_number}});
    }
    out["serial_ports"] = json::array();
    for (const auto& p : ports) {
      out["serial_ports"].push_back({{"name", p.name}, {"description", p.description}, {"transport", p.transport}});
    }
    haptics::VirtualClock clock;
    haptics::sim::SimWorkstation sim(clock, {});
    const auto devs = sim.devices();
    json simj = json::array();
    for (const auto& h : devs.hands) {
      simj.push_back(caps_json(h.wrist->capabilities()));
      simj.push_back(caps_json(h.glove->capabilities()));
      simj.push_back(caps_json(h.wrist_force->capabilities()));
      simj.push_back(caps_json(h.finger_force->capabilities()));
      simj.push_back(caps_json(h.buttons->capabilities()));
    }
    simj.push_back(caps_json(devs.head->capabilities()));
    out["configured"] = json::array();
    out["configured"].push_back({{"name", "sim"}, {"kind", "simulated two-arm workstation"}, {"devices", simj}});
    for (const auto& file : *maps) {
      const hid::HidDeviceMap m = load_map(file);
      bool attached = false;
      for (const auto& d : hids) {
        attached = attached || (d.vendor_id == m.vendor_id && d.product_id == m.product_id);
      }
      json entry{{"name", m.name},
                 {"kind", "hid device map"},
                 {"file", file},
                 {"inputs", m.inputs.size()},
                 {"outputs", m.outputs.size()},
                 {"attached", attached}};
      const bool tracks = std::any_of(m.inputs.begin(), m.inputs.end(), [](const hid::HidField& f) {
        return f.meaning == hid::Meaning::kPosition;
      });
      if (m.has_tracker_workspace || tracks) {
        const Eigen::AlignedBox3d w = hid::tracker_workspace(m);
        entry["tracker_workspace_m"] = {{"min", {w.min().x(), w.min().y(), w.min().z()}},
                                        {"max", {w.max().x(), w.max().y(), w.max().z()}},
                                        {"declared", m.has_tracker_workspace}};
      }
      out["configured"].push_back(entry);
    }
    out["hardware_attached"] = !hids.empty() || !ports.empty();
    if (ctx.global->json) {
      std::cout << out.dump(2) << "\n";
      return 0;
    }
    if (hids.empty() && ports.empty()) {
      std::cout << "no HID devices or serial ports attached; the simulated workstation is the default\n";
    }
    for (const auto& d : out["hid"]) {
      std::cout << "hid " << d["vendor_id"].get<std::string>() << ":" << d["product_id"].get<std::string>() << " "
                << d["product"].get<std::string>() << " " << d["path"].get<std::string>() << "\n";
    }
    for (const auto& p : ports) {
      std::cout << "serial " << p.name << " (" << p.transport << ") " << p.description << "\n";
    }
    for (const auto& c : out["configured"]) {
      std::cout << "configured " << c["name"].get<std::string>() << ": " << c["kind"].get<std::string>() << "\n";
    }
    return 0;
  });
}

}  // namespace sb::app

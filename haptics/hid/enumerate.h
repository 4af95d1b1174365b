// What is attached: HID devices (through hidapi) and serial ports (through libserialport), for
// `sculptbench devices`. Allocates; never on the haptic loop thread.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace sb::haptics::hid {

struct HidDeviceInfo {
  std::string path;
  std::uint16_t vendor_id = 0;
  std::uint16_t product_id = 0;
  std::string manufacturer;
  std::string product;
  std::string serial;
  int interface_number = -1;
};

struct SerialPortInfo {
  std::string name;
  std::string description;
  std::string transport;  // "native", "usb", "bluetooth"
};

// Empty when nothing is attached or the subsystem is unavailable (never throws for that).
std::vector<HidDeviceInfo> enumerate_hid_devices();
std::vector<SerialPortInfo> enumerate_serial_ports();

}  // namespace sb::haptics::hid

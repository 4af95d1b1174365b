#include "haptics/hid/enumerate.h"

#include <hidapi.h>
#include <libserialport.h>

#include <cwchar>

namespace sb::haptics::hid {
namespace {

std::string narrow(const wchar_t* w) {
  std::string out;
  if (w == nullptr) {
    return out;
  }
  for (; *w != L'\0'; ++w) {
    out += (*w >= 0x20 && *w < 0x7f) ? static_cast<char>(*w) : '?';
  }
  return out;
}

}  // namespace

std::vector<HidDeviceInfo> enumerate_hid_devices() {
  std::vector<HidDeviceInfo> out;
  if (hid_init() != 0) {
    return out;
  }
  hid_device_info* list = hid_enumerate(0, 0);
  for (hid_device_info* d = list; d != nullptr; d = d->next) {
    out.push_back({d->path ? d->path : "", d->vendor_id, d->product_id,
                   narrow(d->manufacturer_string), narrow(d->product_string),
                   narrow(d->serial_number), d->interface_number});
  }
  hid_free_enumeration(list);
  hid_exit();
  return out;
}

std::vector<SerialPortInfo> enumerate_serial_ports() {
  std::vector<SerialPortInfo> out;
  sp_port** ports = nullptr;
  if (sp_list_ports(&ports) != SP_OK) {
    return out;
  }
  for (int i = 0; ports[i] != nullptr; ++i) {
    const sp_transport t = sp_get_port_transport(ports[i]);
    const char* desc = sp_get_port_description(ports[i]);
    out.push_back({sp_get_port_name(ports[i]), desc ? desc : "",
                   t == SP_TRANSPORT_USB ? "usb" : t == SP_TRANSPORT_BLUETOOTH ? "bluetooth" : "native"});
  }
  sp_free_port_list(ports);
  return out;
}

}  // namespace sb::haptics::hid

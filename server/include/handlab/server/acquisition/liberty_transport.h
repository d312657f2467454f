#pragma once
// The byte stream a Liberty speaks over, under the driver's codec, resync and commands: a serial
// line (a terminal under /dev) or, with issue 14, USB bulk endpoints.
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace handlab::server::liberty {

class Transport {
 public:
  virtual ~Transport() = default;
  // Sends all of `bytes`. Throws std::runtime_error when the device is gone.
  virtual void write(std::span<const std::uint8_t> bytes) = 0;
  // Reads what has come, up to buffer.size() bytes, waiting at most `timeout`: 0 on time-out.
  // Throws std::runtime_error when the device is gone (unplugged, hung up).
  virtual std::size_t read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) = 0;
  // The bytes a second the link carries, where that is known (a serial line's baud / 10).
  virtual std::optional<double> bytes_per_second() const = 0;
  virtual std::string name() const = 0;  // for messages: the device path, the USB place
  virtual const char* kind() const = 0;  // serial, usb
};

// The device a serial transport may open: a terminal under /dev (a tty or a pts), judged on its
// real path, so that "/dev/../home/x" or a link out of /dev is refused before anything is
// written to it. Returns the real path, or nullopt when nothing is there yet (an adapter not
// plugged in: the path must then stay under /dev, and is checked again when opened). Throws
// std::runtime_error saying why a device is refused.
std::optional<std::string> terminal_device(const std::string& device);

// Opens `device` (a terminal_device()) exclusively, raw, at `baud` (8N1): a second opener, of
// HandLab or another program, is refused. Its bytes_per_second is baud / 10 where the baud is
// known: configured, or 115200 on a built-in port (/dev/ttyS*); a USB CDC node or adapter and a
// pseudo-terminal may be faster than any baud. Throws std::runtime_error saying what failed (not
// a terminal, in use, cannot open) and api::SourceRefused for a baud a Liberty does not take.
std::unique_ptr<Transport> open_serial(const std::string& device, std::optional<int> baud);

// A Liberty on USB (libusb-1.0): `selector` is "usb" (the only unit plugged in), "usb:BUS-PORT"
// (its place, e.g. usb:1-4.2) or "usb:serial=S". Opens it, detaches a kernel driver and claims
// interface 0. Throws std::runtime_error saying what failed: none or several units, a unit still
// at its loader id (firmware not loaded), no permission, in use.
std::unique_ptr<Transport> open_usb(const std::string& selector);
// The transport a tracker's `device` names: a USB selector or a serial device.
std::unique_ptr<Transport> open_transport(const std::string& device, std::optional<int> baud);

// A device a Liberty may be on, as `handlab devices` lists it.
struct SeenDevice {
  std::string device;    // what a tracker's "device" takes: /dev/ttyUSB0, usb:1-4.2
  std::string kind;      // serial | usb
  std::string usb_id;    // vendor:product in hex (the unit's, or a serial adapter's), or ""
  std::string place;     // its USB place (BUS-PORT[.PORT…]), or ""
  std::string model;     // Liberty HS, the adapter's product string, 16550A UART …
  std::string serial;    // the USB serial string, where it can be read
  std::string firmware;  // a Liberty on USB: loaded | not loaded (…); "" elsewhere
  std::string access;    // "yes", or "no: why and what to do"
};
// Polhemus units on USB (vendor 0x0F44): loaded, at a loader id, or of a product not known here.
std::vector<SeenDevice> usb_devices();
// Serial lines a Liberty may be wired to: built-in UARTs that are there (/dev/ttyS*), USB serial
// adapters and CDC devices (/dev/ttyUSB*, /dev/ttyACM*), with a stable /dev/serial/by-id name.
std::vector<SeenDevice> serial_devices();

}  // namespace handlab::server::liberty

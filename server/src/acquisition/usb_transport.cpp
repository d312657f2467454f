// A Liberty on USB through libusb-1.0: a vendor-specific device with one bulk endpoint each way
// (shared/liberty-protocol.md lists the ids; all of them are [V2] there, none checked on a unit
// here, so they live in one table).
#include <handlab/api/tracker.h>
#include <handlab/server/acquisition/liberty_transport.h>
#include <libusb-1.0/libusb.h>

#include <array>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <vector>

namespace handlab::server::liberty {
namespace {

struct Model {
  std::uint16_t product;
  std::uint8_t out, in;  // bulk endpoints
  const char* name;
};
constexpr std::uint16_t kPolhemus = 0x0F44;
constexpr std::array kModels{Model{0xFF12, 0x02, 0x82, "Liberty"},
                             Model{0xFF20, 0x04, 0x88, "Liberty HS"}};
// The ids a unit shows before its firmware is loaded (fxload, by the vendor's udev rule).
constexpr std::array kLoaders{std::pair<std::uint16_t, const char*>{0xFF11, "Liberty"},
                              std::pair<std::uint16_t, const char*>{0xFF21, "Liberty HS"}};

const Model* model_of(std::uint16_t product) {
  for (const auto& m : kModels)
    if (m.product == product) return &m;
  return nullptr;
}
const char* loader_of(std::uint16_t product) {
  for (const auto& [id, model] : kLoaders)
    if (id == product) return model;
  return nullptr;
}

std::string usb_error(const std::string& what, int code) {
  return what + ": " + libusb_strerror(static_cast<libusb_error>(code));
}

// "BUS-PORT[.PORT…]", as Linux names a device's place in sysfs.
std::string place(libusb_device* d) {
  std::array<std::uint8_t, 8> ports{};
  const int n = libusb_get_port_numbers(d, ports.data(), static_cast<int>(ports.size()));
  std::string s = std::to_string(libusb_get_bus_number(d));
  for (int i = 0; i < n; ++i)
    s += (i ? "." : "-") + std::to_string(ports[static_cast<std::size_t>(i)]);
  return s;
}

// The devices libusb sees, freed with the list.
class DeviceList {
 public:
  explicit DeviceList(libusb_context* ctx) {
    count_ = libusb_get_device_list(ctx, &list_);
    if (count_ < 0)
      throw std::runtime_error(usb_error("listing USB devices", static_cast<int>(count_)));
  }
  ~DeviceList() {
    if (list_) libusb_free_device_list(list_, 1);
  }
  DeviceList(const DeviceList&) = delete;
  DeviceList& operator=(const DeviceList&) = delete;
  std::span<libusb_device* const> devices() const {
    return {list_, static_cast<std::size_t>(count_)};
  }

 private:
  libusb_device** list_ = nullptr;
  ssize_t count_ = 0;
};

std::string serial_of(libusb_device_handle* h, const libusb_device_descriptor& d) {
  if (d.iSerialNumber == 0) return "";
  unsigned char text[128];
  const int n = libusb_get_string_descriptor_ascii(h, d.iSerialNumber, text, sizeof text);
  return n > 0 ? std::string(reinterpret_cast<const char*>(text), static_cast<std::size_t>(n)) : "";
}

class UsbTransport final : public Transport {
 public:
  explicit UsbTransport(const std::string& selector) : selector_(selector) {
    if (const int rc = libusb_init(&ctx_); rc != 0)
      throw std::runtime_error(usb_error("libusb", rc));
    try {
      open();
    } catch (...) {
      close();
      throw;
    }
  }
  ~UsbTransport() override { close(); }

  void write(std::span<const std::uint8_t> bytes) override {
    std::size_t done = 0;
    while (done < bytes.size()) {
      int sent = 0;
      const int rc =
          libusb_bulk_transfer(handle_, model_.out, const_cast<std::uint8_t*>(bytes.data() + done),
                               static_cast<int>(bytes.size() - done), &sent, 1000);
      if (rc != 0 && rc != LIBUSB_ERROR_TIMEOUT) fail("write", rc);
      if (rc == LIBUSB_ERROR_TIMEOUT && sent == 0) fail("write", rc);
      done += static_cast<std::size_t>(sent);
    }
  }

  // A bulk IN transfer ends on a short packet or a full buffer. A frame can be a whole number of
  // packets (16 × 44 bytes = 11 of 64), so a large buffer would fill only after many frames:
  // reads ask for 8 packets at most, and end after at most one frame's worth of data.
  std::size_t read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout) override {
    const std::size_t n = std::min(buffer.size(), read_size_);
    int got = 0;
    const int rc =
        libusb_bulk_transfer(handle_, model_.in, buffer.data(), static_cast<int>(n), &got,
                             static_cast<unsigned>(std::max<long>(1, timeout.count())));
    if (rc != 0 && rc != LIBUSB_ERROR_TIMEOUT) fail("read", rc);
    return static_cast<std::size_t>(got);
  }

  std::optional<double> bytes_per_second() const override { return std::nullopt; }
  std::string name() const override { return name_; }
  const char* kind() const override { return "usb"; }

 private:
  [[noreturn]] void fail(const char* what, int rc) const {
    if (rc == LIBUSB_ERROR_NO_DEVICE) throw api::SourceGone(name_ + ": device disconnected");
    throw std::runtime_error(usb_error(name_ + ": " + what, rc));
  }

  // Finds the device the selector names ("usb": the only one; "usb:BUS-PORT"; "usb:serial=S"),
  // opens it and claims its interface.
  void open() {
    const std::string want = selector_.size() > 4 ? selector_.substr(4) : "";
    const DeviceList list(ctx_);
    std::vector<std::string> found, loaders;
    bool unreadable = false;  // a unit whose serial string could not be read: not "gone"
    for (libusb_device* d : list.devices()) {
      libusb_device_descriptor desc{};
      if (libusb_get_device_descriptor(d, &desc) != 0 || desc.idVendor != kPolhemus) continue;
      if (const char* loader = loader_of(desc.idProduct))
        loaders.push_back(std::string(loader) + " at " + place(d));
      const Model* m = model_of(desc.idProduct);
      if (!m) continue;
      if (want.starts_with("serial=")) {
        libusb_device_handle* h = nullptr;
        if (const int rc = libusb_open(d, &h); rc != 0) {
          found.push_back(usb_error(place(d) + " (cannot open", rc) + ")");
          unreadable = true;
          continue;
        }
        const std::string serial = serial_of(h, desc);
        libusb_close(h);
        found.push_back(place(d) + " (serial " + serial + ")");
        if (serial != want.substr(7)) continue;
      } else {
        found.push_back(place(d));
        if (!want.empty() && place(d) != want) continue;
      }
      if (device_)
        throw std::runtime_error(selector_ + ": several Liberty units are plugged in (" +
                                 list_of(found) + "): name one, usb:BUS-PORT or usb:serial=S");
      device_ = libusb_ref_device(d);
      model_ = *m;
    }
    if (!device_) {
      if (!loaders.empty())
        throw std::runtime_error(
            selector_ + ": " + list_of(loaders) +
            " has no firmware loaded (Polhemus loader id): install the vendor's "
            "firmware loader and udev rule (fxload), then plug it in again");
      if (unreadable)
        throw std::runtime_error(selector_ + ": no unit with that serial string could be read (" +
                                 list_of(found) + ")");
      throw api::SourceGone(selector_ + ": no Polhemus Liberty on USB" +
                            (found.empty() ? "" : " matches (found: " + list_of(found) + ")"));
    }
    name_ = "usb:" + place(device_) + " (" + model_.name + ")";
    if (const int rc = libusb_open(device_, &handle_); rc != 0)
      throw std::runtime_error(usb_error(name_ + ": open", rc) +
                               (rc == LIBUSB_ERROR_ACCESS ? " (see the README: udev rule)" : ""));
    libusb_set_auto_detach_kernel_driver(handle_, 1);
    if (const int rc = libusb_claim_interface(handle_, 0); rc != 0)
      throw std::runtime_error(
          usb_error(name_ + ": claim interface 0", rc) +
          (rc == LIBUSB_ERROR_BUSY ? " (in use by another tracker or program)" : ""));
    claimed_ = true;
    const int packet = libusb_get_max_packet_size(device_, model_.in);
    read_size_ = 8 * static_cast<std::size_t>(packet > 0 ? packet : 64);
  }

  static std::string list_of(const std::vector<std::string>& items) {
    std::string s;
    for (const auto& i : items) s += (s.empty() ? "" : ", ") + i;
    return s;
  }

  void close() noexcept {
    if (claimed_) libusb_release_interface(handle_, 0);
    if (handle_) libusb_close(handle_);
    if (device_) libusb_unref_device(device_);
    if (ctx_) libusb_exit(ctx_);
    claimed_ = false;
    handle_ = nullptr;
    device_ = nullptr;
    ctx_ = nullptr;
  }

  const std::string selector_;
  std::string name_;
  libusb_context* ctx_ = nullptr;
  libusb_device* device_ = nullptr;
  libusb_device_handle* handle_ = nullptr;
  bool claimed_ = false;
  Model model_{};
  std::size_t read_size_ = 512;
};

}  // namespace

std::vector<SeenDevice> usb_devices() {
  libusb_context* ctx = nullptr;
  if (const int rc = libusb_init(&ctx); rc != 0) throw std::runtime_error(usb_error("libusb", rc));
  const std::unique_ptr<libusb_context, void (*)(libusb_context*)> context(ctx, libusb_exit);
  const DeviceList list(ctx);
  std::vector<SeenDevice> seen;
  for (libusb_device* d : list.devices()) {
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(d, &desc) != 0 || desc.idVendor != kPolhemus) continue;
    SeenDevice s;
    s.kind = "usb";
    s.place = place(d);
    s.device = "usb:" + s.place;
    char id[10];
    std::snprintf(id, sizeof id, "%04x:%04x", desc.idVendor, desc.idProduct);
    s.usb_id = id;
    if (const Model* m = model_of(desc.idProduct)) {
      s.model = m->name;
      s.firmware = "loaded";
    } else if (const char* loader = loader_of(desc.idProduct)) {
      s.model = loader;
      s.firmware = "not loaded (loader id): install the vendor's firmware loader (fxload)";
    } else {
      s.model = "Polhemus product not known here";
      s.firmware = "unknown";
    }
    libusb_device_handle* h = nullptr;
    if (const int rc = libusb_open(d, &h); rc == 0) {
      s.access = "yes";
      s.serial = serial_of(h, desc);
      libusb_close(h);
    } else {
      s.access =
          usb_error("no", rc) +
          (rc == LIBUSB_ERROR_ACCESS ? " (install scripts/udev/90-handlab-liberty.rules)" : "");
    }
    seen.push_back(std::move(s));
  }
  return seen;
}

std::unique_ptr<Transport> open_usb(const std::string& selector) {
  return std::make_unique<UsbTransport>(selector);
}

}  // namespace handlab::server::liberty

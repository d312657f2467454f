#include "mock_liberty.h"

#include <linux/ioctl.h>
#include <linux/usbdevice_fs.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string_view>

namespace handlab::test {
namespace {

constexpr std::uint8_t kOut = 0x04, kIn = 0x88;  // the Liberty HS's bulk endpoints

// Device, configuration, interface and endpoint descriptors as sysfs holds them, in hex.
std::string descriptors(std::uint16_t product) {
  char device[64];
  std::snprintf(device, sizeof device, "12010002ff000040440f%02x%02x000100000001", product & 0xFF,
                product >> 8);
  return std::string(device) + "090220000101008032" + "0904000002ff000000" + "07050402000200" +
         "07058802000200";
}

}  // namespace

MockLiberty::MockLiberty(server::liberty::EmulatorOptions options, std::uint16_t product,
                         std::size_t chunk)
    : options_(options), device_(options), product_(product), chunk_(chunk) {
  const char* preload = std::getenv("LD_PRELOAD");
  if (!preload || std::string_view(preload).find("libumockdev-preload") == std::string_view::npos)
    throw std::runtime_error(
        "not under umockdev's preload library (LD_PRELOAD=libumockdev-preload.so.0, as ctest "
        "sets)");
  testbed_ = umockdev_testbed_new();
  handler_ = umockdev_ioctl_base_new();
  g_signal_connect(handler_, "handle-ioctl", G_CALLBACK(on_ioctl), this);
  add_device();
}

MockLiberty::~MockLiberty() {
  g_clear_object(&handler_);
  g_clear_object(&testbed_);
}

void MockLiberty::add_device() {
  GError* error = nullptr;
  if (!umockdev_testbed_attach_ioctl(testbed_, "/dev/bus/usb/001/002", handler_, &error))
    throw std::runtime_error(error ? error->message : "attach_ioctl failed");
  const std::string record =
      "P: /devices/usb1/1-1\n"
      "N: bus/usb/001/002\n"
      "E: SUBSYSTEM=usb\n"
      "E: DEVNAME=/dev/bus/usb/001/002\n"
      "E: DEVTYPE=usb_device\n"
      "E: BUSNUM=001\n"
      "E: DEVNUM=002\n"
      "A: busnum=1\\n\n"
      "A: devnum=2\\n\n"
      "A: speed=480\\n\n"
      "A: bConfigurationValue=1\\n\n"
      "H: descriptors=" +
      descriptors(product_) + "\n";
  if (!umockdev_testbed_add_from_string(testbed_, record.c_str(), &error))
    throw std::runtime_error(error ? error->message : "add_from_string failed");
}

// As the kernel does: the URBs in flight complete with -ESHUTDOWN (libusb: the device is gone)
// and can still be reaped; every other request fails with ENODEV.
void MockLiberty::unplug() {
  {
    std::lock_guard lock(mutex_);
    gone_ = true;
    for (UMockdevIoctlData* urb_data : reads_) {
      auto* urb = reinterpret_cast<usbdevfs_urb*>(urb_data->data);
      urb->status = -ESHUTDOWN;
      urb->actual_length = 0;
      done_.push_back(urb_data);
    }
    reads_.clear();
  }
  umockdev_testbed_uevent(testbed_, "/sys/devices/usb1/1-1", "remove");
  umockdev_testbed_remove_device(testbed_, "/sys/devices/usb1/1-1");
}

void MockLiberty::plug() {
  {
    std::lock_guard lock(mutex_);
    gone_ = false;
    device_ = server::liberty::LibertyEmulator(options_);
    t0_ = std::chrono::steady_clock::now();
    inbox_.clear();
    done_.clear();
    reads_.clear();
  }
  umockdev_testbed_detach_ioctl(testbed_, "/dev/bus/usb/001/002", nullptr);
  add_device();
}

double MockLiberty::now() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

gboolean MockLiberty::on_ioctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self) {
  return static_cast<MockLiberty*>(self)->handle(client);
}

gboolean MockLiberty::handle(UMockdevIoctlClient* client) {
  std::lock_guard lock(mutex_);
  const auto request = umockdev_ioctl_client_get_request(client);
  UMockdevIoctlData* arg = umockdev_ioctl_client_get_arg(client);
  const bool reap = request == USBDEVFS_REAPURB || request == USBDEVFS_REAPURBNDELAY;
  if (gone_ && !(reap && !done_.empty())) {
    umockdev_ioctl_client_complete(client, -1, ENODEV);
    return TRUE;
  }
  switch (request) {
    case USBDEVFS_GET_CAPABILITIES: {
      UMockdevIoctlData* caps = umockdev_ioctl_data_resolve(arg, 0, sizeof(guint32), nullptr);
      *reinterpret_cast<guint32*>(caps->data) =
          USBDEVFS_CAP_NO_PACKET_SIZE_LIM | USBDEVFS_CAP_REAP_AFTER_DISCONNECT;
      umockdev_ioctl_data_unref(caps);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_GETDRIVER:  // no kernel driver bound: nothing to detach
      umockdev_ioctl_client_complete(client, -1, ENODATA);
      return TRUE;
    case USBDEVFS_DISCONNECT_CLAIM:  // libusb's auto-detach: claimed, no kernel driver was bound
    case USBDEVFS_IOCTL:             // … and its reattach on release (USBDEVFS_CONNECT)
    case USBDEVFS_CLAIMINTERFACE:
    case USBDEVFS_RELEASEINTERFACE:
    case USBDEVFS_CLEAR_HALT:
    case USBDEVFS_RESETEP:
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    case USBDEVFS_SUBMITURB: {
      UMockdevIoctlData* urb_data =
          umockdev_ioctl_data_resolve(arg, 0, sizeof(usbdevfs_urb), nullptr);
      auto* urb = reinterpret_cast<usbdevfs_urb*>(urb_data->data);
      if (urb->type != USBDEVFS_URB_TYPE_BULK || (urb->endpoint != kOut && urb->endpoint != kIn)) {
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return TRUE;
      }
      UMockdevIoctlData* buffer =
          umockdev_ioctl_data_resolve(urb_data, offsetof(usbdevfs_urb, buffer),
                                      static_cast<gsize>(urb->buffer_length), nullptr);
      if (urb->endpoint == kOut) {
        const auto reply = device_.receive(
            std::span(buffer->data, static_cast<std::size_t>(urb->buffer_length)), now());
        inbox_.insert(inbox_.end(), reply.begin(), reply.end());
        urb->actual_length = urb->buffer_length;
        urb->status = 0;
        done_.push_back(urb_data);
      } else {
        reads_.push_back(urb_data);
      }
      umockdev_ioctl_data_unref(buffer);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_REAPURB:
    case USBDEVFS_REAPURBNDELAY: {
      const auto frames = device_.advance(now());
      inbox_.insert(inbox_.end(), frames.begin(), frames.end());
      if (!gone_ && done_.empty() && !reads_.empty() && !inbox_.empty()) {
        UMockdevIoctlData* urb_data = reads_.front();
        reads_.pop_front();
        auto* urb = reinterpret_cast<usbdevfs_urb*>(urb_data->data);
        UMockdevIoctlData* buffer =
            umockdev_ioctl_data_resolve(urb_data, offsetof(usbdevfs_urb, buffer),
                                        static_cast<gsize>(urb->buffer_length), nullptr);
        const std::size_t n =
            std::min({inbox_.size(), chunk_, static_cast<std::size_t>(urb->buffer_length)});
        std::copy_n(inbox_.begin(), n, buffer->data);
        inbox_.erase(inbox_.begin(), inbox_.begin() + static_cast<long>(n));
        umockdev_ioctl_data_unref(buffer);
        urb->actual_length = static_cast<int>(n);
        urb->status = 0;
        done_.push_back(urb_data);
      }
      if (done_.empty()) {
        umockdev_ioctl_client_complete(client, -1, EAGAIN);
        return TRUE;
      }
      UMockdevIoctlData* out = umockdev_ioctl_data_resolve(arg, 0, sizeof(void*), nullptr);
      umockdev_ioctl_data_set_ptr(out, 0, done_.front());
      done_.pop_front();
      umockdev_ioctl_data_unref(out);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    case USBDEVFS_DISCARDURB: {  // a time-out: the read is taken back unfilled
      const auto addr = reinterpret_cast<gulong>(*reinterpret_cast<void**>(arg->data));
      const auto it = std::find_if(reads_.begin(), reads_.end(),
                                   [&](UMockdevIoctlData* d) { return d->client_addr == addr; });
      if (it == reads_.end()) {
        umockdev_ioctl_client_complete(client, -1, EINVAL);
        return TRUE;
      }
      reinterpret_cast<usbdevfs_urb*>((*it)->data)->status = -ENOENT;
      reinterpret_cast<usbdevfs_urb*>((*it)->data)->actual_length = 0;
      done_.push_back(*it);
      reads_.erase(it);
      umockdev_ioctl_client_complete(client, 0, 0);
      return TRUE;
    }
    default:
      std::fprintf(stderr, "MockLiberty: unhandled ioctl 0x%lx\n", request);
      return FALSE;
  }
}

}  // namespace handlab::test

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

// umockdev redirects /sys and /dev for the whole process to one testbed: the units share it.
std::mutex g_testbed_mutex;
UMockdevTestbed* g_testbed = nullptr;
int g_units = 0;

UMockdevTestbed* acquire_testbed() {
  std::lock_guard lock(g_testbed_mutex);
  if (g_units++ == 0) g_testbed = umockdev_testbed_new();
  return g_testbed;
}
void release_testbed() {
  std::lock_guard lock(g_testbed_mutex);
  if (--g_units == 0) g_clear_object(&g_testbed);
}

std::string node_of(int port) {
  char node[32];
  std::snprintf(node, sizeof node, "/dev/bus/usb/001/%03d", port + 1);
  return node;
}

}  // namespace

MockLiberty::MockLiberty(server::liberty::EmulatorOptions options, std::uint16_t product,
                         std::size_t chunk, int port)
    : options_(options),
      device_(options),
      product_(product),
      chunk_(chunk),
      port_(port),
      sys_path_("/sys/devices/usb1/1-" + std::to_string(port)),
      node_(node_of(port)) {
  const char* preload = std::getenv("LD_PRELOAD");
  if (!preload || std::string_view(preload).find("libumockdev-preload") == std::string_view::npos)
    throw std::runtime_error(
        "not under umockdev's preload library (LD_PRELOAD=libumockdev-preload.so.0, as ctest "
        "sets)");
  testbed_ = acquire_testbed();
  handler_ = umockdev_ioctl_base_new();
  g_signal_connect(handler_, "handle-ioctl", G_CALLBACK(on_ioctl), this);
  try {
    add_device();
  } catch (...) {
    g_clear_object(&handler_);
    release_testbed();
    throw;
  }
}

MockLiberty::~MockLiberty() {
  if (!gone_) umockdev_testbed_remove_device(testbed_, sys_path_.c_str());
  umockdev_testbed_detach_ioctl(testbed_, node_.c_str(), nullptr);
  g_clear_object(&handler_);
  release_testbed();
}

void MockLiberty::add_device() {
  GError* error = nullptr;
  if (!umockdev_testbed_attach_ioctl(testbed_, node_.c_str(), handler_, &error))
    throw std::runtime_error(error ? error->message : "attach_ioctl failed");
  const std::string devnum = std::to_string(port_ + 1);
  const std::string record = "P: " + sys_path_.substr(4) + "\n" +  // without /sys
                             "N: " + node_.substr(5) + "\n" +      // without /dev/
                             "E: SUBSYSTEM=usb\n"
                             "E: DEVNAME=" +
                             node_ + "\n" +
                             "E: DEVTYPE=usb_device\n"
                             "E: BUSNUM=001\n"
                             "E: DEVNUM=" +
                             node_.substr(node_.size() - 3) + "\n" +
                             "A: busnum=1\\n\n"
                             "A: devnum=" +
                             devnum + "\\n\n" +
                             "A: speed=480\\n\n"
                             "A: bConfigurationValue=1\\n\n"
                             "H: descriptors=" +
                             descriptors(product_) + "\n";
  add(record);
}

void MockLiberty::add(const std::string& record) {
  GError* error = nullptr;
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
  umockdev_testbed_uevent(testbed_, sys_path_.c_str(), "remove");
  umockdev_testbed_remove_device(testbed_, sys_path_.c_str());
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
    sent_ = queued_ = 0;
    frame_ends_.clear();
  }
  umockdev_testbed_detach_ioctl(testbed_, node_.c_str(), nullptr);
  add_device();
}

double MockLiberty::now() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
}

gboolean MockLiberty::on_ioctl(UMockdevIoctlBase*, UMockdevIoctlClient* client, gpointer self) {
  return static_cast<MockLiberty*>(self)->handle(client);
}

void MockLiberty::on_delivered(std::function<void(std::uint32_t)> delivered) {
  std::lock_guard lock(mutex_);
  delivered_ = std::move(delivered);
}

std::optional<pthread_t> MockLiberty::handler_thread() const {
  std::lock_guard lock(mutex_);
  return handler_thread_;
}

std::uint64_t MockLiberty::empty_reaps() const {
  std::lock_guard lock(mutex_);
  return empty_reaps_;
}

gboolean MockLiberty::handle(UMockdevIoctlClient* client) {
  std::lock_guard lock(mutex_);
  if (!handler_thread_) handler_thread_ = pthread_self();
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
        queued_ += reply.size();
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
      const std::uint32_t first = device_.frame_count();
      const auto frames = device_.advance(now());
      const std::uint32_t count = device_.frame_count() - first;
      if (delivered_)  // continuous output without faults: every frame's records the same size
        for (std::uint32_t f = 1; f <= count; ++f)
          frame_ends_.emplace_back(queued_ + frames.size() * f / count, first + f - 1);
      queued_ += frames.size();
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
        sent_ += n;
        // Under mutex_: the callback must not call back into the mock.
        for (; !frame_ends_.empty() && frame_ends_.front().first <= sent_; frame_ends_.pop_front())
          if (delivered_) delivered_(frame_ends_.front().second);
      }
      if (done_.empty()) {
        ++empty_reaps_;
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

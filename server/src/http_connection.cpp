#include "http_connection.h"

#include <fcntl.h>
#include <netdb.h>
#include <openssl/err.h>
#include <poll.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <csignal>
#include <cstring>
#include <stdexcept>
#include <string_view>

namespace handlab::server::detail {
namespace {

// Waits until `fd` is ready for `events` or `deadline` passes: false unless ready. Looks every
// 100 ms whether the server is stopping (its listening socket closed), so that no connection
// holds up a stop.
bool wait_for(int fd, short events, Clock::time_point deadline, const std::atomic<int>& listener) {
  while (listener != INVALID_SOCKET) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) return false;
    pollfd p{fd, events, 0};
    const int n = ::poll(&p, 1, static_cast<int>(std::min<long long>(left, 100)));
    if (n > 0) return true;  // ready, or an error the next read or write reports
    if (n < 0 && errno != EINTR) return false;
  }
  return false;
}

void address_of(int fd, bool peer, std::string& ip, int& port) {
  sockaddr_storage a{};
  socklen_t length = sizeof a;
  auto* sa = reinterpret_cast<sockaddr*>(&a);
  if ((peer ? ::getpeername(fd, sa, &length) : ::getsockname(fd, sa, &length)) != 0) return;
  char host[NI_MAXHOST], service[NI_MAXSERV];
  if (::getnameinfo(sa, length, host, sizeof host, service, sizeof service,
                    NI_NUMERICHOST | NI_NUMERICSERV) == 0) {
    ip = host;
    port = std::atoi(service);
  }
}

std::string openssl_error() {
  const unsigned long e = ERR_get_error();
  char text[256] = "unknown error";
  if (e != 0) ERR_error_string_n(e, text, sizeof text);
  ERR_clear_error();
  return text;
}

}  // namespace

TlsContext::TlsContext(const std::string& cert_file, const std::string& key_file)
    : ctx_(SSL_CTX_new(TLS_server_method()), &SSL_CTX_free) {
  if (!ctx_) throw std::runtime_error("TLS: " + openssl_error());
  SSL_CTX_set_min_proto_version(ctx_.get(), TLS1_2_VERSION);
  SSL_CTX_set_options(ctx_.get(), SSL_OP_NO_RENEGOTIATION);
  SSL_CTX_set_mode(ctx_.get(), SSL_MODE_ENABLE_PARTIAL_WRITE | SSL_MODE_ACCEPT_MOVING_WRITE_BUFFER);
  if (SSL_CTX_use_certificate_chain_file(ctx_.get(), cert_file.c_str()) != 1)
    throw std::runtime_error("--tls-cert " + cert_file + ": " + openssl_error());
  // An encrypted key is refused, never asked for on the terminal (a service would hang there).
  SSL_CTX_set_default_passwd_cb(ctx_.get(), [](char*, int, int, void*) { return 0; });
  if (SSL_CTX_use_PrivateKey_file(ctx_.get(), key_file.c_str(), SSL_FILETYPE_PEM) != 1)
    throw std::runtime_error("--tls-key " + key_file +
                             ": not the unencrypted PEM private key of --tls-cert " + cert_file +
                             " (" + openssl_error() + ")");
  if (SSL_CTX_check_private_key(ctx_.get()) != 1)
    throw std::runtime_error("--tls-key " + key_file + " is not the key of --tls-cert " +
                             cert_file + ": " + openssl_error());
  // OpenSSL writes with write(2): a client gone mid-answer must fail the write, not end the
  // process (plain connections send with MSG_NOSIGNAL).
  std::signal(SIGPIPE, SIG_IGN);
}

Connection::Connection(int fd, const Limits& limits, const std::atomic<int>& listener, SSL_CTX* tls)
    : fd_(fd),
      limits_(limits),
      listener_(listener),
      tls_(tls != nullptr),
      ssl_(tls ? SSL_new(tls) : nullptr) {}

Connection::~Connection() { SSL_free(ssl_); }

Connection*& Connection::current() {
  thread_local Connection* connection = nullptr;
  return connection;
}

bool Connection::start() {
  if (!tls_) return true;
  if (!ssl_) return false;
  // Non-blocking, so that no SSL call waits beyond a deadline: wait_for_tls does the waiting.
  if (::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) | O_NONBLOCK) != 0 || SSL_set_fd(ssl_, fd_) != 1)
    return false;
  const auto deadline = Clock::now() + limits_.headers;
  char first = 0;
  if (!wait_for(fd_, POLLIN, deadline, listener_) || ::recv(fd_, &first, 1, MSG_PEEK) != 1)
    return false;
  if (first != 0x16) {  // not a TLS handshake record: plain HTTP to an HTTPS port, told so
    constexpr std::string_view kText = "this server speaks HTTPS: use https://\n";
    const std::string answer =
        "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain\r\nContent-Length: " +
        std::to_string(kText.size()) + "\r\nConnection: close\r\n\r\n" + std::string(kText);
    ::send(fd_, answer.data(), answer.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    drain();  // its request unread, a close would reset the connection and lose the answer
    return false;
  }
  for (;;) {
    ERR_clear_error();
    const int r = SSL_accept(ssl_);
    if (r == 1) return true;
    if (!wait_for_tls(r, deadline)) return false;
  }
}

bool Connection::wait_for_tls(int result, Clock::time_point deadline) const {
  switch (SSL_get_error(ssl_, result)) {
    case SSL_ERROR_WANT_READ:
      return wait_for(fd_, POLLIN, deadline, listener_);
    case SSL_ERROR_WANT_WRITE:
      return wait_for(fd_, POLLOUT, deadline, listener_);
    default:  // the peer closed, or a protocol error: no close_notify after it
      ERR_clear_error();
      tls_failed_ = true;
      return false;
  }
}

bool Connection::next_request(std::chrono::milliseconds idle) {
  if (!buffered() && !wait_for(fd_, POLLIN, Clock::now() + idle, listener_)) return false;
  in_headers_ = true;
  header_bytes_ = 0;
  headers_deadline_ = Clock::now() + limits_.headers;
  return true;
}

void Connection::headers_read(httplib::Request& request) {
  in_headers_ = false;
  request_ = &request;
  admission = {};
  body_bytes_ = 0;
}

void Connection::close_after_answer() {
  closing_ = true;
  request_->headers.erase("Connection");  // httplib announces what the request asked for
  request_->headers.emplace("Connection", "close");
}

void Connection::linger() {
  if (ssl_ && !tls_failed_) SSL_shutdown(ssl_);  // its close_notify, sent if it can be at once
  drain();
}

void Connection::drain() {
  ::shutdown(fd_, SHUT_WR);
  const auto until = Clock::now() + std::chrono::seconds(1);
  std::array<char, 16384> sink;
  while (wait_for(fd_, POLLIN, until, listener_) && ::recv(fd_, sink.data(), sink.size(), 0) > 0) {
  }
}

bool Connection::is_readable() const {
  return buffered() || wait_for(fd_, POLLIN, read_deadline(), listener_);
}

bool Connection::is_writable() const {
  return wait_for(fd_, POLLOUT, Clock::now() + limits_.write, listener_);
}

ssize_t Connection::read(char* ptr, size_t size) {
  if (pos_ == length_) {
    ssize_t n = 0;
    if (ssl_) {
      for (const auto deadline = read_deadline();;) {
        ERR_clear_error();
        const int r = SSL_read(ssl_, buffer_.data(), static_cast<int>(buffer_.size()));
        if (r > 0) {
          n = r;
          break;
        }
        if (SSL_get_error(ssl_, r) == SSL_ERROR_ZERO_RETURN) return 0;  // close_notify
        if (!wait_for_tls(r, deadline)) return -1;
      }
    } else {
      if (!wait_for(fd_, POLLIN, read_deadline(), listener_)) return -1;
      n = ::recv(fd_, buffer_.data(), buffer_.size(), 0);
      if (n <= 0) return n < 0 ? -1 : 0;
    }
    pos_ = 0;
    length_ = static_cast<std::size_t>(n);
  }
  size = std::min(size, length_ - pos_);
  if (in_headers_ ? (header_bytes_ += size) > kMaxHeaderBytes
                  : (body_bytes_ += size, body_over_cap()))
    return -1;
  std::memcpy(ptr, buffer_.data() + pos_, size);
  pos_ += size;
  return static_cast<ssize_t>(size);
}

ssize_t Connection::write(const char* ptr, size_t size) {
  auto deadline = Clock::now() + limits_.write;  // renewed by progress only
  for (std::size_t sent = 0; sent < size;) {
    if (ssl_) {
      ERR_clear_error();
      const int r = SSL_write(ssl_, ptr + sent,
                              static_cast<int>(std::min<std::size_t>(size - sent, INT_MAX)));
      if (r > 0) {
        sent += static_cast<std::size_t>(r);
        deadline = Clock::now() + limits_.write;
      } else if (!wait_for_tls(r, deadline)) {
        return -1;
      }
      continue;
    }
    if (!is_writable()) return -1;
    const ssize_t n = ::send(fd_, ptr + sent, size - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno != EAGAIN && errno != EINTR) return -1;
    if (n > 0) sent += static_cast<std::size_t>(n);
  }
  return static_cast<ssize_t>(size);
}

void Connection::get_remote_ip_and_port(std::string& ip, int& port) const {
  address_of(fd_, true, ip, port);
}

void Connection::get_local_ip_and_port(std::string& ip, int& port) const {
  address_of(fd_, false, ip, port);
}

}  // namespace handlab::server::detail

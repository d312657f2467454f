#pragma once
// One client connection of the HTTP server, plain or TLS (OpenSSL), read and written with the
// limits cpp-httplib 0.11.4 lacks. Private to http.cpp.
#include <handlab/api/rest.h>
#include <httplib.h>
#include <openssl/ssl.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <optional>
#include <string>

namespace handlab::server::detail {

using Clock = std::chrono::steady_clock;
constexpr std::size_t kMaxHeaderBytes = 64u << 10;  // a request's line and headers together

// A server's certificate chain and private key (PEM files), for TLS connections.
class TlsContext {
 public:
  // Throws std::runtime_error naming the file that cannot be read or the key that does not
  // match the certificate.
  TlsContext(const std::string& cert_file, const std::string& key_file);
  SSL_CTX* get() const { return ctx_.get(); }

 private:
  std::unique_ptr<SSL_CTX, decltype(&SSL_CTX_free)> ctx_;
};

// A client connection: a total deadline and a size cap for each request's line and headers
// (httplib reads them a byte at a time into an unbounded line), a timeout on every later read
// and write (and on a TLS handshake), and waits that end when the server stops. It also
// carries what the request was admitted to before its body is read.
class Connection final : public httplib::Stream {
 public:
  struct Limits {
    std::chrono::milliseconds headers;  // for a request's line and headers (and the handshake)
    std::chrono::milliseconds read, write;
  };
  // Decided from a request's line and headers (Impl::admit).
  struct Admission {
    std::optional<api::Response> refusal;  // answered without reading the body
    std::size_t body_limit = 0;            // bytes of body its route reads
    bool body_pending = false;             // a body to read, not yet read whole
  };

  // tls: null for plain HTTP.
  Connection(int fd, const Limits& limits, const std::atomic<int>& listener, SSL_CTX* tls);
  ~Connection() override;
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // The connection on this thread (its requests are handled where they are read).
  static Connection*& current();

  // TLS: the handshake, within the headers' limit; false when it failed. Plain: true.
  bool start();
  // Waits up to `idle` for the next request and starts the deadline of its headers.
  bool next_request(std::chrono::milliseconds idle);
  // The request's headers are in: what is read from here on is its body.
  void headers_read(httplib::Request& request);
  // More of a body came than it may take on the wire: its limit twice over (chunk framing, a
  // compression that grew it) and 64 KiB. Its reads then fail, so that no part of httplib's
  // reading of it (a chunk-size line that never ends) grows without bound.
  bool body_over_cap() const { return body_bytes_ > 2 * admission.body_limit + (64u << 10); }
  // Ends the connection after this answer, which says so: the request's body is left unread
  // (in all or in part), and what follows it cannot be taken for the next request.
  void close_after_answer();
  bool closing() const { return closing_; }
  // Reads and drops, for a moment, what the client still sends of a body left unread: closing
  // with it unread would reset the connection, and the client could lose the answer.
  void linger();

  Admission admission;

  bool is_readable() const override;
  bool is_writable() const override;
  ssize_t read(char* ptr, size_t size) override;
  // All of it (httplib writes headers and bodies in one call each).
  ssize_t write(const char* ptr, size_t size) override;
  void get_remote_ip_and_port(std::string& ip, int& port) const override;
  void get_local_ip_and_port(std::string& ip, int& port) const override;
  socket_t socket() const override { return fd_; }

 private:
  Clock::time_point read_deadline() const {
    return in_headers_ ? headers_deadline_ : Clock::now() + limits_.read;
  }
  bool buffered() const { return pos_ < length_ || (ssl_ && SSL_pending(ssl_) > 0); }
  // Waits for what an SSL call that returned `result` wants; false on an error or the deadline.
  bool wait_for_tls(int result, Clock::time_point deadline) const;
  // Ends sending and reads and drops what comes for up to a second.
  void drain();

  int fd_;
  Limits limits_;
  const std::atomic<int>& listener_;
  bool tls_;
  SSL* ssl_ = nullptr;
  mutable bool tls_failed_ = false;  // a fatal TLS error: no close_notify
  std::array<char, 4096> buffer_{};
  std::size_t pos_ = 0, length_ = 0;
  bool in_headers_ = false;
  std::size_t header_bytes_ = 0, body_bytes_ = 0;
  Clock::time_point headers_deadline_;
  httplib::Request* request_ = nullptr;
  bool closing_ = false;
};

}  // namespace handlab::server::detail

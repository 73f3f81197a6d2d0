#include "tools/zarr_http_server.h"

#include <arpa/inet.h>
#include <microhttpd.h>
#include <netinet/in.h>

#include <charconv>
#include <cstdio>
#include <cstring>
#include <memory>

namespace sokudo {

namespace {

struct Body {  // what a response streams: a window of one store value
  StoreValue value;
  uint64_t begin = 0;
};

ssize_t read_body(void* cls, uint64_t pos, char* buf, size_t max) {
  const auto* b = static_cast<const Body*>(cls);
  const uint64_t left = b->value.size() - b->begin - pos;  // MHD never asks past the response size
  const size_t n = size_t(std::min<uint64_t>(max, left));
  if (n == 0) return MHD_CONTENT_READER_END_OF_STREAM;
  b->value.read(b->begin + pos, reinterpret_cast<unsigned char*>(buf), n);
  return ssize_t(n);
}

void free_body(void* cls) { delete static_cast<Body*>(cls); }

bool to_u64(std::string_view s, uint64_t& v) {
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && end == s.data() + s.size();
}

// "bytes=a-b" | "bytes=a-" | "bytes=-n" over a value of `size` bytes -> [lo, hi). 1: that range;
// 0: no Range header, or one this server does not take (several ranges, another unit, a
// malformed one), which RFC 9110 says to answer with the whole value; -1: not satisfiable.
int parse_range(const char* header, uint64_t size, uint64_t& lo, uint64_t& hi) {
  if (!header) return 0;
  std::string_view h(header);
  if (h.substr(0, 6) != "bytes=" || h.find(',') != std::string_view::npos) return 0;
  h.remove_prefix(6);
  const size_t dash = h.find('-');
  if (dash == std::string_view::npos) return 0;
  uint64_t a = 0, b = 0;
  if (dash == 0) {  // suffix: the last n bytes
    if (!to_u64(h.substr(1), b)) return 0;
    if (b == 0 || size == 0) return -1;
    lo = size - std::min(b, size);
    hi = size;
    return 1;
  }
  if (!to_u64(h.substr(0, dash), a)) return 0;
  const bool open_end = dash + 1 == h.size();
  if (!open_end && (!to_u64(h.substr(dash + 1), b) || b < a)) return 0;
  if (a >= size) return -1;
  lo = a;
  hi = open_end || b >= size - 1 ? size : b + 1;  // b + 1 cannot overflow here
  return 1;
}

void common_headers(MHD_Response* r) {
  MHD_add_response_header(r, "Access-Control-Allow-Origin", "*");
  MHD_add_response_header(r, "Access-Control-Expose-Headers", "Content-Range, Content-Length, Accept-Ranges");
  MHD_add_response_header(r, "Accept-Ranges", "bytes");
}

MHD_Result send_status(MHD_Connection* c, unsigned code, const std::string& text) {
  MHD_Response* r = MHD_create_response_from_buffer(text.size(), const_cast<char*>(text.data()), MHD_RESPMEM_MUST_COPY);
  common_headers(r);
  MHD_add_response_header(r, "Content-Type", "text/plain");
  if (code == MHD_HTTP_METHOD_NOT_ALLOWED) MHD_add_response_header(r, "Allow", "GET, HEAD, OPTIONS");
  const MHD_Result q = MHD_queue_response(c, code, r);
  MHD_destroy_response(r);
  return q;
}

// Percent-decoding of the request path, except that "%00" stays as it is: a decoded NUL would
// end the C string MHD hands over and turn "key%00anything" into "key".
size_t unescape(void*, MHD_Connection*, char* s) {
  auto hex = [](char c) {
    return c >= '0' && c <= '9'   ? c - '0'
           : c >= 'a' && c <= 'f' ? c - 'a' + 10
           : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                  : -1;
  };
  char* out = s;
  for (const char* in = s; *in;) {
    const int hi = in[0] == '%' ? hex(in[1]) : -1, lo = hi >= 0 ? hex(in[2]) : -1;
    if (hi >= 0 && lo >= 0 && (hi | lo) != 0) {
      *out++ = char(hi * 16 + lo);
      in += 3;
    } else {
      *out++ = *in++;
    }
  }
  *out = 0;
  return size_t(out - s);
}

// libmicrohttpd calls this once when the headers are in and again when the (empty) body is:
// answering only then keeps the connection alive for the next request.
MHD_Result handler(void* cls, MHD_Connection* c, const char* url, const char* method, const char*, const char*,
                   size_t* upload_size, void** req_cls) {
  static int headers_seen;
  if (*req_cls == nullptr) {
    *req_cls = &headers_seen;
    return MHD_YES;
  }
  if (*upload_size != 0) {  // a body nobody asked for: drop it
    *upload_size = 0;
    return MHD_YES;
  }
  return MHD_Result(static_cast<ZarrHttpServer*>(cls)->answer(c, url, method));
}

}  // namespace

int ZarrHttpServer::answer(void* connection, const char* url, const char* method) {
  auto* c = static_cast<MHD_Connection*>(connection);
  ++requests_;
  const std::string m(method);
  if (m == "OPTIONS") {  // CORS preflight (a Range header makes a browser ask first)
    MHD_Response* r = MHD_create_response_from_buffer(0, nullptr, MHD_RESPMEM_PERSISTENT);
    common_headers(r);
    MHD_add_response_header(r, "Access-Control-Allow-Methods", "GET, HEAD, OPTIONS");
    MHD_add_response_header(r, "Access-Control-Allow-Headers", "Range");
    const MHD_Result q = MHD_queue_response(c, MHD_HTTP_NO_CONTENT, r);
    MHD_destroy_response(r);
    return q;
  }
  if (m != "GET" && m != "HEAD") return send_status(c, MHD_HTTP_METHOD_NOT_ALLOWED, "read-only store\n");
  // The (already percent-decoded) path names a key of the store or nothing: there is no file
  // system behind it, so "..", absolute and encoded paths simply are not keys.
  std::string key(url ? url : "");
  if (key.empty() || key[0] != '/') return send_status(c, MHD_HTTP_NOT_FOUND, "not found\n");
  key.erase(0, 1);
  auto v = store_.get(key);
  if (!v) {  // the detail (paths, offsets) goes to the server's log, not to the client
    std::fprintf(stderr, "sokudo serve: %s: %s\n", key.c_str(), v.status().message().c_str());
    return send_status(c, MHD_HTTP_INTERNAL_SERVER_ERROR, "internal error (see the server's log)\n");
  }
  if (!*v) return send_status(c, MHD_HTTP_NOT_FOUND, "not found\n");
  const uint64_t size = (*v)->size();
  uint64_t lo = 0, hi = size;
  const int range = parse_range(MHD_lookup_connection_value(c, MHD_HEADER_KIND, "Range"), size, lo, hi);
  if (range < 0) {
    MHD_Response* r = MHD_create_response_from_buffer(0, nullptr, MHD_RESPMEM_PERSISTENT);
    common_headers(r);
    MHD_add_response_header(r, "Content-Range", ("bytes */" + std::to_string(size)).c_str());
    const MHD_Result q = MHD_queue_response(c, MHD_HTTP_RANGE_NOT_SATISFIABLE, r);
    MHD_destroy_response(r);
    return q;
  }
  auto* body = new Body{std::move(**v), lo};
  MHD_Response* r = MHD_create_response_from_callback(hi - lo, 64 * 1024, &read_body, body, &free_body);
  common_headers(r);
  MHD_add_response_header(r, "Content-Type",
                          key.ends_with("zarr.json") ? "application/json" : "application/octet-stream");
  if (range > 0)
    MHD_add_response_header(
        r, "Content-Range",
        ("bytes " + std::to_string(lo) + "-" + std::to_string(hi - 1) + "/" + std::to_string(size)).c_str());
  const MHD_Result q = MHD_queue_response(c, range > 0 ? MHD_HTTP_PARTIAL_CONTENT : MHD_HTTP_OK, r);
  MHD_destroy_response(r);
  return q;
}

Status ZarrHttpServer::start(const HttpServerOptions& o) {
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(o.port);
  if (inet_pton(AF_INET, o.bind.c_str(), &addr.sin_addr) != 1)
    return error(ErrorCode::kInvalidArgument, "--bind '" + o.bind + "' is not an IPv4 address");
  daemon_ = MHD_start_daemon(MHD_USE_EPOLL_INTERNAL_THREAD | MHD_USE_ERROR_LOG, o.port, nullptr, nullptr, &handler,
                             this, MHD_OPTION_SOCK_ADDR, reinterpret_cast<sockaddr*>(&addr),
                             MHD_OPTION_THREAD_POOL_SIZE, (unsigned)o.threads, MHD_OPTION_CONNECTION_LIMIT,
                             (unsigned)o.max_connections, MHD_OPTION_CONNECTION_TIMEOUT, 60u,
                             MHD_OPTION_UNESCAPE_CALLBACK, &unescape, nullptr, MHD_OPTION_END);
  if (!daemon_)
    return error(ErrorCode::kIo,
                 "cannot listen on " + o.bind + ":" + std::to_string(o.port) + ": " + std::strerror(errno));
  const MHD_DaemonInfo* info = MHD_get_daemon_info(daemon_, MHD_DAEMON_INFO_BIND_PORT);
  port_ = info ? info->port : o.port;
  return Status::ok();
}

void ZarrHttpServer::stop() {
  if (daemon_) MHD_stop_daemon(daemon_);
  daemon_ = nullptr;
}

ZarrHttpServer::~ZarrHttpServer() { stop(); }

}  // namespace sokudo

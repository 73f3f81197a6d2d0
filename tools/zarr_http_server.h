// `sokudo serve`'s HTTP server (libmicrohttpd): a ZarrStoreView over HTTP/1.1, read-only. GET and
// HEAD with single byte ranges (`bytes=a-b`, `a-`, `-n`: the suffix form is how Zarr readers
// fetch a shard index), CORS headers so browser viewers (neuroglancer) may read it, and nothing
// but the store's own keys answered: every other path is 404, so no file of the machine is
// reachable through it. A bounded number of connections, served by a fixed pool of threads.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "tools/zarr_store_view.h"

struct MHD_Daemon;

namespace sokudo {

struct HttpServerOptions {
  std::string bind = "127.0.0.1";  // IPv4 address to listen on
  uint16_t port = 8000;            // 0: any free port
  unsigned threads = 4;            // request threads
  unsigned max_connections = 64;
};

class ZarrHttpServer {
 public:
  explicit ZarrHttpServer(ZarrStoreView& store) : store_(store) {}
  ~ZarrHttpServer();
  ZarrHttpServer(const ZarrHttpServer&) = delete;
  ZarrHttpServer& operator=(const ZarrHttpServer&) = delete;

  Status start(const HttpServerOptions& o);
  uint16_t port() const { return port_; }
  void stop();
  uint64_t requests() const { return requests_; }

  // The request handler's body (public for the C callback).
  int answer(void* connection, const char* url, const char* method);

 private:
  ZarrStoreView& store_;
  MHD_Daemon* daemon_ = nullptr;
  uint16_t port_ = 0;
  std::atomic<uint64_t> requests_{0};
};

}  // namespace sokudo

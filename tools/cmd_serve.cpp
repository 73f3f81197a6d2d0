// sokudo serve: an archive's volume as an OME-Zarr v0.5 store over HTTP (tools/zarr_http_server.h)
// until SIGTERM or SIGINT, then a clean stop.
#include <signal.h>

#include <cstdio>

#include "formats/archive/archive_reader.h"
#include "tools/commands.h"
#include "tools/zarr_http_server.h"

namespace sokudo {

namespace {

// Blocks SIGTERM and SIGINT in this thread and in every thread started after it (the server's),
// so that wait_for_stop receives them.
sigset_t stop_signals() {
  sigset_t s;
  sigemptyset(&s);
  sigaddset(&s, SIGTERM);
  sigaddset(&s, SIGINT);
  pthread_sigmask(SIG_BLOCK, &s, nullptr);
  return s;
}

}  // namespace

int run_serve(const ServeCommand& cmd) {
  const sigset_t signals = stop_signals();
  auto a = Archive::open(cmd.archive);
  if (!a) {
    print_error(a.status());
    return exit_code_for(a.status(), false);
  }
  auto obj = (*a)->default_object(uint32_t(sok::ObjectKind::kVolume), cmd.object);
  auto v = obj ? VolumeView::open(**a, *obj) : Result<VolumeView>(obj.status());
  if (!v) {
    print_error(v.status());
    return exit_code_for(v.status(), false);
  }
  auto plan = plan_zarr_export(*v, (*a)->object_name(*obj), 3, {0, 0, 0}, 3);
  if (!plan) {
    print_error(plan.status());
    return exit_code_for(plan.status(), false);
  }
  ZarrStoreView store(*v, std::move(*plan), size_t(cmd.cache_mib) << 20);
  ZarrHttpServer server(store);
  HttpServerOptions o{cmd.bind, cmd.port, cmd.threads, cmd.max_connections};
  if (auto s = server.start(o); !s) {
    print_error(s);
    return exit_code_for(s, true);
  }
  std::printf("serving %s (volume '%s') as OME-Zarr 0.5 at http://%s:%u/  (SIGTERM or Ctrl-C stops)\n",
              cmd.archive.c_str(), (*a)->object_name(*obj).c_str(), cmd.bind.c_str(), unsigned(server.port()));
  std::fflush(stdout);
  int sig = 0;
  sigwait(&signals, &sig);
  server.stop();
  std::printf("stopped (%s) after %llu requests\n", sig == SIGTERM ? "SIGTERM" : "SIGINT",
              (unsigned long long)server.requests());
  return kExitOk;
}

}  // namespace sokudo

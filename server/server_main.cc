// geoloc-server: serves one map over gRPC until SIGINT/SIGTERM, then drains and exits 0.
// Exit codes: 0 after a clean shutdown (or --help / --version / --dump-config), 1 when the server
// cannot start (e.g. the map is missing) or the config file is bad, 2 for usage errors.
#include <csignal>
#include <iostream>
#include <string>
#include <vector>

#include "common/util/cli.h"
#include "common/util/logging.h"
#include "server/server.h"

int main(int argc, char** argv) {
  // Block the stop signals in every thread; the main thread waits for them below.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  constexpr char kProgram[] = "geoloc-server";
  geoloc::ServerOptions options;
  if (std::optional<int> code = geoloc::ParseServerCommandLine(
          std::vector<std::string>(argv + 1, argv + argc), &options, std::cout, std::cerr)) {
    return *code;
  }
  if (absl::Status s = geoloc::InitLogging(argv[0], options.log); !s.ok()) {
    return geoloc::cli::UsageError(std::cerr, kProgram, s.message());  // Validate checks first
  }
  geoloc::GeolocServer server(options);
  if (absl::Status s = server.Start(); !s.ok()) return geoloc::cli::Fail(std::cerr, kProgram, s);
  std::cout << server.Banner() << "geoloc-server listening on port " << server.port() << std::endl;
  int signal = 0;
  sigwait(&stop_signals, &signal);
  std::cout << "geoloc-server: signal " << signal << ", draining" << std::endl;
  server.Shutdown();
  std::cout << "geoloc-server: stopped" << std::endl;
  return 0;
}

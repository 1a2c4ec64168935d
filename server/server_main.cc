// geoloc-server: serves one map over gRPC until SIGINT/SIGTERM, then drains and exits 0.
#include <csignal>
#include <iostream>
#include <string>
#include <vector>

#include "server/server.h"

int main(int argc, char** argv) {
  // Block the stop signals in every thread; the main thread waits for them below.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  bool help = false;
  auto options = geoloc::ParseServerArgs(std::vector<std::string>(argv + 1, argv + argc), &help);
  if (help) {
    std::cout << geoloc::ServerUsage();
    return 0;
  }
  if (!options.ok()) {
    std::cerr << "geoloc-server: " << options.status().message() << "\n" << geoloc::ServerUsage();
    return 2;
  }
  geoloc::GeolocServer server(*options);
  if (absl::Status s = server.Start(); !s.ok()) {
    std::cerr << "geoloc-server: " << s.message() << "\n";
    return 1;
  }
  std::cout << server.Banner() << "geoloc-server listening on port " << server.port() << std::endl;
  int signal = 0;
  sigwait(&stop_signals, &signal);
  std::cout << "geoloc-server: signal " << signal << ", draining" << std::endl;
  server.Shutdown();
  std::cout << "geoloc-server: stopped" << std::endl;
  return 0;
}

// geoloc-client: the thin client's command line (fly / info / localize); see client/cli.h.
#include <iostream>
#include <string>
#include <vector>

#include "client/cli.h"

int main(int argc, char** argv) {
  return geoloc::RunClientCli(std::vector<std::string>(argv + 1, argv + argc), std::cout,
                              std::cerr);
}

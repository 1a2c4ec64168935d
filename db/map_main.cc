// geoloc-map: create and inspect geoloc map files. All logic is in db/map_cli.cc; run
// `geoloc-map --help` for the commands.
#include <iostream>
#include <string>
#include <vector>

#include "db/map_cli.h"

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  return geoloc::RunMapCli(args, std::cout, std::cerr);
}

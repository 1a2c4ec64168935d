// Command-line front end of geoloc-client: argument parsing and the fly / info / localize
// subcommands. Exit codes: 0 success, 1 failure (message on stderr), 2 usage error.
#pragma once

#include <map>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace geoloc {

struct CliArgs {
  std::vector<std::string> positional;
  std::map<std::string, std::string> flags;  // name without "--" -> value
};

// Parses `--name value` / `--name=value` flags from `known` (all take a value) and
// positional arguments. INVALID_ARGUMENT for an unknown flag or a missing value.
absl::StatusOr<CliArgs> ParseCliArgs(const std::vector<std::string>& args,
                                     const std::set<std::string>& known);

// Runs `geoloc-client <args>` (args exclude the program name); returns the exit code.
int RunClientCli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

}  // namespace geoloc

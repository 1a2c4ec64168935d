// What every geoloc command line shares (CLI11): -h/--help on stdout with exit 0, --version on
// every program and subcommand, usage errors on stderr prefixed with the program name, and the
// exit codes 0 success / 1 failure / 2 usage error. A program builds its CLI::App, calls
// AddVersionFlags once its subcommands exist, then Parse; commands report runtime failures
// through Fail and argument problems found after parsing through UsageError.
#pragma once

#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace geoloc::cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitUsage = 2;

// "<name> <kGeolocVersion>", what --version prints.
std::string VersionText(absl::string_view name);

// Adds --version to `app` and, recursively, to every subcommand added so far (CLI11 inherits
// only the help flag), and the exit-status footer to `app`.
void AddVersionFlags(CLI::App& app);

// Parses `args` (argv without the program name). nullopt: parsed, go on. Otherwise the exit
// code to return at once: kExitOk after printing help or the version on `out`, kExitUsage after
// printing "<program>: <problem>" and a --help hint on `err`.
std::optional<int> Parse(CLI::App& app, const std::vector<std::string>& args, std::ostream& out,
                         std::ostream& err);

// Prints "<program>: <message>" on `err`; returns kExitFailure (runtime failure).
int Fail(std::ostream& err, absl::string_view program, absl::string_view message);
int Fail(std::ostream& err, absl::string_view program, const absl::Status& status);

// Prints "<program>: <message>" and the --help hint on `err`; returns kExitUsage.
int UsageError(std::ostream& err, absl::string_view program, absl::string_view message);

}  // namespace geoloc::cli

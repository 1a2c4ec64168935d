// CLI11 glue shared by the geoloc programs (common/util/cli.h).
#include "common/util/cli.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/version.h"

namespace geoloc::cli {
namespace {

void AddVersionFlagsTo(CLI::App& app, const std::string& version) {
  if (app.get_option_no_throw("--version") == nullptr) {
    app.set_version_flag("--version", version, "Print the version and exit");
  }
  for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
    AddVersionFlagsTo(*sub, version);
  }
}

// The top-level program name, also when `app` is a subcommand.
std::string ProgramName(const CLI::App& app) {
  const CLI::App* root = &app;
  while (root->get_parent() != nullptr) root = root->get_parent();
  return root->get_name();
}

}  // namespace

std::string VersionText(absl::string_view name) { return absl::StrCat(name, " ", kGeolocVersion); }

void AddVersionFlags(CLI::App& app) {
  AddVersionFlagsTo(app, VersionText(app.get_name()));
  app.footer("Exit status: 0 success, 1 failure, 2 usage error.");
}

std::optional<int> Parse(CLI::App& app, const std::vector<std::string>& args, std::ostream& out,
                         std::ostream& err) {
  // CLI11 would report an unknown first word as a missing subcommand; name it instead.
  if (app.get_require_subcommand_min() > 0 && !args.empty() && !args[0].empty() &&
      args[0][0] != '-') {
    std::vector<std::string> names;
    bool known = false;
    for (CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
      names.push_back(sub->get_name());
      known = known || sub->check_name(args[0]);
    }
    if (!known) {
      return UsageError(err, app.get_name(),
                        absl::StrCat("unknown command '", args[0], "' (commands: ",
                                     absl::StrJoin(names, ", "), ")"));
    }
  }
  // CLI11 consumes a vector from the back.
  std::vector<std::string> reversed(args.rbegin(), args.rend());
  try {
    app.parse(reversed);
  } catch (const CLI::CallForHelp&) {
    out << app.help();  // delegates to the subcommand that was selected
    return kExitOk;
  } catch (const CLI::CallForAllHelp&) {
    out << app.help("", CLI::AppFormatMode::All);
    return kExitOk;
  } catch (const CLI::CallForVersion& e) {
    out << e.what() << "\n";
    return kExitOk;
  } catch (const CLI::RequiredError& e) {
    // CLI11 checks requirements before extras; an unknown flag is the more useful complaint.
    const std::vector<std::string> extras = app.remaining(true);
    if (!extras.empty()) {
      return UsageError(err, ProgramName(app),
                        absl::StrCat("unknown argument '", extras.front(), "'"));
    }
    return UsageError(err, ProgramName(app), e.what());
  } catch (const CLI::ParseError& e) {
    return UsageError(err, ProgramName(app), e.what());
  }
  return std::nullopt;
}

int Fail(std::ostream& err, absl::string_view program, absl::string_view message) {
  err << program << ": " << message << "\n";
  return kExitFailure;
}

int Fail(std::ostream& err, absl::string_view program, const absl::Status& status) {
  return Fail(err, program, status.message().empty()
                                ? std::string(absl::StatusCodeToString(status.code()))
                                : std::string(status.message()));
}

int UsageError(std::ostream& err, absl::string_view program, absl::string_view message) {
  err << program << ": " << message << "\n"
      << "Run '" << program << " --help' for usage.\n";
  return kExitUsage;
}

}  // namespace geoloc::cli

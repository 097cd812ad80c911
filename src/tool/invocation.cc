#include "tool/invocation.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <utility>

#include "common/error.h"
#include "common/file_checks.h"
#include "storage/curve_file.h"

namespace apb::tool {
namespace {

std::vector<std::string>& Recorded() {
  static std::vector<std::string> args;
  return args;
}

std::string CommandFile(const std::string& dir) { return dir + "/command.txt"; }

// An argument that names an existing file by a relative path (a backbone, a preset file, a
// dataset), made absolute so that the run can be resumed from any working directory.
std::string Resolved(const std::string& arg) {
  if (arg.empty() || arg.rfind("--", 0) == 0) return arg;
  const bool looks_like_path = arg.find('/') != std::string::npos || arg.ends_with(".h5") ||
                               arg.ends_with(".hdf5") || arg.ends_with(".toml");
  std::error_code ec;
  if (!looks_like_path || !std::filesystem::exists(arg, ec)) return arg;
  return std::filesystem::absolute(arg, ec).lexically_normal().string();
}

}  // namespace

void RecordInvocation(std::vector<std::string> args) { Recorded() = std::move(args); }

void WriteInvocation(const std::string& dir) {
  const auto& args = Recorded();
  std::string text;
  for (size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--resume") {
      ++i;  // and its directory: the file describes the run, not how it was last started
      continue;
    }
    if (args[i].rfind("--resume=", 0) == 0) continue;
    if (args[i].find('\n') != std::string::npos)
      throw Error("argument " + std::to_string(i + 1) + " holds a line break; cannot record it");
    text += Resolved(args[i]) + "\n";
  }
  storage::WriteTextFileAtomically(CommandFile(dir), text);
}

std::vector<std::string> ResumeArguments(const std::string& command, const std::string& dir,
                                         const std::vector<std::string>& changes) {
  const std::string path = CommandFile(dir);
  if (!std::filesystem::exists(path))
    throw Error("--resume " + dir + ": " + path + " not found (not a run directory?)");
  RequireRegularFile(path, "--resume " + dir);  // a FIFO would block the read forever
  std::ifstream in(path);
  if (!in) throw Error("--resume " + dir + ": cannot read " + path);
  std::vector<std::string> args;
  for (std::string line; std::getline(in, line);) args.push_back(line);
  if (args.empty()) throw Error("--resume " + dir + ": " + path + " is empty");
  if (args[0] != command) {
    throw Error("--resume " + dir + ": that run was made by 'apb " + args[0] + "', not 'apb " +
                command + "'");
  }
  // the run continues where it is now, even if its directory was moved; options given again
  // replace the stored ones (an option's value is the next word unless that is an option)
  auto is_option = [](const std::string& a) { return a.rfind("--", 0) == 0; };
  std::vector<std::string> replaced = {"--out"};
  for (const std::string& c : changes)
    if (is_option(c)) replaced.push_back(c);
  std::vector<std::string> kept;
  for (size_t i = 0; i < args.size(); ++i) {
    if (std::find(replaced.begin(), replaced.end(), args[i]) != replaced.end()) {
      if (i + 1 < args.size() && !is_option(args[i + 1])) ++i;
    } else if (args[i].rfind("--out=", 0) != 0) {
      kept.push_back(args[i]);
    }
  }
  args = std::move(kept);
  args.insert(args.end(), changes.begin(), changes.end());
  args.push_back("--resume");
  args.push_back(dir);
  return args;
}

}  // namespace apb::tool

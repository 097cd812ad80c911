// The command line a run was started with, kept in its run directory (DIR/command.txt, one
// argument per line) so that `apb <command> --resume DIR` alone continues it.
#pragma once

#include <string>
#include <vector>

namespace apb::tool {

// Remembers the arguments of this run (the command first) for WriteInvocation: argv[1..], or
// for `--resume DIR` alone the arguments ResumeArguments rebuilt.
void RecordInvocation(std::vector<std::string> args);

// Writes DIR/command.txt atomically from the recorded arguments, less any --resume DIR; a
// resumed or extended run thus records the command line that continues it.
void WriteInvocation(const std::string& dir);

// The arguments to parse for `apb <command> --resume DIR [--option value ...]`: the stored
// command line of DIR (the command first, its --out dropped), with every option given again
// in `changes` replaced by its new value (`--steps 50000` extends a run), plus --resume DIR.
// Throws apb::Error naming the file if it is missing, empty, unreadable, or was written by
// another command.
std::vector<std::string> ResumeArguments(const std::string& command, const std::string& dir,
                                         const std::vector<std::string>& changes = {});

}  // namespace apb::tool

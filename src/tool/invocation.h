// The command line a run was started with, kept in its run directory (DIR/command.txt, one
// argument per line) so that `apb <command> --resume DIR` alone continues it.
#pragma once

#include <string>
#include <vector>

namespace apb::tool {

// Remembers this process's arguments (argv[1..]) for WriteInvocation.
void RecordInvocation(int argc, char** argv);

// Writes DIR/command.txt atomically from the recorded arguments; a resumed run (one given
// --resume) keeps the file its first run wrote.
void WriteInvocation(const std::string& dir);

// The arguments to parse for `apb <command> --resume DIR [--option value ...]`: the stored
// command line of DIR (the command first, its --out dropped), with every option given again
// in `changes` replaced by its new value (`--steps 50000` extends a run), plus --resume DIR.
// Throws apb::Error naming the file if it is missing, empty, unreadable, or was written by
// another command.
std::vector<std::string> ResumeArguments(const std::string& command, const std::string& dir,
                                         const std::vector<std::string>& changes = {});

}  // namespace apb::tool

#pragma once
// The flow4d command as a user runs it (FLOW4D_CLI_PATH, stdout and stderr together): its exit status and
// what it printed, for tests that hold a command to a clear message and a non-zero exit.
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace flow4d::test {

struct CliRun {
  int status;  // the exit status, -1 when the command did not exit normally
  std::string out;
};

inline CliRun run_cli(const std::string& args) {
  FILE* p = popen((std::string(FLOW4D_CLI_PATH) + " " + args + " 2>&1").c_str(), "r");
  std::string out;
  char buf[512];
  while (p && fgets(buf, sizeof buf, p)) out += buf;
  const int st = p ? pclose(p) : -1;
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

}  // namespace flow4d::test

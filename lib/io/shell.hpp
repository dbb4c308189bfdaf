#pragma once
// Running a shell command and reading a text file whole, for the tools and tests that drive
// stage executables.
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace percola {

// A shell command's exit status (-1 if it did not exit normally).
inline int run_command(const std::string& command) {
  const int status = std::system(command.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A whole text file ("" if it cannot be read).
inline std::string slurp(const std::string& path) {
  std::string text;
  FILE* f = std::fopen(path.c_str(), "r");
  char buf[4096];
  while (f && std::fgets(buf, sizeof buf, f)) text += buf;
  if (f) std::fclose(f);
  return text;
}

}  // namespace percola

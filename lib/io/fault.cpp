#include "io/fault.hpp"

#include <signal.h>

#include <cstdlib>
#include <cstring>
#include <map>
#include <string>

namespace percola::io {
namespace {

struct Plan {
  std::string point;
  long long at = 0;
  long long passages = 0;
  Plan() {
    const char* env = std::getenv("PERCOLA_FAULT");
    if (!env || !*env) return;
    const std::string text(env);
    const auto colon = text.rfind(':');
    point = text.substr(0, colon);
    at = colon == std::string::npos ? 1 : std::atoll(text.c_str() + colon + 1);
  }
};

Plan& plan() {
  static Plan p;
  return p;
}

}  // namespace

void fault_point(const char* name) {
  Plan& p = plan();
  if (p.point.empty() || p.point != name) return;
  if (++p.passages == p.at) ::raise(SIGKILL);
}

}  // namespace percola::io

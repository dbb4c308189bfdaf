#pragma once
// Small scenes for the engine tests (lib/scene/small_scenes.hpp), and the helpers of the
// tests that run a stage.
#include <string>

#include "io/shell.hpp"
#include "scene/small_scenes.hpp"

namespace percola::test {

using percola::run_command;
using percola::slurp;
using scenes::elastic_gas;
using scenes::empty_system;
using scenes::sphere_mass;

// Runs a stage's command line (its output discarded) and kills it (SIGKILL: no chance to
// clean up) as soon as the checkpoint file `checkpoint` exists, which a stage writes whole
// and then renames; or after `max_seconds`, or not at all if it ends first. A kill at a
// fixed time would find a faster build already done.
inline void kill_at_first_checkpoint(const std::string& command, const std::string& checkpoint,
                                     int max_seconds = 60) {
  run_command("(" + command + ") > /dev/null 2>&1 & p=$!; i=0; while [ ! -e '" + checkpoint +
              "' ] && [ $i -lt " + std::to_string(100 * max_seconds) +
              " ] && kill -0 $p 2>/dev/null; do sleep 0.01; i=$((i+1)); done; kill -KILL $p 2>/dev/null; wait $p");
}

}  // namespace percola::test

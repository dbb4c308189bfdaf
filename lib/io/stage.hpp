#pragma once
// What every stage executable shares: one-line errors with a non-zero exit, and the
// resolved configuration as text for the output's `config` attribute.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <functional>
#include <string>

namespace percola::io {

// Runs `body`, turning any exception into "percola-<stage>: error: <message>" and exit 1.
inline int run_stage(const std::string& stage, const std::function<int()>& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "percola-%s: error: %s\n", stage.c_str(), e.what());
    return 1;
  }
}

// Every option with its final value (defaults included), in CLI11 config-file syntax, so
// that the text can be fed back with --config.
inline std::string resolved_config(const CLI::App& app) { return app.config_to_str(true, false); }

}  // namespace percola::io

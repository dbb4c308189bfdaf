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

// A single-valued option given twice takes its last value, so that a study's general
// options can be followed by more specific ones (`--passes 500 ... --passes 2000`). Call
// after the options are declared, before parsing; list options keep their own policy.
inline void last_value_wins(CLI::App& app) {
  for (CLI::Option* o : app.get_options())
    if (o->get_items_expected_max() == 1 && o->get_expected_min() >= 0)
      o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

}  // namespace percola::io

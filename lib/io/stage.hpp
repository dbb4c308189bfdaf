#pragma once
// The option policy every percola executable shares (the stages through lib/stage, the
// benchmark directly).
#include <CLI/CLI.hpp>

namespace percola::io {

// A single-valued option given twice takes its last value, so that a study's general
// options can be followed by more specific ones (`--passes 500 ... --passes 2000`). Call
// after the options are declared, before parsing; list options keep their own policy.
inline void last_value_wins(CLI::App& app) {
  for (CLI::Option* o : app.get_options())
    if (o->get_items_expected_max() == 1 && o->get_expected_min() >= 0)
      o->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

}  // namespace percola::io

#pragma once
// The stage driver: what every percola stage executable shares, written once
// (docs/model.md, "Stages and files"):
// - option parsing with one error path (`percola-<stage>: error: ...`, exit status 1),
//   config files whose unknown keys are refused, and numeric options range-checked at
//   declaration (validators below);
// - the output: checked before any work (an .h5 path, not a folder, not an input, in a
//   writable folder), locked while the stage runs, its orphan temporaries removed;
// - provenance: the stage, the versions, the configuration (replayable with --config) and,
//   for a checkpoint, the physics options and a hash of each input's data, so that
//   `--resume` refuses a checkpoint made by a different run;
// - the summary record, one ordered list of (key, value, unit) written both to /summary
//   and as the JSON line on stdout.
#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "io/hdf5_file.hpp"

namespace percola::stage {

// ---- option validators (CLI11), each refusing NaN and infinity --------------------------
CLI::Validator finite();
CLI::Validator positive(double max = std::numeric_limits<double>::infinity());      // (0, max]
CLI::Validator non_negative(double max = std::numeric_limits<double>::infinity());  // [0, max]
CLI::Validator between(double lo, double hi);                                      // [lo, hi]

// A whole number option's value as text is checked the same way (e.g. --seed -1 refused).

// ---- the summary record ---------------------------------------------------------------------
class Summary {
 public:
  // A group of named numbers (e.g. P_p per size ratio): attributes KEY_NAME in HDF5, a
  // nested object {"NAME": value, ...} under KEY in JSON.
  using Numbers = std::vector<std::pair<std::string, double>>;
  using Value = std::variant<double, std::int64_t, bool, std::string, Numbers>;
  struct Entry {
    std::string key;
    Value value;
    std::string unit;  // "" for text and flags, "1" for pure numbers
  };
  Summary& add(const std::string& key, double v, const std::string& unit = "1");
  Summary& add(const std::string& key, std::int64_t v, const std::string& unit = "1");
  Summary& add(const std::string& key, int v, const std::string& unit = "1") { return add(key, std::int64_t(v), unit); }
  Summary& add(const std::string& key, std::uint64_t v, const std::string& unit = "1") {
    return add(key, std::int64_t(v), unit);
  }
  Summary& add(const std::string& key, bool v);
  Summary& add(const std::string& key, const std::string& v);
  Summary& add(const std::string& key, const char* v) { return add(key, std::string(v)); }
  Summary& add(const std::string& key, Numbers v, const std::string& unit = "1");
  // Attributes of `group` (flags as 0/1 integers) and a `units` attribute naming each unit.
  void write(h5::File& f, const std::string& group = "/summary") const;
  // One JSON object on one line; `leading` key/values (e.g. "stage", "out") come first.
  std::string json(const std::vector<std::pair<std::string, std::string>>& leading = {}) const;
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  std::vector<Entry> entries_;
};

// ---- the stage -----------------------------------------------------------------------------------
class Stage {
 public:
  // `name` is the short name ("prepare"): messages start with "percola-<name>: ".
  Stage(std::string name, CLI::App& app);
  ~Stage();
  Stage(const Stage&) = delete;
  Stage& operator=(const Stage&) = delete;

  const std::string& name() const { return name_; }
  CLI::App& app() { return app_; }

  // Option classes for --resume (names without dashes). Physics options (all others) must
  // match the checkpoint's; stopping options may extend a run; output-only options may change.
  // --in, --out, --config, --resume, --threads, --quiet and --checkpoint-every are output-only.
  void stopping_options(std::vector<std::string> names);
  void output_options(std::vector<std::string> names);

  // Parses the command line. Returns an exit status when main should return at once
  // (0 after --help, 1 after a parse error, its one line printed), otherwise nullopt.
  std::optional<int> parse(int argc, char** argv);

  // Runs `body` with the one error path: an exception becomes one line and exit status 1.
  int run(const std::function<void()>& body);

  // Claims the output before any work: `out` must end in `extension`, must not be a
  // folder or the same file as any of `inputs`, and its folder must exist and be writable.
  // Takes the output's lock (OUT.lock, flock; released and removed at exit) and removes
  // orphan temporaries of OUT and of its checkpoint, whatever process left them.
  void claim_output(const std::string& out, const std::vector<std::string>& inputs = {},
                    const std::string& extension = ".h5");
  const std::string& out() const { return out_; }
  std::string checkpoint_path() const { return out_ + ".ckpt.h5"; }

  // The data hash of an input (HDF5: its datasets' values; other files: their bytes),
  // recorded in checkpoints under `label`.
  void record_input(const std::string& label, const std::string& path);

  // Resume-or-start: with `resume` and a checkpoint present, the checkpoint opened and
  // checked against this run (check_resume); otherwise nothing (start afresh).
  std::optional<h5::File> open_checkpoint(bool resume) const;
  // Writes the checkpoint atomically: provenance (`<name>-checkpoint`), then `body`; then
  // its XDMF sidecar (io/xdmf.hpp).
  void write_checkpoint(const std::function<void(h5::File&)>& body) const;
  // Writes the output atomically: provenance (`<name>`), `body`, the summary record; then
  // finish_output, and prints the summary's JSON line with `leading` keys first.
  void write_output(const Summary& summary, const std::function<void(h5::File&)>& body,
                    const std::vector<std::pair<std::string, std::string>>& leading = {}) const;
  // Commits the output file `f`, writes its XDMF sidecar where it holds particles, and
  // removes the checkpoint with its sidecar.
  void finish_output(h5::File& f) const;

  // Every option with a value, in CLI11 config syntax (replayable with --config).
  std::string config() const;
  // The physics options' lines only.
  std::string physics_config() const;

  // Root attributes stage, format_version, percola_version, config, slurm ids; for a
  // checkpoint (`checkpoint` true) also physics_options and input_hashes.
  void write_provenance(h5::File& f, const std::string& stage_attr, bool checkpoint = false) const;
  // Throws an Error naming the first physics option or input that differs from the
  // checkpoint's record.
  void check_resume(const h5::File& checkpoint) const;

  // "percola-<name>: <text>" on stderr unless quiet.
  void note(const std::string& text) const;
  void set_quiet(bool q) { quiet_ = q; }

 private:
  std::string name_;
  CLI::App& app_;
  std::set<std::string> stopping_, output_;
  std::string out_;
  std::vector<std::pair<std::string, std::string>> inputs_;  // label, hash
  std::string lock_path_;
  int lock_fd_ = -1;
  bool quiet_ = false;
  void release_lock() noexcept;
};

// The first line of a message, for one-line errors.
std::string one_line(const std::string& text);
// A number for messages: 6 significant digits, never 300 of them.
std::string number(double v);

}  // namespace percola::stage

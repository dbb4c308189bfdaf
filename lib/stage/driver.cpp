#include "stage/driver.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <new>
#include <sstream>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "io/format.hpp"
#include "io/json.hpp"
#include "io/provenance.hpp"
#include "io/stage.hpp"
#include "io/xdmf.hpp"

namespace percola::stage {
namespace fs = std::filesystem;

std::string one_line(const std::string& text) {
  std::string s = text;
  for (auto& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::string number(double v) { return io::number(v); }

// ---- validators ----------------------------------------------------------------------------
namespace {

bool parse_number(const std::string& text, double& v) {
  if (text.empty()) return false;
  char* end = nullptr;
  v = std::strtod(text.c_str(), &end);
  return end && *end == '\0';
}

CLI::Validator range_validator(double lo, double hi, bool lo_open, const std::string& what) {
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        double v = 0;
        if (!parse_number(text, v)) return "'" + text + "' is not a number";
        if (!std::isfinite(v)) return "must be a finite number, got " + text;
        const bool ok = (lo_open ? v > lo : v >= lo) && v <= hi;
        if (!ok) return "must be " + what + ", got " + text;
        return std::string();
      },
      what);
}

}  // namespace

CLI::Validator finite() {
  const double inf = std::numeric_limits<double>::infinity();
  return range_validator(-inf, inf, false, "a finite number");
}

CLI::Validator positive(double max) {
  return range_validator(0, max, true, std::isfinite(max) ? "in (0, " + number(max) + "]" : "> 0");
}

CLI::Validator non_negative(double max) {
  return range_validator(0, max, false, std::isfinite(max) ? "in [0, " + number(max) + "]" : ">= 0");
}

CLI::Validator between(double lo, double hi) {
  return range_validator(lo, hi, false, "in [" + number(lo) + ", " + number(hi) + "]");
}

// ---- summary -------------------------------------------------------------------------------
Summary& Summary::add(const std::string& key, double v, const std::string& unit) {
  entries_.push_back({key, v, unit});
  return *this;
}
Summary& Summary::add(const std::string& key, std::int64_t v, const std::string& unit) {
  entries_.push_back({key, v, unit});
  return *this;
}
Summary& Summary::add(const std::string& key, bool v) {
  entries_.push_back({key, v, ""});
  return *this;
}
Summary& Summary::add(const std::string& key, const std::string& v) {
  entries_.push_back({key, v, ""});
  return *this;
}

Summary& Summary::add(const std::string& key, Numbers v, const std::string& unit) {
  entries_.push_back({key, std::move(v), unit});
  return *this;
}

void Summary::write(h5::File& f, const std::string& group) const {
  std::string units;
  for (const auto& e : entries_) {
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, bool>) f.set_attr(group, e.key, std::int64_t(v));
          else if constexpr (std::is_same_v<T, Numbers>)
            for (const auto& [name, x] : v) f.set_attr(group, e.key + "_" + name, x);
          else f.set_attr(group, e.key, v);
        },
        e.value);
    if (!e.unit.empty() && e.unit != "1") units += (units.empty() ? "" : ", ") + e.key + " " + e.unit;
  }
  f.set_attr(group, "units", units.empty() ? std::string("all dimensionless") : units);
}

std::string Summary::json(const std::vector<std::pair<std::string, std::string>>& leading) const {
  io::JsonLine j;
  for (const auto& [k, v] : leading) j.add(k, v);
  for (const auto& e : entries_) std::visit([&](const auto& v) { j.add(e.key, v); }, e.value);
  return j.str();
}

// ---- the stage -----------------------------------------------------------------------------------
namespace {
// OpenMP's waiting (docs/model.md, "Threads"): GNU OpenMP threads spin for a long while at
// every barrier before they sleep, which on a machine with other work keeps a core busy for
// nothing and, with a descheduled partner, makes a step several times slower. The stages
// spin briefly instead. libgomp reads its settings once, when it is loaded, so a stage whose
// environment names neither OMP_WAIT_POLICY nor GOMP_SPINCOUNT (the user's choice wins)
// starts itself again with GOMP_SPINCOUNT set, before any work.
constexpr const char* kSpinCount = "10000";
void settle_openmp_waiting(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") || std::getenv("GOMP_SPINCOUNT") || !argv || !argv[0]) return;
  if (setenv("GOMP_SPINCOUNT", kSpinCount, 1) != 0) return;
  execv("/proc/self/exe", argv);
  unsetenv("GOMP_SPINCOUNT");  // no /proc: the runtime's default
}
}  // namespace

Stage::Stage(std::string name, CLI::App& app) : name_(std::move(name)), app_(app) {
  output_ = {"in", "out", "config", "resume", "threads", "quiet", "checkpoint-every", "help"};
}

Stage::~Stage() { release_lock(); }

void Stage::stopping_options(std::vector<std::string> names) { stopping_.insert(names.begin(), names.end()); }
void Stage::output_options(std::vector<std::string> names) { output_.insert(names.begin(), names.end()); }

std::optional<int> Stage::parse(int argc, char** argv) {
  settle_openmp_waiting(argv);
  try {
    app_.allow_config_extras(false);  // a typo in a config file is an error, not ignored
    io::last_value_wins(app_);
    app_.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app_.exit(e);  // --help
    std::string text = one_line(e.what());
    const std::string unknown = "INI was not able to parse ";
    if (text.compare(0, unknown.size(), unknown) == 0)
      text = "the config file has an unknown option '" + text.substr(unknown.size()) + "' (see --help)";
    std::fprintf(stderr, "percola-%s: error: %s\n", name_.c_str(), text.c_str());
    return 1;
  }
  return std::nullopt;
}

int Stage::run(const std::function<void()>& body) {
  try {
    body();
    release_lock();
    return 0;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "percola-%s: error: out of memory (an option asks for more than this machine has)\n",
                 name_.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "percola-%s: error: %s\n", name_.c_str(), one_line(e.what()).c_str());
  }
  release_lock();
  return 1;
}

void Stage::claim_output(const std::string& out, const std::vector<std::string>& inputs,
                         const std::string& extension) {
  if (out.empty()) throw Error("--out is empty");
  if (fs::path(out).extension() != extension) throw Error("--out must end in " + extension + ": " + out);
  std::error_code ec;
  if (fs::is_directory(out, ec)) throw Error("--out " + out + " is a folder, not a file");
  for (const auto& in : inputs) {
    if (in.empty()) continue;
    const bool same = fs::exists(in, ec) && fs::exists(out, ec) ? fs::equivalent(in, out, ec)
                                                                 : fs::weakly_canonical(in, ec) == fs::weakly_canonical(out, ec);
    if (same) throw Error("--out " + out + " is the same file as the input " + in + "; choose another --out");
  }
  const fs::path parent = fs::path(out).parent_path();
  const std::string folder = parent.empty() ? std::string(".") : parent.string();
  if (!fs::is_directory(folder, ec)) throw Error("the folder of --out does not exist: " + folder);
  out_ = out;
  lock_path_ = out + ".lock";
  for (int attempt = 0; attempt < 8; ++attempt) {
    const int fd = ::open(lock_path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) {
      const int e = errno;
      lock_path_.clear();
      throw Error("cannot write in the folder of --out (" + folder + "): " + std::strerror(e));
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      ::close(fd);
      lock_path_.clear();
      throw Error(out + " is being written by another percola process (its lock " + out + ".lock is held)");
    }
    // The lock file may have been removed and made anew by a process that finished in
    // between: hold the lock only on the file that is there now.
    struct stat held {}, there {};
    if (::fstat(fd, &held) == 0 && ::stat(lock_path_.c_str(), &there) == 0 && held.st_ino == there.st_ino &&
        held.st_dev == there.st_dev) {
      lock_fd_ = fd;
      break;
    }
    ::close(fd);
  }
  if (lock_fd_ < 0) throw Error("cannot lock " + out);
  int removed = 0;
  for (const auto& p : {out, checkpoint_path()}) {
    removed += io::remove_orphan_temporaries(p);
    for (const auto& sidecar : io::sidecar_paths(p)) removed += io::remove_orphan_temporaries(sidecar);
  }
  if (removed > 0) note("removed " + std::to_string(removed) + " temporary file(s) left by an interrupted run");
}

void Stage::release_lock() noexcept {
  if (lock_fd_ >= 0) {
    ::unlink(lock_path_.c_str());
    ::close(lock_fd_);
    lock_fd_ = -1;
  }
}

void Stage::record_input(const std::string& label, const std::string& path) {
  std::string hash;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw Error("input not found: " + path);
  if (fs::path(path).extension() == ".h5") {
    hash = h5::File::open(path).data_hash();
  } else {
    std::ifstream in(path, std::ios::binary);
    std::uint64_t h = 1469598103934665603ull;
    char c;
    while (in.get(c)) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
    char text[24];
    std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
    hash = text;
  }
  inputs_.emplace_back(label, hash);
}

namespace {

// key=value lines of a CLI11 config text, in order.
std::vector<std::pair<std::string, std::string>> config_lines(const std::string& text) {
  std::vector<std::pair<std::string, std::string>> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    lines.emplace_back(line.substr(0, eq), line.substr(eq + 1));
  }
  return lines;
}

std::map<std::string, std::string> as_map(const std::vector<std::pair<std::string, std::string>>& v) {
  return {v.begin(), v.end()};
}

}  // namespace

std::string Stage::config() const {
  // Options left without a value (an override not given) are left out, so that the text
  // replays through --config.
  std::string text;
  for (const auto& [k, v] : config_lines(app_.config_to_str(true, false)))
    if (v != "\"\"" && !v.empty()) text += k + "=" + v + "\n";
  return text;
}

std::string Stage::physics_config() const {
  std::string text;
  for (const auto& [k, v] : config_lines(config()))
    if (!stopping_.count(k) && !output_.count(k)) text += k + "=" + v + "\n";
  return text;
}

void Stage::write_provenance(h5::File& f, const std::string& stage_attr, bool checkpoint) const {
  io::write_provenance(f, stage_attr, config());
  if (!checkpoint) return;
  f.set_attr("/", "physics_options", physics_config());
  std::string hashes;
  for (const auto& [label, hash] : inputs_) hashes += label + "=" + hash + "\n";
  f.set_attr("/", "input_hashes", hashes);
}

void Stage::check_resume(const h5::File& ckpt) const {
  const std::string remove = "; remove it to start afresh, or resume with the options it was made with";
  if (!ckpt.has_attr("/", "physics_options") || !ckpt.has_attr("/", "input_hashes"))
    throw Error(ckpt.path() + " has no record of the run that wrote it (an older percola)" + remove);
  const auto before = config_lines(ckpt.attr_string("/", "physics_options"));
  const auto now = config_lines(physics_config());
  const auto before_map = as_map(before), now_map = as_map(now);
  auto differ = [&](const std::string& key) {
    const auto b = before_map.find(key), n = now_map.find(key);
    const std::string bv = b == before_map.end() ? "(not given)" : b->second;
    const std::string nv = n == now_map.end() ? "(not given)" : n->second;
    // An option that a later percola added, at its default now, is what the older run did.
    if (b == before_map.end() && n != now_map.end()) {
      const CLI::Option* opt = app_.get_option_no_throw("--" + key);
      if (opt && opt->get_default_str() == nv) return;
    }
    if (bv != nv)
      throw Error(ckpt.path() + " was written by a run with --" + key + " " + bv + ", not --" + key + " " + nv + remove);
  };
  for (const auto& [k, v] : now) differ(k);
  for (const auto& [k, v] : before) differ(k);
  const auto hashes = as_map(config_lines(ckpt.attr_string("/", "input_hashes")));
  for (const auto& [label, hash] : inputs_) {
    const auto it = hashes.find(label);
    if (it == hashes.end() || it->second != hash)
      throw Error(ckpt.path() + " was made from other input data than --" + label + " has now (data hash " +
                  (it == hashes.end() ? std::string("none") : it->second) + ", now " + hash + ")" + remove);
  }
}

std::optional<h5::File> Stage::open_checkpoint(bool resume) const {
  const std::string ckpt = checkpoint_path();
  if (!fs::exists(ckpt)) return std::nullopt;
  if (!resume) {
    std::fprintf(stderr, "percola-%s: %s is there, but without --resume this run starts afresh and will replace it\n",
                 name_.c_str(), ckpt.c_str());
    return std::nullopt;
  }
  auto f = h5::File::open(ckpt);
  check_resume(f);
  return f;
}

// The old sidecar goes first, so that a kill between the two writes leaves the new file
// with no sidecar rather than with one that describes the file it replaced.
namespace {
// The sidecars' texts come from the file while it is still open (no re-reading after the
// commit); a sidecar that cannot be made or written is a warning: the HDF5 file is
// complete, and a viewer's description is not worth failing the run.
void commit_with_sidecar(h5::File& f) {
  std::vector<std::pair<std::string, std::string>> sidecars;
  try {
    sidecars = io::xdmf_sidecars(f);
  } catch (const Error& e) {
    std::fprintf(stderr, "percola: warning: no XDMF sidecar for %s: %s\n", f.path().c_str(), e.what());
  }
  std::error_code ec;
  for (const auto& sidecar : io::sidecar_paths(f.path())) fs::remove(sidecar, ec);
  f.commit();
  for (const auto& [path, text] : sidecars) {
    try {
      io::write_file_atomically(path, text, "sidecar_");
    } catch (const Error& e) {
      std::fprintf(stderr, "percola: warning: no XDMF sidecar %s: %s\n", path.c_str(), e.what());
    }
  }
}
}  // namespace

void Stage::write_checkpoint(const std::function<void(h5::File&)>& body) const {
  auto f = h5::File::create(checkpoint_path());
  write_provenance(f, name_ + "-checkpoint", true);
  body(f);
  commit_with_sidecar(f);
}

void Stage::write_output(const Summary& summary, const std::function<void(h5::File&)>& body,
                         const std::vector<std::pair<std::string, std::string>>& leading) const {
  auto f = h5::File::create(out_);
  write_provenance(f, name_);
  body(f);
  summary.write(f);
  finish_output(f);
  std::cout << summary.json(leading) << std::endl;
}

void Stage::finish_output(h5::File& f) const {
  commit_with_sidecar(f);
  std::error_code ec;
  fs::remove(checkpoint_path(), ec);
  for (const auto& sidecar : io::sidecar_paths(checkpoint_path())) fs::remove(sidecar, ec);
}

void Stage::note(const std::string& text) const {
  if (!quiet_) std::fprintf(stderr, "percola-%s: %s\n", name_.c_str(), text.c_str());
}

}  // namespace percola::stage

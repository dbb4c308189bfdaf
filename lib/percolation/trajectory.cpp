#include "percolation/trajectory.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "core/error.hpp"
#include "io/fault.hpp"

namespace percola::percolation {
namespace {

// The store's header: a line naming the format and the frame size, padded to kHeader bytes.
constexpr std::size_t kHeader = 64;

std::string header_text(std::size_t frame_bytes) {
  std::string h = "percola trajectory store 1, frame bytes " + std::to_string(frame_bytes) + "\n";
  h.resize(kHeader, ' ');
  h.back() = '\n';
  return h;
}

template <class T>
void put(std::vector<unsigned char>& b, const T& v) {
  const auto* p = reinterpret_cast<const unsigned char*>(&v);
  b.insert(b.end(), p, p + sizeof v);
}

void write_all(int fd, const unsigned char* data, std::size_t n, const std::string& path) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) throw Error("cannot write the trajectory store " + path + ": " + std::strerror(errno));
    data += w, n -= std::size_t(w);
  }
}

}  // namespace

void validate(const TrajectoryOptions& o, std::int64_t active_fines) {
  if (!std::isfinite(o.every) || o.every < 0) throw Error("--trajectory-every must be >= 0 (simulated s)");
  if (o.fines < 0 || o.fines > active_fines)
    throw Error("--trajectory-fines must be from 0 (every fine) to --active-fines (" + std::to_string(active_fines) + ")");
  if (!std::isfinite(o.max_mb) || !(o.max_mb > 0)) throw Error("--trajectory-max-mb must be positive");
}

Trajectory::Trajectory(const TrajectoryOptions& o, std::size_t active_fines, const Particles& p) : options_(o) {
  if (!enabled()) return;
  fines_ = o.fines > 0 ? std::size_t(o.fines) : active_fines;
  bed_indices(p);
}

void Trajectory::bed_indices(const Particles& p) {
  bed_.clear();
  if (!options_.bed) return;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.kind_of(i) != Kind::Fine) bed_.push_back(i);
}

std::size_t Trajectory::frame_bytes() const { return 8 + 32 * fines_ + 24 * bed_.size(); }

std::uint64_t Trajectory::max_frames() const {
  if (!enabled()) return 0;
  const double by_size = std::floor(options_.max_mb * 1e6 / double(frame_bytes()));
  return std::min<std::uint64_t>(kMaxTrajectoryFrames, std::uint64_t(std::max(1.0, by_size)));
}

void Trajectory::record(double t, const std::function<Vec3d(std::size_t)>& position,
                        const std::function<std::int64_t(std::size_t)>& pass, const Particles& p) {
  if (!enabled() || cut()) return;
  put(buffer_, t);
  for (std::size_t k = 0; k < fines_; ++k) put(buffer_, pass(k));
  for (std::size_t k = 0; k < fines_; ++k) {
    const Vec3d r = position(k);
    put(buffer_, r.x), put(buffer_, r.y), put(buffer_, r.z);
  }
  for (std::size_t i : bed_) put(buffer_, p.x[i]), put(buffer_, p.y[i]), put(buffer_, p.z[i]);
  ++buffered_;
  if (!store_.empty() && buffer_.size() >= kFlushBytes) flush();
}

void Trajectory::attach(const std::string& store, bool fresh) {
  if (!enabled()) return;
  store_ = store;
  const std::string head = header_text(frame_bytes());
  if (fresh) {
    if (stored_ != 0) throw Error("internal: a fresh trajectory store for a recorder that has stored frames");
    const int fd = ::open(store.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) throw Error("cannot create the trajectory store " + store + ": " + std::strerror(errno));
    try {
      write_all(fd, reinterpret_cast<const unsigned char*>(head.data()), head.size(), store);
    } catch (...) {
      ::close(fd);
      throw;
    }
    ::close(fd);
    return;
  }
  const std::string remove = "; remove the checkpoint to start afresh";
  const int fd = ::open(store.c_str(), O_RDWR | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) throw Error("the checkpoint's trajectory store " + store + " cannot be opened (" + std::strerror(errno) + ")" + remove);
  std::string got(kHeader, '\0');
  struct stat st {};
  const bool ok = ::read(fd, got.data(), kHeader) == ssize_t(kHeader) && got == head && ::fstat(fd, &st) == 0;
  const off_t need = off_t(kHeader + stored_ * frame_bytes());
  const bool long_enough = ok && st.st_size >= need;
  const bool cut_back = long_enough && ::ftruncate(fd, need) == 0 && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) throw Error("the trajectory store " + store + " is not the checkpoint's (other header)" + remove);
  if (!long_enough)
    throw Error("the trajectory store " + store + " holds fewer frames than the checkpoint recorded (" +
                std::to_string(stored_) + ")" + remove);
  if (!cut_back) throw Error("cannot cut the trajectory store " + store + " back to its checkpoint");
}

void Trajectory::flush() {
  if (!enabled() || buffered_ == 0) return;
  if (store_.empty()) throw Error("internal: the trajectory has no store");
  const int fd = ::open(store_.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC | O_NOFOLLOW);
  if (fd < 0) throw Error("cannot open the trajectory store " + store_ + ": " + std::strerror(errno));
  try {
    const std::size_t half = buffer_.size() / 2;
    write_all(fd, buffer_.data(), half, store_);
    io::fault_point("trajectory_write");
    write_all(fd, buffer_.data() + half, buffer_.size() - half, store_);
    if (::fsync(fd) != 0) throw Error("cannot sync the trajectory store " + store_ + ": " + std::strerror(errno));
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  stored_ += buffered_;
  buffered_ = 0;
  buffer_.clear();
}

void Trajectory::write_state(h5::File& f, const std::string& g) const {
  if (buffered_ != 0) throw Error("internal: a trajectory checkpoint with unstored frames");
  f.set_attr(g, "every", options_.every);
  f.set_attr(g, "fines", std::int64_t(fines_));
  f.set_attr(g, "fines_option", options_.fines);
  f.set_attr(g, "bed", std::int64_t(options_.bed));
  f.set_attr(g, "max_mb", options_.max_mb);
  f.set_attr(g, "frames_stored", std::int64_t(stored_));
  f.set_attr(g, "frame_bytes", std::int64_t(frame_bytes()));
  f.set_attr(g, "units", "every s, max_mb 10^6 bytes, frame_bytes bytes");
}

void Trajectory::read_state(const h5::File& f, const std::string& g, const Particles& p) {
  options_.every = f.attr_double(g, "every");
  options_.fines = f.attr_int(g, "fines_option");
  options_.bed = f.attr_int(g, "bed") != 0;
  options_.max_mb = f.attr_double(g, "max_mb");
  fines_ = std::size_t(f.attr_int(g, "fines"));
  bed_indices(p);
  stored_ = std::uint64_t(f.attr_int(g, "frames_stored"));
  buffered_ = 0;
  buffer_.clear();
  if (std::int64_t(frame_bytes()) != f.attr_int(g, "frame_bytes"))
    throw Error(f.path() + ": the trajectory's frames do not match the System it holds");
}

void Trajectory::write_output(h5::File& f, const Particles& p, double fine_radius) const {
  if (!enabled()) return;
  if (buffered_ != 0) throw Error("internal: the trajectory's last frames are not in the store");
  const std::string g = "/trajectory";
  const std::size_t K = fines_, N = bed_.size(), bytes = frame_bytes();
  // Chunks of about 1 MB of each dataset, never more rows than the frames (a short
  // trajectory costs no more than its data); frames are copied in blocks of `block`.
  const std::size_t block = std::clamp<std::size_t>((std::size_t(1) << 20) / bytes, 1, 4096);
  auto chunk = [&](std::size_t row_bytes) {
    return std::clamp<std::size_t>((std::size_t(1) << 20) / std::max<std::size_t>(row_bytes, 1), 1,
                                   std::size_t(std::max<std::uint64_t>(stored_, 1)));
  };
  f.create_rows(g + "/time", {}, false, "s (the System's clock)", chunk(8));
  f.create_rows(g + "/fine_pass", {K}, true, "1 (index into /passes of the pass slot k's fine was in)", chunk(8 * K));
  f.create_rows(g + "/fine_position", {K, 3}, false, "m (slot k's fine, inside the periodic box up to the skin)", chunk(24 * K));
  if (options_.bed)
    f.create_rows(g + "/bed_position", {N, 3}, false, "m (bed and wall particles, in /trajectory/bed_id order)", chunk(24 * N));
  f.write(g + "/fine_radius", std::vector<double>(K, fine_radius), "m");
  if (options_.bed) {
    std::vector<std::uint64_t> id;
    std::vector<std::int32_t> kind;
    std::vector<double> radius;
    for (std::size_t i : bed_) id.push_back(p.id[i]), kind.push_back(p.kind[i]), radius.push_back(p.radius[i]);
    f.write(g + "/bed_id", id, "1 (particle ids, as /particles/id)");
    f.write(g + "/bed_kind", kind, "1 (0 bed, 1 bottom wall, 2 top wall)");
    f.write(g + "/bed_radius", radius, "m");
  }
  const int fd = stored_ > 0 ? ::open(store_.c_str(), O_RDONLY | O_CLOEXEC) : -1;
  if (stored_ > 0 && fd < 0) throw Error("cannot read the trajectory store " + store_ + ": " + std::strerror(errno));
  std::vector<unsigned char> raw;
  for (std::uint64_t done = 0; done < stored_;) {
    const std::uint64_t n = std::min<std::uint64_t>(block, stored_ - done);
    raw.resize(std::size_t(n) * bytes);
    const ssize_t r = ::pread(fd, raw.data(), raw.size(), off_t(kHeader + done * bytes));
    if (r != ssize_t(raw.size())) {
      ::close(fd);
      throw Error("the trajectory store " + store_ + " is shorter than its " + std::to_string(stored_) + " frames");
    }
    std::vector<double> time, fine_xyz, bed_xyz;
    std::vector<std::int64_t> pass;
    for (std::uint64_t q = 0; q < n; ++q) {
      const unsigned char* b = raw.data() + q * bytes;
      auto take = [&](auto& out) {
        using T = typename std::decay_t<decltype(out)>::value_type;
        T v;
        std::memcpy(&v, b, sizeof v);
        b += sizeof v;
        out.push_back(v);
      };
      take(time);
      for (std::size_t k = 0; k < K; ++k) take(pass);
      for (std::size_t k = 0; k < 3 * K; ++k) take(fine_xyz);
      for (std::size_t k = 0; k < 3 * N; ++k) take(bed_xyz);
    }
    f.append_rows(g + "/time", time);
    f.append_rows(g + "/fine_pass", pass);
    f.append_rows(g + "/fine_position", fine_xyz);
    if (options_.bed) f.append_rows(g + "/bed_position", bed_xyz);
    done += n;
  }
  if (fd >= 0) ::close(fd);
  f.set_attr(g, "every", options_.every);
  f.set_attr(g, "frames", std::int64_t(stored_));
  f.set_attr(g, "fines", std::int64_t(K));
  f.set_attr(g, "bed_particles", std::int64_t(N));
  f.set_attr(g, "cut", std::int64_t(cut()));
  f.set_attr(g, "max_frames", std::int64_t(max_frames()));
  f.set_attr(g, "rule",
             "frame n at the first step at or after n * every from the run's start (frame 0 at the start): "
             "the System's time, the first `fines` fine slots' positions and passes, and with bed_particles > 0 "
             "every bed and wall particle's position; cut = 1: recording stopped at max_frames");
  f.set_attr(g, "units", "every s");
}

}  // namespace percola::percolation

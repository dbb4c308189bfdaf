#include "percolation/fines.hpp"

#include <cmath>
#include <limits>

#include "core/error.hpp"

namespace percola::percolation {
namespace {

// Two-way: the fines are System particles (kind Fine), the System's timestep theirs.
class TwoWayFines final : public Fines {
 public:
  void start(System& s, const std::vector<Vec3d>& first, double vx0, double fraction, const FineSetup& f) override {
    mass_ = f.mass;
    std::uint64_t id = s.particles.next_id();
    for (const auto& point : first)
      index_.push_back(s.particles.add(id++, Kind::Fine, f.radius, f.mass, point.x, point.y, point.z, vx0, 0, 0));
    s.set_timestep_fraction(fraction);  // now the fine's Rayleigh time sets it
    s.initialise(false);
    for (auto k : index_) s.particles.fy[k] = -f.mass * s.params.gravity;  // overlapping nothing
  }
  void place(System& s, std::size_t k, const Vec3d& at, double vx0) override {
    const std::size_t i = index_[k];
    s.teleport(i, at.x, at.y, at.z, vx0, 0, 0);
    s.particles.fy[i] = -mass_ * s.params.gravity;  // overlapping nothing: its weight
  }
  void advance(System& s) override { s.step(); }
  Vec3d position(const System& s, std::size_t k) const override {
    const auto& p = s.particles;
    const std::size_t i = index_[k];
    return {p.x[i], p.y[i], p.z[i]};
  }
  double vy(const System& s, std::size_t k) const override { return s.particles.vy[index_[k]]; }
  double dt(const System& s) const override { return s.params.dt; }
  std::int64_t substeps() const override { return 1; }
  // Two-way fines are System particles: their contacts are in the System's statistic.
  double max_overlap_ratio() const override { return std::numeric_limits<double>::quiet_NaN(); }
  void write(h5::File&, const System&) const override {}  // in the System's particles
  void read(const h5::File& f, const System& s, std::size_t n) override {
    index_.clear();
    for (std::size_t k = 0; k < s.particles.size(); ++k)
      if (s.particles.kind_of(k) == Kind::Fine) index_.push_back(k);
    if (index_.size() != n) throw Error(f.path() + ": the System holds a different number of fines");
    for (auto k : index_) mass_ = s.particles.mass[k];
  }

 private:
  std::vector<std::size_t> index_;  // System index of each fine
  double mass_ = 0;
};

// The tracer's and the sub-cycled coupling's fines: TracerFines beside the System.
class SubsteppedFines : public Fines {
 public:
  void start(System& s, const std::vector<Vec3d>& first, double vx0, double fraction, const FineSetup& f) override {
    s.set_timestep_fraction(fraction);
    s.initialise(false);
    const auto& q = s.params;
    const auto& fm = s.material.kind[int(Kind::Fine)];
    const double fine_dt = fraction * rayleigh_time(f.radius, f.density, fm.youngs_modulus, fm.poisson);
    // The skin covers several bed steps of the fastest bed motion (the top wall's).
    const double d = s.box.d, g = q.gravity;
    const double fast = q.gamma_dot * s.gap() + std::sqrt(g * d);
    const double skin = std::max(f.skin * d, 10 * fast * q.dt);
    fines_.configure(s, first.size(), f.radius, f.mass, fine_dt, skin, f.interpolation);
    for (std::size_t k = 0; k < first.size(); ++k) fines_.place(k, first[k].x, first[k].y, first[k].z, vx0, 0, 0, g);
  }
  void place(System& s, std::size_t k, const Vec3d& at, double vx0) override {
    fines_.place(k, at.x, at.y, at.z, vx0, 0, 0, s.params.gravity);
  }
  Vec3d position(const System&, std::size_t k) const override { return {fines_.x[k], fines_.y[k], fines_.z[k]}; }
  double vy(const System&, std::size_t k) const override { return fines_.vy[k]; }
  double dt(const System&) const override { return fines_.fine_dt(); }
  std::int64_t substeps() const override { return fines_.substeps(); }
  double max_overlap_ratio() const override { return fines_.stats().max_overlap_ratio; }
  void write(h5::File& f, const System& s) const override {
    fines_.write(f, "/tracer", s);
    f.set_attr("/tracer", "substeps_per_bed_step", fines_.substeps());
  }
  void read(const h5::File& f, const System& s, std::size_t n) override {
    fines_.read(f, "/tracer", s);
    if (fines_.size() != n) throw Error(f.path() + ": the tracer holds a different number of fines");
  }
  const TracerFines* tracer() const override { return &fines_; }

 protected:
  TracerFines fines_;
  BedStepStart start_;
};

class TracerCoupling final : public SubsteppedFines {
 public:
  void advance(System& s) override {
    start_.capture(s);
    s.step();
    fines_.advance(s, start_);
  }
};

class SubcycledCoupling final : public SubsteppedFines {
 public:
  void advance(System& s) override {
    start_.capture(s);
    s.begin_step();
    fines_.subcycle(s, start_);
    s.end_step();
  }
};

}  // namespace

std::unique_ptr<Fines> make_fines(Coupling c) {
  switch (c) {
    case Coupling::TwoWay: return std::make_unique<TwoWayFines>();
    case Coupling::Tracer: return std::make_unique<TracerCoupling>();
    case Coupling::Subcycled: return std::make_unique<SubcycledCoupling>();
  }
  throw Error("internal: unknown coupling");
}

}  // namespace percola::percolation

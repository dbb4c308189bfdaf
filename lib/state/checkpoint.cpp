#include "state/checkpoint.hpp"

#include <cmath>
#include <sstream>

#include "core/error.hpp"
#include "io/provenance.hpp"

namespace percola {


namespace {
std::vector<double> interleave(const std::vector<double>& a, const std::vector<double>& b,
                               const std::vector<double>& c) {
  std::vector<double> out(a.size() * 3);
  for (std::size_t k = 0; k < a.size(); ++k) {
    out[3 * k] = a[k];
    out[3 * k + 1] = b[k];
    out[3 * k + 2] = c[k];
  }
  return out;
}

void split(const std::vector<double>& in, std::vector<double>& a, std::vector<double>& b,
           std::vector<double>& c) {
  const std::size_t n = in.size() / 3;
  a.resize(n), b.resize(n), c.resize(n);
  for (std::size_t k = 0; k < n; ++k) a[k] = in[3 * k], b[k] = in[3 * k + 1], c[k] = in[3 * k + 2];
}

std::vector<double> read_n3(const h5::File& f, const std::string& name, std::size_t n) {
  const auto shape = f.shape(name);
  if (shape.size() != 2 || shape[0] != n || shape[1] != 3)
    throw Error(f.path() + ": dataset " + name + " should be " + std::to_string(n) + " x 3");
  return f.read_doubles(name);
}

template <class T>
void check_len(const h5::File& f, const std::string& name, const std::vector<T>& v, std::size_t n) {
  if (v.size() != n)
    throw Error(f.path() + ": dataset " + name + " has " + std::to_string(v.size()) +
                " entries, expected " + std::to_string(n));
}
}  // namespace

void write_state(h5::File& f, const System& s) {
  const auto& p = s.particles;
  const std::size_t n = p.size();
  const std::vector<std::size_t> n3{n, 3};
  f.write("/particles/position", interleave(p.x, p.y, p.z), "m", n3);
  f.write("/particles/velocity", interleave(p.vx, p.vy, p.vz), "m/s", n3);
  f.write("/particles/angular_velocity", interleave(p.wx, p.wy, p.wz), "1/s", n3);
  f.write("/particles/force", interleave(p.fx, p.fy, p.fz), "N", n3);
  f.write("/particles/torque", interleave(p.tx, p.ty, p.tz), "N m", n3);
  f.write("/particles/radius", p.radius, "m");
  f.write("/particles/mass", p.mass, "kg");
  f.write("/particles/id", p.id, "1");
  f.write("/particles/kind", p.kind, "1");
  std::vector<std::int32_t> images(2 * n);
  for (std::size_t k = 0; k < n; ++k) images[2 * k] = p.image_x[k], images[2 * k + 1] = p.image_z[k];
  f.write("/particles/image", images, "1 (periodic images crossed in x, z)", {n, 2});
  f.set_attr("/particles/kind", "mapping", kKindMapping);
  f.set_attr("/particles", "count", std::int64_t(n));

  f.set_attr("/box", "Lx", s.box.Lx);
  f.set_attr("/box", "Lz", s.box.Lz);
  f.set_attr("/box", "y_bottom", s.box.y_bottom);
  f.set_attr("/box", "y_top", s.top.y);
  f.set_attr("/box", "d", s.box.d);
  f.set_attr("/box", "units", "m");

  const auto& t = s.top;
  const std::string tw = "/top_wall";
  f.set_attr(tw, "y", t.y);
  f.set_attr(tw, "x_offset", t.x_offset);
  f.set_attr(tw, "z_offset", t.z_offset);
  f.set_attr(tw, "vx", t.vx);
  f.set_attr(tw, "vy", t.vy);
  f.set_attr(tw, "vz", t.vz);
  f.set_attr(tw, "mass", t.mass);
  f.set_attr(tw, "applied_force", t.applied_force);
  f.set_attr(tw, "drive", std::int64_t(t.drive));
  f.set_attr(tw, "drive_speed", t.drive_speed);
  f.set_attr(tw, "free_y", std::int64_t(t.free_y));
  f.set_attr(tw, "free_z", std::int64_t(t.free_z));
  f.set_attr(tw, "contact_fx", t.contact_fx);
  f.set_attr(tw, "contact_fy", t.contact_fy);
  f.set_attr(tw, "contact_fz", t.contact_fz);
  f.set_attr(tw, "P0", s.overburden_pressure());
  f.set_attr(tw, "units", "m, m/s, kg, N, Pa; drive 0 shear, 1 constant speed, 2 fixed");

  const auto& q = s.params;
  f.set_attr("/params", "gravity", q.gravity);
  f.set_attr("/params", "dt", q.dt);
  f.set_attr("/params", "dt_fraction", q.dt_fraction);
  f.set_attr("/params", "gamma_dot", q.gamma_dot);
  f.set_attr("/params", "kappa", q.kappa);
  f.set_attr("/params", "control", profile_control_name(q.control));
  f.set_attr("/params", "control_gain", q.control_gain);
  f.set_attr("/params", "control_integral", q.control_integral);
  f.write("/control/layer_integral", s.control_layer_integral(), "m (per layer across the gap, bottom first: time integral of its velocity error)");
  f.write("/control/layer_acceleration", s.control_layer_acceleration(), "m/s^2 (per layer: the control's acceleration at the last force evaluation)");
  f.set_attr("/params", "skin", q.skin);
  f.set_attr("/params", "flow_skin", std::int64_t(q.flow_skin));
  f.set_attr("/params", "integrator", integrator_name(q.integrator));
  f.set_attr("/params", "units", "gravity m/s^2, dt s, gamma_dot 1/s, skin m");

  for (int k = 0; k < kNumKinds; ++k) {
    const std::string name = kind_name(Kind(k));
    f.set_attr("/material", "youngs_modulus_" + name, s.material.kind[k].youngs_modulus);
    f.set_attr("/material", "poisson_" + name, s.material.kind[k].poisson);
    f.set_attr("/material", "density_" + name, s.material.kind[k].density);
  }
  for (int c = 0; c < kNumPairClasses; ++c) {
    const std::string name = pair_class_name(PairClass(c));
    f.set_attr("/material", "restitution_" + name, s.material.pair[c].restitution);
    f.set_attr("/material", "friction_" + name, s.material.pair[c].friction);
  }
  f.set_attr("/material", "units", "youngs_modulus Pa, density kg/m^3");

  f.set_attr("/clock", "time", s.time);
  f.set_attr("/clock", "step", std::int64_t(s.step_count));
  std::ostringstream rng;
  rng << s.rng;
  f.set_attr("/rng", "mt19937_64", rng.str());

  const auto h = s.contact_histories();
  std::vector<std::uint64_t> ids_i(h.size()), ids_j(h.size());
  std::vector<double> xi(3 * h.size());
  for (std::size_t k = 0; k < h.size(); ++k) {
    ids_i[k] = h[k].id_i;
    ids_j[k] = h[k].id_j;
    for (int c = 0; c < 3; ++c) xi[3 * k + c] = h[k].xi[c];
  }
  f.write("/contacts/id_i", ids_i, "1");
  f.write("/contacts/id_j", ids_j, "1 (2^64-1 bottom plane, 2^64-2 top plane)");
  f.write("/contacts/tangential_history", xi, "m", {h.size(), 3});

  f.write("/neighbour/build_position",
          interleave(s.build_x(), s.build_y(), s.build_z()), "m", n3);
  f.set_attr("/neighbour", "builds", std::int64_t(s.stats.neighbour_builds));
  f.set_attr("/neighbour", "affine_strain", s.affine_strain());
  f.set_attr("/neighbour", "units",
             "build_position m; affine_strain 1 (shear strain of the skin criterion's field since the build)");
  f.set_attr("/stats", "max_overlap_ratio", s.stats.max_overlap_ratio);
  f.set_attr("/stats", "last_max_overlap_ratio", s.stats.last_max_overlap_ratio);
}

System read_state(const h5::File& f, const std::vector<std::string>& allowed_stages) {
  io::check_format(f);
  const std::string stage = f.attr_string("/", "stage");
  if (!allowed_stages.empty()) {
    bool ok = false;
    std::string list;
    for (const auto& a : allowed_stages) {
      ok = ok || a == stage;
      list += (list.empty() ? "" : ", ") + a;
    }
    if (!ok)
      throw Error(f.path() + " was written by stage '" + stage + "', expected one of: " + list);
  }
  if (!f.exists("/particles/position") || !f.exists("/neighbour/build_position"))
    throw Error(f.path() + " holds no complete simulation state");

  System s;
  auto& p = s.particles;
  p.id = f.read_uint64("/particles/id");
  const std::size_t n = p.id.size();
  split(read_n3(f, "/particles/position", n), p.x, p.y, p.z);
  split(read_n3(f, "/particles/velocity", n), p.vx, p.vy, p.vz);
  split(read_n3(f, "/particles/angular_velocity", n), p.wx, p.wy, p.wz);
  split(read_n3(f, "/particles/force", n), p.fx, p.fy, p.fz);
  split(read_n3(f, "/particles/torque", n), p.tx, p.ty, p.tz);
  p.radius = f.read_doubles("/particles/radius");
  p.mass = f.read_doubles("/particles/mass");
  p.kind = f.read_int32("/particles/kind");
  check_len(f, "/particles/radius", p.radius, n);
  check_len(f, "/particles/mass", p.mass, n);
  check_len(f, "/particles/kind", p.kind, n);
  for (auto k : p.kind)
    if (k < 0 || k >= kNumKinds) throw Error(f.path() + ": invalid particle kind " + std::to_string(k));
  const auto images = f.read_int32("/particles/image");
  check_len(f, "/particles/image", images, 2 * n);
  p.image_x.resize(n), p.image_z.resize(n);
  for (std::size_t k = 0; k < n; ++k) p.image_x[k] = images[2 * k], p.image_z[k] = images[2 * k + 1];

  s.box.Lx = f.attr_double("/box", "Lx");
  s.box.Lz = f.attr_double("/box", "Lz");
  s.box.y_bottom = f.attr_double("/box", "y_bottom");
  s.box.d = f.attr_double("/box", "d");

  auto& t = s.top;
  const std::string tw = "/top_wall";
  t.y = f.attr_double(tw, "y");
  t.x_offset = f.attr_double(tw, "x_offset");
  t.z_offset = f.attr_double(tw, "z_offset");
  t.vx = f.attr_double(tw, "vx");
  t.vy = f.attr_double(tw, "vy");
  t.vz = f.attr_double(tw, "vz");
  t.mass = f.attr_double(tw, "mass");
  t.applied_force = f.attr_double(tw, "applied_force");
  t.drive = WallDrive(f.attr_int(tw, "drive"));
  t.drive_speed = f.attr_double(tw, "drive_speed");
  t.free_y = f.attr_int(tw, "free_y") != 0;
  t.free_z = f.attr_int(tw, "free_z") != 0;
  t.contact_fx = f.attr_double(tw, "contact_fx");
  t.contact_fy = f.attr_double(tw, "contact_fy");
  t.contact_fz = f.attr_double(tw, "contact_fz");

  auto& q = s.params;
  q.gravity = f.attr_double("/params", "gravity");
  q.dt = f.attr_double("/params", "dt");
  q.dt_fraction = f.attr_double("/params", "dt_fraction");
  q.gamma_dot = f.attr_double("/params", "gamma_dot");
  q.kappa = f.attr_double("/params", "kappa");
  // Files from before the layer control used the drag.
  if (f.has_attr("/params", "control")) {
    q.control = parse_profile_control(f.attr_string("/params", "control"));
    q.control_gain = f.attr_double("/params", "control_gain");
    q.control_integral = f.attr_double("/params", "control_integral");
  } else {
    q.control = ProfileControl::Drag;
  }
  q.skin = f.attr_double("/params", "skin");
  // Files from before the shear-field criterion go on with it, from a field of zero strain
  // (a list built at their build positions is then checked as by the plain criterion).
  q.flow_skin = !f.has_attr("/params", "flow_skin") || f.attr_int("/params", "flow_skin") != 0;
  q.integrator = parse_integrator(f.attr_string("/params", "integrator"));

  for (int k = 0; k < kNumKinds; ++k) {
    const std::string name = kind_name(Kind(k));
    s.material.kind[k].youngs_modulus = f.attr_double("/material", "youngs_modulus_" + name);
    s.material.kind[k].poisson = f.attr_double("/material", "poisson_" + name);
    s.material.kind[k].density = f.attr_double("/material", "density_" + name);
  }
  for (int c = 0; c < kNumPairClasses; ++c) {
    const std::string name = pair_class_name(PairClass(c));
    s.material.pair[c].restitution = f.attr_double("/material", "restitution_" + name);
    s.material.pair[c].friction = f.attr_double("/material", "friction_" + name);
  }

  s.time = f.attr_double("/clock", "time");
  s.step_count = std::uint64_t(f.attr_int("/clock", "step"));
  std::istringstream rng(f.attr_string("/rng", "mt19937_64"));
  rng >> s.rng;
  if (rng.fail()) throw Error(f.path() + ": damaged random-generator state");

  const auto ids_i = f.read_uint64("/contacts/id_i");
  const auto ids_j = f.read_uint64("/contacts/id_j");
  const auto xi = f.read_doubles("/contacts/tangential_history");
  if (ids_j.size() != ids_i.size() || xi.size() != 3 * ids_i.size())
    throw Error(f.path() + ": inconsistent /contacts datasets");
  std::vector<HistoryEntry> h(ids_i.size());
  for (std::size_t k = 0; k < h.size(); ++k) {
    h[k].id_i = ids_i[k];
    h[k].id_j = ids_j[k];
    for (int c = 0; c < 3; ++c) h[k].xi[c] = xi[3 * k + c];
  }
  std::vector<double> bx, by, bz;
  split(read_n3(f, "/neighbour/build_position", n), bx, by, bz);
  const double strain = f.has_attr("/neighbour", "affine_strain") ? f.attr_double("/neighbour", "affine_strain") : 0.0;
  s.restore_neighbour_state(std::move(bx), std::move(by), std::move(bz), h, strain);
  if (f.exists("/control/layer_integral"))
    s.restore_control_state(f.read_doubles("/control/layer_integral"), f.read_doubles("/control/layer_acceleration"));
  s.stats.neighbour_builds = std::uint64_t(f.attr_int("/neighbour", "builds"));
  s.stats.max_overlap_ratio = f.attr_double("/stats", "max_overlap_ratio");
  s.stats.last_max_overlap_ratio = f.attr_double("/stats", "last_max_overlap_ratio");
  validate_state(s, f.path());
  return s;
}

void validate_state(const System& s, const std::string& source) {
  auto bad = [&](std::size_t k, const std::string& what) {
    throw Error(source + ": particle " + std::to_string(k) + " (id " + std::to_string(s.particles.id[k]) + ") " + what +
                "; the file is damaged or was not written by a finished percola stage");
  };
  auto finite = [](double a, double b, double c) { return std::isfinite(a) && std::isfinite(b) && std::isfinite(c); };
  if (!(s.box.Lx > 0 && s.box.Lz > 0 && s.box.d > 0) || !std::isfinite(s.box.Lx) || !std::isfinite(s.box.Lz))
    throw Error(source + ": the box (Lx, Lz, d) is not positive and finite");
  if (!std::isfinite(s.top.y) || !(s.top.y > s.box.y_bottom)) throw Error(source + ": the top wall is not above the bottom wall");
  const auto& p = s.particles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (!finite(p.x[k], p.y[k], p.z[k])) bad(k, "has a position that is not a finite number");
    if (!finite(p.vx[k], p.vy[k], p.vz[k])) bad(k, "has a velocity that is not a finite number");
    if (!finite(p.wx[k], p.wy[k], p.wz[k])) bad(k, "has an angular velocity that is not a finite number");
    if (!(p.radius[k] > 0) || !std::isfinite(p.radius[k])) bad(k, "has a radius that is not positive");
    if (!(p.mass[k] > 0) || !std::isfinite(p.mass[k])) bad(k, "has a mass that is not positive");
    // Periodic in x and z (positions may lie up to a box length outside before wrapping);
    // between the wall planes in y, up to a diameter for the wall particles behind them.
    const double r = p.radius[k];
    if (p.y[k] < s.box.y_bottom - 2 * r || p.y[k] > s.top.y + 2 * r) bad(k, "lies outside the gap between the walls");
    if (std::fabs(p.x[k]) > 2 * s.box.Lx + 2 * r || std::fabs(p.z[k]) > 2 * s.box.Lz + 2 * r)
      bad(k, "lies far outside the periodic box");
  }
}

void write_checkpoint(const std::string& path, const System& s, const std::string& stage,
                      const std::string& config_text) {
  auto f = h5::File::create(path);
  io::write_provenance(f, stage, config_text);
  write_state(f, s);
  f.commit();
}

System read_checkpoint(const std::string& path, const std::vector<std::string>& allowed_stages) {
  const auto f = h5::File::open(path);
  return read_state(f, allowed_stages);
}

}  // namespace percola

#include "state/checkpoint.hpp"

#include <cmath>
#include <sstream>

#include "core/error.hpp"
#include "io/provenance.hpp"
#include "state/fields.hpp"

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

namespace {
// The System's structs as the checkpoint holds them, each field named once (state/fields.hpp).
template <class B, class V>
void box_fields(B& b, V& v) {
  v.number("Lx", b.Lx);
  v.number("Lz", b.Lz);
  v.number("y_bottom", b.y_bottom);
  v.number("d", b.d);
}

template <class T, class V>
void top_wall_fields(T& t, V& v) {
  v.number("y", t.y);
  v.number("x_offset", t.x_offset);
  v.number("z_offset", t.z_offset);
  v.number("vx", t.vx);
  v.number("vy", t.vy);
  v.number("vz", t.vz);
  v.number("mass", t.mass);
  v.number("applied_force", t.applied_force);
  v.number("drive", t.drive);
  v.number("drive_speed", t.drive_speed);
  v.number("free_y", t.free_y);
  v.number("free_z", t.free_z);
  v.number("contact_fx", t.contact_fx);
  v.number("contact_fy", t.contact_fy);
  v.number("contact_fz", t.contact_fz);
}

template <class Q, class V>
void params_fields(Q& q, V& v) {
  v.number("gravity", q.gravity);
  // dt is the step; dt_fraction records the fraction of the Rayleigh time it was set from
  // (a test or a tool may set dt directly).
  v.number("dt", q.dt);
  v.number("dt_fraction", q.dt_fraction);
  v.number("gamma_dot", q.gamma_dot);
  v.number("kappa", q.kappa);
  if (v.has("control")) {  // files from before the layer control used the drag (the default)
    v.named("control", q.control, kProfileControlNames);
    v.number("control_gain", q.control_gain);
    v.number("control_integral", q.control_integral);
  }
  v.number("skin", q.skin);
  // Files from before the shear-field criterion go on with it (the default), from a field of
  // zero strain: a list built at their build positions is then checked as by the plain one.
  if (v.has("flow_skin")) v.number("flow_skin", q.flow_skin);
  v.named("integrator", q.integrator, kIntegratorNames);
}

template <class M, class V>
void material_fields(M& m, V& v) {
  for (int k = 0; k < kNumKinds; ++k) {
    const std::string name = kind_name(Kind(k));
    v.number("youngs_modulus_" + name, m.kind[k].youngs_modulus);
    v.number("poisson_" + name, m.kind[k].poisson);
    v.number("density_" + name, m.kind[k].density);
  }
  for (int c = 0; c < kNumPairClasses; ++c) {
    const std::string name = pair_class_name(PairClass(c));
    v.number("restitution_" + name, m.pair[c].restitution);
    v.number("friction_" + name, m.pair[c].friction);
  }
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

  fields::Writer box(f, "/box");
  box_fields(s.box, box);
  f.set_attr("/box", "y_top", s.top.y);
  f.set_attr("/box", "units", "m");

  fields::Writer wall(f, "/top_wall");
  top_wall_fields(s.top, wall);
  f.set_attr("/top_wall", "P0", s.overburden_pressure());
  f.set_attr("/top_wall", "units", "m, m/s, kg, N, Pa; drive 0 shear, 1 constant speed, 2 fixed");

  fields::Writer params(f, "/params");
  params_fields(s.params, params);
  f.set_attr("/params", "units", "gravity m/s^2, dt s, gamma_dot 1/s, skin m");
  f.write("/control/layer_integral", s.control_layer_integral(), "m (per layer across the gap, bottom first: time integral of its velocity error)");
  f.write("/control/layer_acceleration", s.control_layer_acceleration(), "m/s^2 (per layer: the control's acceleration at the last force evaluation)");

  fields::Writer material(f, "/material");
  material_fields(s.material, material);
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

  fields::Reader box(f, "/box");
  box_fields(s.box, box);
  fields::Reader wall(f, "/top_wall");
  top_wall_fields(s.top, wall);
  fields::Reader params(f, "/params");
  params_fields(s.params, params);
  fields::Reader material(f, "/material");
  material_fields(s.material, material);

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

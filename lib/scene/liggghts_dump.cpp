#include "scene/liggghts_dump.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <tuple>
#include <vector>

#include "core/error.hpp"

namespace percola {

std::map<int, Kind> default_type_kinds() {
  return {{1, Kind::Bed}, {2, Kind::BottomWall}, {3, Kind::TopWall}, {4, Kind::Fine}};
}

std::map<int, Kind> parse_type_kinds(const std::string& text) {
  std::map<int, Kind> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto eq = item.find('=');
    if (eq == std::string::npos) throw Error("type mapping '" + item + "' is not TYPE=KIND");
    int type = 0;
    try {
      type = std::stoi(item.substr(0, eq));
    } catch (...) {
      throw Error("type mapping '" + item + "': the type is not an integer");
    }
    const std::string k = item.substr(eq + 1);
    Kind kind;
    if (k == "bed") kind = Kind::Bed;
    else if (k == "bottom_wall") kind = Kind::BottomWall;
    else if (k == "top_wall") kind = Kind::TopWall;
    else if (k == "fine") kind = Kind::Fine;
    else throw Error("type mapping '" + item + "': kind must be bed, bottom_wall, top_wall or fine");
    out[type] = kind;
  }
  if (out.empty()) throw Error("empty type mapping");
  return out;
}

System read_liggghts_dump(const std::string& path, const std::map<int, Kind>& type_kinds) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read LIGGGHTS dump " + path);
  std::string line;
  std::size_t count = 0;
  double bounds[3][2] = {{0, 0}, {0, 0}, {0, 0}};
  std::vector<std::string> columns;
  bool have_count = false, have_box = false;
  while (std::getline(in, line)) {
    if (line.rfind("ITEM: NUMBER OF ATOMS", 0) == 0) {
      if (!std::getline(in, line)) break;
      count = std::stoull(line);
      have_count = true;
    } else if (line.rfind("ITEM: BOX BOUNDS", 0) == 0) {
      for (auto& b : bounds) {
        if (!std::getline(in, line)) throw Error(path + ": truncated box bounds");
        std::istringstream ls(line);
        if (!(ls >> b[0] >> b[1])) throw Error(path + ": bad box bounds line '" + line + "'");
      }
      have_box = true;
    } else if (line.rfind("ITEM: ATOMS", 0) == 0) {
      std::istringstream ls(line.substr(11));
      std::string c;
      while (ls >> c) columns.push_back(c);
      break;
    }
  }
  if (!have_count || !have_box || columns.empty())
    throw Error(path + " is not a LIGGGHTS text dump (no NUMBER OF ATOMS, BOX BOUNDS or ATOMS header)");
  const std::vector<std::string> needed{"id", "type", "radius", "mass", "x", "y", "z",
                                        "vx", "vy", "vz", "omegax", "omegay", "omegaz"};
  std::vector<int> col(needed.size(), -1);
  for (std::size_t k = 0; k < needed.size(); ++k) {
    auto it = std::find(columns.begin(), columns.end(), needed[k]);
    if (it == columns.end()) throw Error(path + ": the dump has no '" + needed[k] + "' column");
    col[k] = int(it - columns.begin());
  }

  System s;
  s.box.Lx = bounds[0][1] - bounds[0][0];
  s.box.Lz = bounds[2][1] - bounds[2][0];
  if (!(s.box.Lx > 0 && s.box.Lz > 0)) throw Error(path + ": non-positive box lengths");
  double y_bottom = std::numeric_limits<double>::infinity();
  double y_top = -std::numeric_limits<double>::infinity();
  double top_mass = 0, bed_diameter_sum = 0;
  std::size_t n_bed = 0;
  std::vector<double> v(columns.size());
  struct Atom {
    std::uint64_t id;
    Kind kind;
    double r, m, x, y, z, vx, vy, vz, wx, wy, wz;
  };
  std::vector<Atom> atoms;
  atoms.reserve(count);
  for (std::size_t a = 0; a < count; ++a) {
    if (!std::getline(in, line)) throw Error(path + ": truncated, " + std::to_string(a) + " of " + std::to_string(count) + " atoms");
    std::istringstream ls(line);
    for (auto& x : v)
      if (!(ls >> x)) throw Error(path + ": bad atom line '" + line + "'");
    for (double x : v)
      if (!std::isfinite(x)) throw Error(path + ": non-finite value in atom line '" + line + "'");
    const int type = int(v[col[1]]);
    auto it = type_kinds.find(type);
    if (it == type_kinds.end()) throw Error(path + ": atom type " + std::to_string(type) + " has no kind in the type mapping");
    const Kind kind = it->second;
    const double r = v[col[2]], m = v[col[3]];
    if (!(r > 0 && m > 0)) throw Error(path + ": non-positive radius or mass in '" + line + "'");
    const double x = v[col[4]] - bounds[0][0], y = v[col[5]], z = v[col[6]] - bounds[2][0];
    atoms.push_back({std::uint64_t(v[col[0]]), kind, r, m, x, y, z, v[col[7]], v[col[8]], v[col[9]],
                     v[col[10]], v[col[11]], v[col[12]]});
    if (kind == Kind::BottomWall) y_bottom = std::min(y_bottom, y - r);
    if (kind == Kind::TopWall) {
      y_top = std::max(y_top, y + r);
      top_mass += m;
    }
    if (kind == Kind::Bed) bed_diameter_sum += 2 * r, ++n_bed;
  }
  if (n_bed == 0) throw Error(path + ": no bed particles");
  s.box.d = bed_diameter_sum / double(n_bed);
  // The particles in spatial order, as LIGGGHTS sorts its atoms: by cells of one diameter,
  // layer by layer from the bottom, rows along x (then by id). A dump lists them in
  // insertion order, which is random in space; in this order the particles that one
  // thread steps (a range of layers) lie together in memory instead of sharing every cache
  // line with the other threads'.
  const double d = s.box.d;
  auto key = [&](const Atom& a) {
    return std::tuple{std::int64_t(std::floor(a.y / d)),
                      std::int64_t(std::floor(a.z / d)), std::int64_t(std::floor(a.x / d)), a.id};
  };
  std::sort(atoms.begin(), atoms.end(), [&](const Atom& a, const Atom& b) { return key(a) < key(b); });
  for (const Atom& a : atoms) {
    const std::size_t k = s.particles.add(a.id, a.kind, a.r, a.m, a.x, a.y, a.z, a.vx, a.vy, a.vz);
    s.particles.wx[k] = a.wx, s.particles.wy[k] = a.wy, s.particles.wz[k] = a.wz;
  }
  s.box.y_bottom = std::isfinite(y_bottom) ? y_bottom : bounds[1][0];
  s.top.y = std::isfinite(y_top) ? y_top : bounds[1][1];
  s.top.mass = top_mass;
  // Top-wall particles move with the body: take the body's velocity from their mean.
  double vx = 0, vy = 0, vz = 0;
  std::size_t nt = 0;
  for (std::size_t k = 0; k < s.particles.size(); ++k)
    if (s.particles.kind_of(k) == Kind::TopWall)
      vx += s.particles.vx[k], vy += s.particles.vy[k], vz += s.particles.vz[k], ++nt;
  if (nt) s.top.vx = vx / nt, s.top.vy = vy / nt, s.top.vz = vz / nt;
  // Ids must be unique for the contact-history table.
  auto ids = s.particles.id;
  std::sort(ids.begin(), ids.end());
  if (std::adjacent_find(ids.begin(), ids.end()) != ids.end()) throw Error(path + ": duplicate atom ids");
  return s;
}

}  // namespace percola

#pragma once
// Structure-of-arrays particle store with stable ids (kinds as in docs/model.md, "Stages and files").
// Positions are kept inside the periodic box [0, Lx) x [0, Lz) at neighbour-list builds
// (between builds they may drift out by less than the skin); image counters keep the
// unwrapped coordinates recoverable.
#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

namespace percola {

enum class Kind : std::int32_t { Bed = 0, BottomWall = 1, TopWall = 2, Fine = 3 };
inline constexpr int kNumKinds = 4;
inline const char* kind_name(Kind k) {
  switch (k) {
    case Kind::Bed: return "bed";
    case Kind::BottomWall: return "bottom_wall";
    case Kind::TopWall: return "top_wall";
    case Kind::Fine: return "fine";
  }
  return "?";
}
// The mapping stored with every file.
inline constexpr const char* kKindMapping = "0=bed,1=bottom_wall,2=top_wall,3=fine";

// Bottom-wall particles are frozen (infinite mass, zero velocity); top-wall particles move
// with the rigid top body; bed particles and fines are integrated individually.
inline bool is_integrated(Kind k) { return k == Kind::Bed || k == Kind::Fine; }
inline bool is_wall(Kind k) { return k == Kind::BottomWall || k == Kind::TopWall; }

struct Particles {
  std::vector<double> x, y, z;        // position (m)
  std::vector<double> vx, vy, vz;     // velocity (m/s)
  std::vector<double> wx, wy, wz;     // angular velocity (1/s)
  std::vector<double> fx, fy, fz;     // force (N), from the last force evaluation
  std::vector<double> tx, ty, tz;     // torque (N m)
  std::vector<double> radius, mass;   // m, kg
  std::vector<std::int32_t> kind;
  std::vector<std::uint64_t> id;
  std::vector<std::int32_t> image_x, image_z;  // periodic images crossed

  std::size_t size() const { return id.size(); }
  Kind kind_of(std::size_t i) const { return static_cast<Kind>(kind[i]); }

  std::size_t add(std::uint64_t pid, Kind k, double r, double m, double px, double py, double pz,
                  double pvx = 0, double pvy = 0, double pvz = 0) {
    x.push_back(px); y.push_back(py); z.push_back(pz);
    vx.push_back(pvx); vy.push_back(pvy); vz.push_back(pvz);
    for (auto* v : {&wx, &wy, &wz, &fx, &fy, &fz, &tx, &ty, &tz}) v->push_back(0.0);
    radius.push_back(r); mass.push_back(m);
    kind.push_back(static_cast<std::int32_t>(k));
    id.push_back(pid);
    image_x.push_back(0); image_z.push_back(0);
    return id.size() - 1;
  }

  std::uint64_t next_id() const {
    std::uint64_t m = 0;
    for (auto v : id) m = v + 1 > m ? v + 1 : m;
    return m;
  }

  std::unordered_map<std::uint64_t, std::size_t> index_of_ids() const {
    std::unordered_map<std::uint64_t, std::size_t> map;
    map.reserve(size());
    for (std::size_t i = 0; i < size(); ++i) map.emplace(id[i], i);
    return map;
  }

  // Moment of inertia of a solid sphere.
  double inertia(std::size_t i) const { return 0.4 * mass[i] * radius[i] * radius[i]; }
};

}  // namespace percola

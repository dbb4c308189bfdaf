// Reading a LIGGGHTS text dump (lib/scene/liggghts_dump.hpp): every atom arrives once with its
// own state, and the particles are stored in spatial order (layers of one diameter from the
// bottom, then rows along z, then cells along x, then id), whatever the dump's order.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <tuple>

#include "scene/liggghts_dump.hpp"

namespace percola {
namespace {

TEST(LiggghtsDump, AtomsKeepTheirStateAndComeInSpatialOrder) {
  const std::string path = std::string(PERCOLA_TEST_DATA) + "/liggghts_small.dump";
  const System s = read_liggghts_dump(path, default_type_kinds());
  // The file's atoms by id (x, y, z, vx, omegaz), and its order.
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line) && line.rfind("ITEM: ATOMS", 0) != 0) {
  }
  std::map<std::uint64_t, std::tuple<double, double, double, double, double>> file;
  std::vector<double> file_y;
  double v[13];
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    for (double& x : v) ls >> x;
    file[std::uint64_t(v[0])] = {v[4], v[5], v[6], v[7], v[12]};
    file_y.push_back(v[5]);
  }
  const auto& p = s.particles;
  ASSERT_EQ(p.size(), file.size());
  ASSERT_EQ(p.size(), 798u);
  // The dump itself is not in height order (so the check below can fail).
  std::size_t descents = 0;
  for (std::size_t a = 1; a < file_y.size(); ++a) descents += std::floor(file_y[a] / s.box.d) < std::floor(file_y[a - 1] / s.box.d);
  EXPECT_GT(descents, 50u);
  auto key = [&](std::size_t k) {
    const double d = s.box.d;
    return std::tuple{std::floor(p.y[k] / d), std::floor(p.z[k] / d), std::floor(p.x[k] / d), p.id[k]};
  };
  for (std::size_t k = 0; k < p.size(); ++k) {
    auto it = file.find(p.id[k]);
    ASSERT_NE(it, file.end()) << p.id[k];
    const auto& [x, y, z, vx, wz] = it->second;
    EXPECT_EQ(p.x[k], x) << p.id[k];  // the box starts at 0 in x and z
    EXPECT_EQ(p.y[k], y);
    EXPECT_EQ(p.z[k], z);
    EXPECT_EQ(p.vx[k], vx);
    EXPECT_EQ(p.wz[k], wz);
    file.erase(it);  // each id once
    if (k > 0) EXPECT_LT(key(k - 1), key(k)) << "at index " << k;
  }
}

}  // namespace
}  // namespace percola

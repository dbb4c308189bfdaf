#include "neighbour/pair_table.hpp"

namespace percola {

void PairTable::clear() {
  for (auto* v : {&i, &j, &slot_i, &slot_j, &order}) v->clear();
  for (auto* v : {&shift_x, &shift_z, &radius_star, &mass_star, &xi_x, &xi_y, &xi_z}) v->clear();
  law.clear();
  touching.clear();
  force.clear();
}

void PairTable::push(std::uint32_t a, std::uint32_t b, double sx, double sz, double rstar,
                     double mstar, std::uint8_t law_index) {
  i.push_back(a);
  j.push_back(b);
  shift_x.push_back(sx);
  shift_z.push_back(sz);
  radius_star.push_back(rstar);
  mass_star.push_back(mstar);
  law.push_back(law_index);
  xi_x.push_back(0);
  xi_y.push_back(0);
  xi_z.push_back(0);
  touching.push_back(0);
}

// Every slot is written by the next force evaluation before anything reads it.
void PairTable::resize_outputs() { force.resize(size()); }

void PairTable::build_gather(std::size_t n_particles) {
  offset.assign(n_particles + 1, 0);
  for (std::size_t p = 0; p < size(); ++p) {
    ++offset[i[p] + 1];
    ++offset[j[p] + 1];
  }
  for (std::size_t k = 0; k < n_particles; ++k) offset[k + 1] += offset[k];
  gather.assign(offset[n_particles], 0);
  auto& fill = gather_fill;
  fill.assign(offset.begin(), offset.end() - 1);
  for (std::size_t p = 0; p < size(); ++p) {
    gather[fill[i[p]]++] = static_cast<std::uint32_t>(p * 2);
    gather[fill[j[p]]++] = static_cast<std::uint32_t>(p * 2 + 1);
  }
}

}  // namespace percola

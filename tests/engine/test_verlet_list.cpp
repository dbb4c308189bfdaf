// The Verlet list and the id-keyed contact-history table on their own
// (integrate/verlet_list.hpp, integrate/contact_history.hpp): histories survive a rebuild
// by index and by id, the table flips a history with its pair's order, a restored list is
// the list built at the stored positions, and the rebuild policy's bounds are exact.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <random>
#include <utility>

#include "integrate/contact_history.hpp"
#include "integrate/verlet_list.hpp"

using namespace percola;

namespace {

constexpr double kL = 0.02, kR = 0.0025, kSkin = 0.001;

// 60 bed spheres of radius kR at random places in a periodic 4d x 4d box, 4d high.
Particles cloud(std::uint64_t seed) {
  Particles p;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::uint64_t k = 0; k < 60; ++k)
    p.add(100 + k, Kind::Bed, kR, 1e-4, u(rng) * kL, 0.003 + u(rng) * kL, u(rng) * kL, 0, 0, 0);
  return p;
}

NeighbourGeometry geometry() { return {kL, kL, kSkin}; }

using Key = std::pair<std::uint64_t, std::uint64_t>;

// Every pair of the list in contact, by ids (smaller first), with its history as seen from
// the smaller id.
std::map<Key, std::array<double, 3>> histories(const VerletList& list, const Particles& p) {
  std::map<Key, std::array<double, 3>> out;
  std::vector<HistoryEntry> h;
  list.append_histories(p, h);
  for (const auto& e : h) {
    const double s = e.id_i < e.id_j ? 1.0 : -1.0;
    out[{std::min(e.id_i, e.id_j), std::max(e.id_i, e.id_j)}] = {s * e.xi[0], s * e.xi[1], s * e.xi[2]};
  }
  return out;
}

// Gives every pair of the list closer than 2 kR + 0.3 kSkin a distinct history (pairs that
// stay listed when each particle moves by less than 0.2 kSkin per component).
void mark(VerletList& list, const Particles& p) {
  auto& P = list.pairs();
  for (std::size_t q = 0; q < P.size(); ++q) {
    const std::size_t a = P.i[q], b = P.j[q];
    const double dx = p.x[a] - p.x[b] + P.shift_x[q], dy = p.y[a] - p.y[b], dz = p.z[a] - p.z[b] + P.shift_z[q];
    if (std::sqrt(dx * dx + dy * dy + dz * dz) > 2 * kR + 0.3 * kSkin) continue;
    P.touching[q] = 1;
    P.xi_x[q] = 1e-6 * double(q + 1), P.xi_y[q] = -2e-6 * double(q + 1), P.xi_z[q] = 3e-7 * double(q);
  }
}

// A list built for p, with mark()'s histories.
VerletList marked_list(const Particles& p) {
  VerletList list;
  list.build(p.x, p.y, p.z, p, geometry(), 1, 0.0, 0.03);
  mark(list, p);
  return list;
}

}  // namespace

TEST(HistoryTable, FindsAPairByItsIdsInEitherOrderWithTheHistoryFlipped) {
  const HistoryTable t({{7, 3, {1, 2, 3}}, {1, 9, {4, 5, 6}}});
  double xi[3];
  ASSERT_TRUE(t.find(7, 3, xi));
  EXPECT_EQ(xi[0], 1);
  EXPECT_EQ(xi[1], 2);
  EXPECT_EQ(xi[2], 3);
  ASSERT_TRUE(t.find(3, 7, xi));
  EXPECT_EQ(xi[0], -1);
  EXPECT_EQ(xi[1], -2);
  EXPECT_EQ(xi[2], -3);
  ASSERT_TRUE(t.find(9, 1, xi));
  EXPECT_EQ(xi[2], -6);
  EXPECT_FALSE(t.find(3, 9, xi));
  EXPECT_EQ(t.size(), 2u);
}

TEST(VerletList, ARebuildCarriesEveryHistoryOverByIndex) {
  Particles p = cloud(1);
  VerletList list = marked_list(p);
  const auto before = histories(list, p);
  ASSERT_GT(before.size(), 5u);
  // Every particle moves by less than half the skin: every pair in contact stays listed.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-0.2 * kSkin, 0.2 * kSkin);
  for (std::size_t k = 0; k < p.size(); ++k)
    p.x[k] = std::fmod(p.x[k] + u(rng) + kL, kL), p.y[k] += u(rng), p.z[k] = std::fmod(p.z[k] + u(rng) + kL, kL);
  const auto version = list.version();
  list.rebuild(p, geometry(), 2, 0.0, 0.03);
  EXPECT_NE(list.version(), version);
  EXPECT_EQ(histories(list, p), before);
}

TEST(VerletList, ARebuildCarriesEveryHistoryOverByIdWhenTheParticlesChange) {
  Particles p = cloud(3);
  VerletList list = marked_list(p);
  auto before = histories(list, p);
  // The particles in reverse order, the first one gone: indices mean other particles now.
  Particles q;
  for (std::size_t k = p.size(); k-- > 1;)
    q.add(p.id[k], Kind::Bed, p.radius[k], p.mass[k], p.x[k], p.y[k], p.z[k], 0, 0, 0);
  for (auto it = before.begin(); it != before.end();)
    it = (it->first.first == p.id[0] || it->first.second == p.id[0]) ? before.erase(it) : std::next(it);
  list.rebuild(q, geometry(), 1, 0.0, 0.03);
  EXPECT_EQ(histories(list, q), before);
}

TEST(VerletList, ARestoredListIsTheListBuiltAtTheStoredPositions) {
  Particles p = cloud(4);
  VerletList a = marked_list(p);
  a.shear(1e-4);
  std::vector<HistoryEntry> h;
  a.append_histories(p, h);
  const auto built_x = a.build_x();
  for (auto& x : p.x) x = std::fmod(x + 0.1 * kSkin, kL);  // the particles moved since the build
  VerletList b;
  b.restore(a.build_x(), a.build_y(), a.build_z(), p, geometry(), 1, 0.0, 0.03, h, a.strain());
  EXPECT_EQ(b.build_x(), built_x);
  EXPECT_EQ(b.strain(), a.strain());
  EXPECT_EQ(b.pairs().i, a.pairs().i);
  EXPECT_EQ(b.pairs().j, a.pairs().j);
  EXPECT_EQ(histories(b, p), histories(a, p));
  b.forget(b.pairs().i[0]);
  for (std::size_t q = 0; q < b.pairs().size(); ++q)
    if (b.pairs().i[q] == b.pairs().i[0] || b.pairs().j[q] == b.pairs().i[0]) EXPECT_EQ(b.pairs().touching[q], 0);
}

TEST(VerletList, ThePolicyHoldsUpToHalfTheSkinAndForACommonTranslation) {
  Particles p = cloud(5);
  VerletList list;
  list.build(p.x, p.y, p.z, p, geometry(), 1, 0.0, 0.03);
  const double half = 0.5 * kSkin;  // no strain: the allowance is half the skin
  const double lo[3] = {-half, 0, 0}, hi[3] = {half, 0, 0};
  EXPECT_TRUE(list.holds(half * half, lo, hi, kSkin, false));
  EXPECT_FALSE(list.holds(std::nextafter(half * half, 1.0), lo, hi, kSkin, false));
  // Every particle moved by the same 3 skins: no separation changed.
  const double c[3] = {3 * kSkin, 0, 0};
  EXPECT_TRUE(list.holds(9 * kSkin * kSkin, c, c, kSkin, true));
  EXPECT_FALSE(list.holds(9 * kSkin * kSkin, c, c, kSkin, false));
  // A sheared field shrinks the allowance (affine_skin_allowance): what held at no strain
  // no longer does once the lattices have moved a skin apart relative to each other.
  ASSERT_GT(list.height(), 0);
  list.shear(10 * kSkin * list.height());
  EXPECT_FALSE(list.holds(half * half, lo, hi, kSkin, false));
}

#pragma once
// One table of names per enumeration: the name a file or a summary records, the parse of
// that name (a clear error for an unknown one) and the list an option offers, in one place.
#include <array>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "core/error.hpp"

namespace percola {

template <class E, std::size_t N>
struct NameTable {
  const char* what;  // "integrator", for messages
  std::array<std::pair<E, const char*>, N> entries;

  const char* name(E e) const {
    for (const auto& [v, n] : entries)
      if (v == e) return n;
    return "?";
  }
  E parse(const std::string& s) const {
    for (const auto& [v, n] : entries)
      if (s == n) return v;
    std::string options;
    for (std::size_t k = 0; k < N; ++k) options += (k ? (k + 1 == N ? " or " : ", ") : "") + std::string(entries[k].second);
    throw Error("unknown " + std::string(what) + " '" + s + "' (use " + options + ")");
  }
  std::vector<std::string> names() const {
    std::vector<std::string> v;
    for (const auto& e : entries) v.emplace_back(e.second);
    return v;
  }
};

}  // namespace percola

#pragma once
// A checkpointed struct's fields listed once: a function template `fields(state, v)` names
// each field with its kind (a number, a named enumeration, an array of doubles with its
// unit), and the writer and the reader below walk that one list. Numbers are HDF5
// attributes of the group (integers, flags and enumerations as 64-bit integers, names as
// text), arrays are datasets under it. A field that older files lack is read only where
// `has(name)` (the writer always has it); otherwise the struct keeps its default.
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

#include "io/hdf5_file.hpp"

namespace percola::fields {

class Writer {
 public:
  Writer(h5::File& f, std::string group) : f_(f), g_(std::move(group)) {}
  bool has(const std::string&) const { return true; }
  template <class T>
  void number(const std::string& name, const T& v) {
    if constexpr (std::is_floating_point_v<T>)
      f_.set_attr(g_, name, double(v));
    else
      f_.set_attr(g_, name, std::int64_t(v));  // integers, flags, enumerations
  }
  template <class E, class Table>
  void named(const std::string& name, const E& v, const Table& table) {
    f_.set_attr(g_, name, std::string(table.name(v)));
  }
  void array(const std::string& name, const std::vector<double>& v, const char* unit) { f_.write(g_ + "/" + name, v, unit); }

 private:
  h5::File& f_;
  std::string g_;
};

class Reader {
 public:
  Reader(const h5::File& f, std::string group) : f_(f), g_(std::move(group)) {}
  bool has(const std::string& name) const { return f_.has_attr(g_, name); }
  template <class T>
  void number(const std::string& name, T& v) {
    if constexpr (std::is_floating_point_v<T>)
      v = T(f_.attr_double(g_, name));
    else if constexpr (std::is_same_v<T, bool>)
      v = f_.attr_int(g_, name) != 0;
    else
      v = T(f_.attr_int(g_, name));
  }
  template <class E, class Table>
  void named(const std::string& name, E& v, const Table& table) {
    v = table.parse(f_.attr_string(g_, name));
  }
  void array(const std::string& name, std::vector<double>& v, const char*) { v = f_.read_doubles(g_ + "/" + name); }

 private:
  const h5::File& f_;
  std::string g_;
};

}  // namespace percola::fields

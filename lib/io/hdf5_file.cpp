#include "io/hdf5_file.hpp"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <utility>

#include "io/atomic_file.hpp"

namespace percola::h5 {
namespace {

struct Quiet {
  Quiet() { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }
};
const Quiet quiet_hdf5_errors;

void check(herr_t status, const std::string& what) {
  if (status < 0) throw Error(what);
}

std::string parent_of(const std::string& name) {
  const auto pos = name.rfind('/');
  if (pos == std::string::npos || pos == 0) return "/";
  return name.substr(0, pos);
}

}  // namespace

File File::create(const std::string& path) {
  // The file is built in memory (HDF5's core driver, no backing store) and written once,
  // by commit(), through write_file_atomically(): HDF5 itself never touches the disk, so
  // a full disk or a kill cannot leave it half-closed.
  File f;
  f.path_ = path;
  f.tmp_path_ = io::temporary_path(path);
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  if (fapl < 0 || H5Pset_fapl_core(fapl, std::size_t(1) << 20, 0) < 0) {
    if (fapl >= 0) H5Pclose(fapl);
    throw Error("cannot set up the in-memory HDF5 file for " + path);
  }
  f.id_ = H5Fcreate(f.tmp_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  H5Pclose(fapl);
  if (f.id_ < 0) {
    f.tmp_path_.clear();
    throw Error("cannot create the in-memory HDF5 file for " + path);
  }
  f.writable_ = true;
  return f;
}

File File::open(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error("file not found: " + path);
  if (H5Fis_hdf5(path.c_str()) <= 0) throw Error(path + " is not an HDF5 file (or is truncated)");
  File f;
  f.path_ = path;
  f.id_ = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f.id_ < 0) throw Error("cannot open " + path + " (truncated or damaged HDF5 file?)");
  return f;
}

File::File(File&& o) noexcept
    : id_(std::exchange(o.id_, -1)),
      path_(std::move(o.path_)),
      tmp_path_(std::exchange(o.tmp_path_, std::string())),
      writable_(o.writable_) {}

File& File::operator=(File&& o) noexcept {
  if (this != &o) {
    close();
    id_ = std::exchange(o.id_, -1);
    path_ = std::move(o.path_);
    tmp_path_ = std::exchange(o.tmp_path_, std::string());
    writable_ = o.writable_;
  }
  return *this;
}

File::~File() { close(); }

void File::close() noexcept {
  if (id_ >= 0) {
    H5Fclose(id_);
    id_ = -1;
  }
  tmp_path_.clear();  // an uncommitted file lived only in memory
}

void File::commit() {
  if (!writable_ || tmp_path_.empty()) throw Error("commit() on a file not being created: " + path_);
  if (H5Fflush(id_, H5F_SCOPE_GLOBAL) < 0) throw Error("cannot flush the HDF5 image of " + path_);
  const ssize_t size = H5Fget_file_image(id_, nullptr, 0);
  if (size < 0) throw Error("cannot take the HDF5 image of " + path_);
  std::string image(std::size_t(size), '\0');
  if (H5Fget_file_image(id_, image.data(), image.size()) != size)
    throw Error("cannot take the HDF5 image of " + path_);
  H5Fclose(id_);
  id_ = -1;
  tmp_path_.clear();
  io::write_file_atomically(path_, image);
}

namespace {

// FNV-1a, 64 bits.
void fnv(std::uint64_t& h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t k = 0; k < n; ++k) h = (h ^ p[k]) * 1099511628211ull;
}

herr_t collect_dataset(hid_t, const char* name, const H5O_info_t* info, void* out) {
  if (info->type == H5O_TYPE_DATASET) static_cast<std::vector<std::string>*>(out)->push_back(name);
  return 0;
}

}  // namespace

std::string File::data_hash() const {
  std::vector<std::string> names;
  if (H5Ovisit2(id_, H5_INDEX_NAME, H5_ITER_INC, collect_dataset, &names, H5O_INFO_BASIC) < 0)
    throw Error("cannot list the datasets of " + path_);
  std::sort(names.begin(), names.end());
  std::uint64_t h = 1469598103934665603ull;
  for (const auto& name : names) {
    fnv(h, name.data(), name.size() + 1);
    const hid_t ds = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
    if (ds < 0) throw Error("cannot open " + name + " in " + path_);
    const hid_t type = H5Dget_type(ds);
    const hid_t native = H5Tget_native_type(type, H5T_DIR_ASCEND);
    const hid_t space = H5Dget_space(ds);
    const hsize_t n = hsize_t(H5Sget_simple_extent_npoints(space));
    H5Sclose(space);
    // Variable-length data (strings) are named, not read: percola's data are numbers.
    const bool fixed = H5Tis_variable_str(native) <= 0 && H5Tget_class(native) != H5T_VLEN;
    std::vector<unsigned char> buf(fixed ? std::size_t(n) * H5Tget_size(native) : 0);
    const herr_t rc = buf.empty() ? 0 : H5Dread(ds, native, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
    H5Tclose(native);
    H5Tclose(type);
    H5Dclose(ds);
    if (rc < 0) throw Error("cannot read " + name + " in " + path_);
    fnv(h, buf.data(), buf.size());
  }
  char text[24];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(h));
  return text;
}

bool File::exists(const std::string& object) const {
  if (object == "/") return true;
  // Check each link along the path (H5Lexists requires the parents to exist).
  std::string partial;
  std::size_t start = (object[0] == '/') ? 1 : 0;
  while (start <= object.size()) {
    auto end = object.find('/', start);
    if (end == std::string::npos) end = object.size();
    partial += "/" + object.substr(start, end - start);
    if (H5Lexists(id_, partial.c_str(), H5P_DEFAULT) <= 0) return false;
    start = end + 1;
  }
  return true;
}

void File::create_group(const std::string& group) {
  if (exists(group)) return;
  ensure_parent_groups(group);
  hid_t g = H5Gcreate2(id_, group.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  if (g < 0) throw Error("cannot create group " + group + " in " + path_);
  H5Gclose(g);
}

void File::ensure_parent_groups(const std::string& name) {
  const std::string parent = parent_of(name);
  if (parent != "/") create_group(parent);
}

template <class T>
void File::write_impl(const std::string& name, const std::vector<T>& data, std::int64_t type,
                      const std::string& unit, const std::vector<std::size_t>& shape) {
  ensure_parent_groups(name);
  std::vector<hsize_t> dims;
  if (shape.empty()) {
    dims.push_back(data.size());
  } else {
    std::size_t total = 1;
    for (auto s : shape) {
      dims.push_back(s);
      total *= s;
    }
    if (total != data.size()) throw Error("internal: shape does not match data for " + name);
  }
  hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  hid_t set = H5Dcreate2(id_, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  H5Sclose(space);
  if (set < 0) throw Error("cannot create dataset " + name + " in " + path_);
  herr_t st = data.empty() ? 0 : H5Dwrite(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data());
  H5Dclose(set);
  check(st, "cannot write dataset " + name + " in " + path_);
  set_attr(name, "unit", unit);
}

void File::write(const std::string& n, const std::vector<double>& d, const std::string& u,
                 const std::vector<std::size_t>& s) {
  write_impl(n, d, H5T_NATIVE_DOUBLE, u, s);
}
void File::write(const std::string& n, const std::vector<std::int64_t>& d, const std::string& u,
                 const std::vector<std::size_t>& s) {
  write_impl(n, d, H5T_NATIVE_INT64, u, s);
}
void File::write(const std::string& n, const std::vector<std::uint64_t>& d, const std::string& u,
                 const std::vector<std::size_t>& s) {
  write_impl(n, d, H5T_NATIVE_UINT64, u, s);
}
void File::write(const std::string& n, const std::vector<std::int32_t>& d, const std::string& u,
                 const std::vector<std::size_t>& s) {
  write_impl(n, d, H5T_NATIVE_INT32, u, s);
}

void File::create_rows(const std::string& name, const std::vector<std::size_t>& row_shape, bool integers,
                       const std::string& unit, std::size_t chunk_rows) {
  ensure_parent_groups(name);
  std::vector<hsize_t> dims{0}, max{H5S_UNLIMITED}, chunk{std::max<hsize_t>(1, chunk_rows)};
  for (auto s : row_shape) dims.push_back(s), max.push_back(s), chunk.push_back(std::max<std::size_t>(1, s));
  const hid_t space = H5Screate_simple(int(dims.size()), dims.data(), max.data());
  const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, int(chunk.size()), chunk.data());
  const hid_t set = H5Dcreate2(id_, name.c_str(), integers ? H5T_NATIVE_INT64 : H5T_NATIVE_DOUBLE, space,
                               H5P_DEFAULT, dcpl, H5P_DEFAULT);
  H5Pclose(dcpl);
  H5Sclose(space);
  if (set < 0) throw Error("cannot create the extensible dataset " + name + " in " + path_);
  H5Dclose(set);
  set_attr(name, "unit", unit);
}

template <class T>
void File::append_impl(const std::string& name, const std::vector<T>& data, std::int64_t type) {
  const hid_t set = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
  if (set < 0) throw Error(path_ + ": cannot open dataset " + name);
  hid_t space = H5Dget_space(set);
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> dims(std::size_t(std::max(rank, 1)));
  H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  H5Sclose(space);
  hsize_t row = 1;
  for (int k = 1; k < rank; ++k) row *= dims[std::size_t(k)];
  if (row == 0 || data.size() % row != 0) {
    H5Dclose(set);
    throw Error("internal: " + std::to_string(data.size()) + " values are no whole rows of " + name);
  }
  std::vector<hsize_t> start(dims.size(), 0), count = dims;
  start[0] = dims[0];
  count[0] = data.size() / row;
  dims[0] += count[0];
  herr_t st = H5Dset_extent(set, dims.data());
  if (st >= 0 && count[0] > 0) {
    const hid_t file_space = H5Dget_space(set);
    H5Sselect_hyperslab(file_space, H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr);
    const hid_t mem_space = H5Screate_simple(int(count.size()), count.data(), nullptr);
    st = H5Dwrite(set, type, mem_space, file_space, H5P_DEFAULT, data.data());
    H5Sclose(mem_space);
    H5Sclose(file_space);
  }
  H5Dclose(set);
  check(st, "cannot append to dataset " + name + " in " + path_);
}

void File::append_rows(const std::string& n, const std::vector<double>& d) { append_impl(n, d, H5T_NATIVE_DOUBLE); }
void File::append_rows(const std::string& n, const std::vector<std::int64_t>& d) { append_impl(n, d, H5T_NATIVE_INT64); }

std::vector<std::size_t> File::shape(const std::string& name) const {
  if (!exists(name)) throw Error(path_ + ": missing dataset " + name);
  hid_t set = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
  if (set < 0) throw Error(path_ + ": cannot open dataset " + name);
  hid_t space = H5Dget_space(set);
  const int rank = H5Sget_simple_extent_ndims(space);
  std::vector<hsize_t> dims(rank > 0 ? rank : 0);
  if (rank > 0) H5Sget_simple_extent_dims(space, dims.data(), nullptr);
  H5Sclose(space);
  H5Dclose(set);
  return {dims.begin(), dims.end()};
}

template <class T>
std::vector<T> File::read_impl(const std::string& name, std::int64_t type) const {
  std::size_t total = 1;
  for (auto s : shape(name)) total *= s;
  std::vector<T> out(total);
  hid_t set = H5Dopen2(id_, name.c_str(), H5P_DEFAULT);
  herr_t st = total == 0 ? 0 : H5Dread(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  H5Dclose(set);
  check(st, path_ + ": cannot read dataset " + name + " (truncated file?)");
  return out;
}

std::vector<double> File::read_doubles(const std::string& n) const {
  return read_impl<double>(n, H5T_NATIVE_DOUBLE);
}
std::vector<std::int64_t> File::read_int64(const std::string& n) const {
  return read_impl<std::int64_t>(n, H5T_NATIVE_INT64);
}
std::vector<std::uint64_t> File::read_uint64(const std::string& n) const {
  return read_impl<std::uint64_t>(n, H5T_NATIVE_UINT64);
}
std::vector<std::int32_t> File::read_int32(const std::string& n) const {
  return read_impl<std::int32_t>(n, H5T_NATIVE_INT32);
}

namespace {
void write_attr_raw(hid_t file, const std::string& object, const std::string& name, hid_t type,
                    const void* value, const std::string& path) {
  if (H5Aexists_by_name(file, object.c_str(), name.c_str(), H5P_DEFAULT) > 0)
    H5Adelete_by_name(file, object.c_str(), name.c_str(), H5P_DEFAULT);
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t a = H5Acreate_by_name(file, object.c_str(), name.c_str(), type, space, H5P_DEFAULT,
                              H5P_DEFAULT, H5P_DEFAULT);
  H5Sclose(space);
  if (a < 0) throw Error("cannot create attribute " + object + ":" + name + " in " + path);
  herr_t st = H5Awrite(a, type, value);
  H5Aclose(a);
  check(st, "cannot write attribute " + object + ":" + name + " in " + path);
}
}  // namespace

void File::set_attr(const std::string& object, const std::string& name, double value) {
  if (object != "/" && !exists(object)) create_group(object);
  write_attr_raw(id_, object, name, H5T_NATIVE_DOUBLE, &value, path_);
}
void File::set_attr(const std::string& object, const std::string& name, std::int64_t value) {
  if (object != "/" && !exists(object)) create_group(object);
  write_attr_raw(id_, object, name, H5T_NATIVE_INT64, &value, path_);
}
void File::set_attr(const std::string& object, const std::string& name, const std::string& value) {
  if (object != "/" && !exists(object)) create_group(object);
  hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, value.empty() ? 1 : value.size());
  H5Tset_cset(type, H5T_CSET_UTF8);
  try {
    write_attr_raw(id_, object, name, type, value.empty() ? "" : value.data(), path_);
  } catch (...) {
    H5Tclose(type);
    throw;
  }
  H5Tclose(type);
}

bool File::has_attr(const std::string& object, const std::string& name) const {
  if (!exists(object)) return false;
  return H5Aexists_by_name(id_, object.c_str(), name.c_str(), H5P_DEFAULT) > 0;
}

namespace {
hid_t open_attr(hid_t file, const std::string& object, const std::string& name,
                const std::string& path) {
  hid_t a = H5Aopen_by_name(file, object.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT);
  if (a < 0) throw Error(path + ": missing attribute " + object + ":" + name);
  return a;
}
}  // namespace

double File::attr_double(const std::string& object, const std::string& name) const {
  hid_t a = open_attr(id_, object, name, path_);
  double v = 0;
  herr_t st = H5Aread(a, H5T_NATIVE_DOUBLE, &v);
  H5Aclose(a);
  check(st, path_ + ": attribute " + object + ":" + name + " is not a number");
  return v;
}

std::int64_t File::attr_int(const std::string& object, const std::string& name) const {
  hid_t a = open_attr(id_, object, name, path_);
  std::int64_t v = 0;
  herr_t st = H5Aread(a, H5T_NATIVE_INT64, &v);
  H5Aclose(a);
  check(st, path_ + ": attribute " + object + ":" + name + " is not an integer");
  return v;
}

std::string File::attr_string(const std::string& object, const std::string& name) const {
  hid_t a = open_attr(id_, object, name, path_);
  hid_t ftype = H5Aget_type(a);
  if (H5Tget_class(ftype) != H5T_STRING) {
    H5Tclose(ftype);
    H5Aclose(a);
    throw Error(path_ + ": attribute " + object + ":" + name + " is not text");
  }
  std::string out;
  if (H5Tis_variable_str(ftype) > 0) {
    char* buf = nullptr;
    hid_t mtype = H5Tcopy(H5T_C_S1);
    H5Tset_size(mtype, H5T_VARIABLE);
    if (H5Aread(a, mtype, &buf) >= 0 && buf) {
      out = buf;
      H5free_memory(buf);
    }
    H5Tclose(mtype);
  } else {
    const std::size_t n = H5Tget_size(ftype);
    std::string buf(n, '\0');
    H5Aread(a, ftype, buf.data());
    out = buf.c_str();
  }
  H5Tclose(ftype);
  H5Aclose(a);
  return out;
}

std::vector<std::string> File::attr_names(const std::string& object) const {
  std::vector<std::string> names;
  H5O_info_t info;
  if (H5Oget_info_by_name2(id_, object.c_str(), &info, H5O_INFO_NUM_ATTRS, H5P_DEFAULT) < 0)
    throw Error(path_ + ": no object " + object);
  for (hsize_t i = 0; i < info.num_attrs; ++i) {
    char buf[512];
    ssize_t n = H5Aget_name_by_idx(id_, object.c_str(), H5_INDEX_CRT_ORDER, H5_ITER_INC, i, buf,
                                   sizeof buf, H5P_DEFAULT);
    if (n < 0)
      n = H5Aget_name_by_idx(id_, object.c_str(), H5_INDEX_NAME, H5_ITER_INC, i, buf, sizeof buf,
                             H5P_DEFAULT);
    if (n >= 0) names.emplace_back(buf);
  }
  return names;
}

}  // namespace percola::h5

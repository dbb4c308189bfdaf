#pragma once
// A small RAII layer over the HDF5 C API: files, groups, datasets and attributes with
// units, and atomic creation: a created file is built in memory and written once by
// commit() (io/atomic_file.hpp: temporary file, fsync, rename).
// Every failure is a percola::Error with a one-line message; HDF5's own error stack
// printing is switched off.
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace percola::h5 {

class File {
 public:
  // Create `path` atomically: data goes to a temporary file next to it, which
  // replaces `path` only when commit() is called. Without commit() (an exception, a
  // kill) the temporary file is removed and `path` is untouched.
  static File create(const std::string& path);
  // Open an existing file read-only; a missing or unreadable file is a clear Error.
  static File open(const std::string& path);

  File(File&& other) noexcept;
  File& operator=(File&& other) noexcept;
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  ~File();

  void commit();
  // A hash of every dataset's name and values (not of the file's bytes, which hold
  // timestamps), as 16 hex digits: what a checkpoint records of its inputs.
  std::string data_hash() const;
  const std::string& path() const { return path_; }

  // Groups are created on demand by the writers ("a/b/c" creates a and a/b).
  void create_group(const std::string& group);
  bool exists(const std::string& object) const;

  // Datasets: row-major with the given shape (empty shape = 1-D of data.size()).
  void write(const std::string& name, const std::vector<double>& data,
             const std::string& unit, const std::vector<std::size_t>& shape = {});
  void write(const std::string& name, const std::vector<std::int64_t>& data,
             const std::string& unit, const std::vector<std::size_t>& shape = {});
  void write(const std::string& name, const std::vector<std::uint64_t>& data,
             const std::string& unit, const std::vector<std::size_t>& shape = {});
  void write(const std::string& name, const std::vector<std::int32_t>& data,
             const std::string& unit, const std::vector<std::size_t>& shape = {});

  // Extensible datasets: `name` starts with no rows, each row of `row_shape` (e.g. {K, 3});
  // its first dimension is unlimited and it is stored in chunks of `chunk_rows` rows.
  // append_rows() adds whole rows at the end (data.size() a multiple of the row's size).
  void create_rows(const std::string& name, const std::vector<std::size_t>& row_shape, bool integers,
                   const std::string& unit, std::size_t chunk_rows);
  void append_rows(const std::string& name, const std::vector<double>& data);
  void append_rows(const std::string& name, const std::vector<std::int64_t>& data);

  std::vector<double> read_doubles(const std::string& name) const;
  std::vector<std::int64_t> read_int64(const std::string& name) const;
  std::vector<std::uint64_t> read_uint64(const std::string& name) const;
  std::vector<std::int32_t> read_int32(const std::string& name) const;
  std::vector<std::size_t> shape(const std::string& name) const;

  // Attributes on an object ("/" for the root, a group or a dataset path).
  void set_attr(const std::string& object, const std::string& name, double value);
  void set_attr(const std::string& object, const std::string& name, std::int64_t value);
  void set_attr(const std::string& object, const std::string& name, const std::string& value);
  void set_attr(const std::string& object, const std::string& name, const char* value) {
    set_attr(object, name, std::string(value));
  }
  bool has_attr(const std::string& object, const std::string& name) const;
  double attr_double(const std::string& object, const std::string& name) const;
  std::int64_t attr_int(const std::string& object, const std::string& name) const;
  std::string attr_string(const std::string& object, const std::string& name) const;
  // Names of all attributes of an object, in creation order.
  std::vector<std::string> attr_names(const std::string& object) const;

 private:
  File() = default;
  void close() noexcept;
  void ensure_parent_groups(const std::string& name);
  template <class T>
  void write_impl(const std::string& name, const std::vector<T>& data, std::int64_t type,
                  const std::string& unit, const std::vector<std::size_t>& shape);
  template <class T>
  void append_impl(const std::string& name, const std::vector<T>& data, std::int64_t type);
  template <class T>
  std::vector<T> read_impl(const std::string& name, std::int64_t type) const;

  std::int64_t id_ = -1;  // hid_t
  std::string path_;      // final path
  std::string tmp_path_;  // non-empty while an uncommitted created file exists (in memory)
  bool writable_ = false;
};

}  // namespace percola::h5

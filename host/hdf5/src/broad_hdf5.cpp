#include "imulab/hdf5/broad_hdf5.hpp"

#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "imulab/io/output_file.hpp"

namespace imulab::host {
namespace {

// HDF5 1.10 crashes in the clean-up it runs at exit (H5F__close_cb, from H5_term_library) when a file
// whose close failed, as on a full disk, is still registered: the program that had reported the error
// then dies of SIGSEGV. Every file written here is closed before its writer returns, or abandoned as
// a temporary that is removed, and a reader's file is closed by its handle, so that clean-up has
// nothing to do: it is not installed (H5dont_atexit, before the library's first call).
[[maybe_unused]] const bool kNoCleanupAtExit = [] { return H5dont_atexit() >= 0; }();

constexpr const char* kExtraGroup = "imulab_extra";
constexpr const char* kMetaPrefix = "imulab_";

// Owns one HDF5 identifier and closes it with the matching H5?close.
class Handle {
 public:
  Handle() = default;
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Handle(Handle&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
  Handle& operator=(Handle&& o) noexcept {
    std::swap(id_, o.id_);
    std::swap(close_, o.close_);
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() {
    if (id_ >= 0 && close_ != nullptr) close_(id_);
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = H5I_INVALID_HID;
  herr_t (*close_)(hid_t) = nullptr;
};

// HDF5 prints its own error stack by default; imulab reports errors itself, with the file named.
void silence_hdf5() {
  static const bool done = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)done;
}

[[noreturn]] void fail(const std::string& file, const std::string& field, const std::string& message,
                       std::string value = {}) {
  throw InputError({file, 0, 0, field, std::move(value)}, message);
}

bool has_link(hid_t loc, const char* name) { return H5Lexists(loc, name, H5P_DEFAULT) > 0; }

std::vector<hsize_t> dims_of(hid_t dset) {
  Handle space(H5Dget_space(dset), H5Sclose);
  const int rank = H5Sget_simple_extent_ndims(space.get());
  std::vector<hsize_t> dims(rank > 0 ? std::size_t(rank) : 0U);
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

// zlib's deflate compresses at most about 1032:1; 1100 leaves a margin.
constexpr double kDeflateMaxRatio = 1100.0;

// A dataset's declared rows are checked before they are allocated: a file of a few KB can declare
// billions (chunks never written read back as the fill value). Refused: rows that as doubles would
// take more than half of this machine's memory, and rows whose stored bytes are fewer than any
// compression the dataset's filters (deflate, shuffle, checksum) can reach.
void check_declared_rows(const std::string& file, hid_t d, const std::string& name, std::size_t rows,
                         std::size_t cols) {
  if (rows == 0) return;
  const double as_doubles = double(rows) * double(cols) * double(sizeof(double));
  const double memory = double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGESIZE));
  if (memory > 0.0 && as_doubles > memory / 2.0)
    fail(file, name,
         fmt::format("declares {} rows ({:.3g} GB as doubles), more than half of this machine's memory", rows,
                     as_doubles / 1e9),
         std::to_string(rows));
  Handle type(H5Dget_type(d), H5Tclose);
  const double declared = double(rows) * double(cols) * double(H5Tget_size(type.get()));
  Handle dcpl(H5Dget_create_plist(d), H5Pclose);
  double max_ratio = 1.0;
  for (int k = 0, n = H5Pget_nfilters(dcpl.get()); k < n; ++k) {
    unsigned flags = 0;
    std::size_t nvalues = 0;
    const H5Z_filter_t f =
        H5Pget_filter2(dcpl.get(), unsigned(k), &flags, &nvalues, nullptr, 0, nullptr, nullptr);
    if (f == H5Z_FILTER_DEFLATE)
      max_ratio = kDeflateMaxRatio;
    else if (f != H5Z_FILTER_SHUFFLE && f != H5Z_FILTER_FLETCHER32)
      return;  // a filter whose bound is not known here: nothing to compare against
  }
  const double stored = double(H5Dget_storage_size(d));
  if (stored * max_ratio < declared)
    fail(file, name,
         fmt::format("declares {} rows ({:.3g} MB) but stores {} bytes: most of it was never written", rows,
                     declared / 1e6, stored),
         std::to_string(rows));
}

// Reads an (N) or (N, cols) numeric dataset as doubles, row-major; checks the shape.
std::vector<double> read_matrix(const std::string& file, hid_t loc, const std::string& name, std::size_t cols,
                                std::size_t& rows) {
  Handle d(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) fail(file, name, "cannot open dataset");
  const auto dims = dims_of(d.get());
  const bool ok = cols == 1 ? (dims.size() == 1 || (dims.size() == 2 && dims[1] == 1))
                            : (dims.size() == 2 && dims[1] == cols);
  if (!ok) {
    std::string shape;
    for (auto x : dims) shape += (shape.empty() ? "" : ", ") + std::to_string(x);
    fail(file, name,
         fmt::format("expected shape (N{})", cols == 1 ? std::string{} : fmt::format(", {}", cols)),
         "(" + shape + ")");
  }
  rows = dims.empty() ? 0 : std::size_t(dims[0]);
  check_declared_rows(file, d.get(), name, rows, cols);
  std::vector<double> out(rows * cols);
  Handle type(H5Dget_type(d.get()), H5Tclose);
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls != H5T_FLOAT && cls != H5T_INTEGER) fail(file, name, "dataset is not numeric");
  if (!out.empty() && H5Dread(d.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
    fail(file, name, "cannot read dataset");
  return out;
}

// Reads a boolean dataset stored as h5py does (enum of int8 FALSE/TRUE) or as plain integers.
std::vector<std::uint8_t> read_flags(const std::string& file, hid_t loc, const std::string& name,
                                     std::size_t& rows) {
  Handle d(H5Dopen2(loc, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!d.valid()) fail(file, name, "cannot open dataset");
  const auto dims = dims_of(d.get());
  if (dims.size() != 1) fail(file, name, "expected a 1-D dataset");
  rows = std::size_t(dims[0]);
  check_declared_rows(file, d.get(), name, rows, 1);
  Handle ftype(H5Dget_type(d.get()), H5Tclose);
  const H5T_class_t cls = H5Tget_class(ftype.get());
  std::vector<std::uint8_t> out(rows);
  if (cls == H5T_ENUM) {
    Handle mtype(H5Tget_native_type(ftype.get(), H5T_DIR_ASCEND), H5Tclose);
    if (H5Tget_size(mtype.get()) != 1) fail(file, name, "enum dataset with a base type wider than one byte");
    if (rows > 0 && H5Dread(d.get(), mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
      fail(file, name, "cannot read dataset");
    // Map by member name so that an enum with TRUE = 0 would still read right.
    std::array<char, 16> nm{};
    for (auto& v : out) {
      const auto raw = v;
      if (H5Tenum_nameof(ftype.get(), &raw, nm.data(), nm.size()) < 0)
        fail(file, name, "value is not a member of the enum", std::to_string(raw));
      v = std::strcmp(nm.data(), "TRUE") == 0 ? 1 : 0;
    }
  } else if (cls == H5T_INTEGER) {
    if (rows > 0 && H5Dread(d.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0)
      fail(file, name, "cannot read dataset");
    for (auto& v : out) v = v != 0 ? 1 : 0;
  } else {
    fail(file, name, "expected a boolean (enum or integer) dataset");
  }
  return out;
}

std::string read_string_attr(hid_t attr, hid_t type) {
  if (H5Tis_variable_str(type) > 0) {
    Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(mem.get(), H5T_VARIABLE);
    H5Tset_cset(mem.get(), H5Tget_cset(type));
    char* text = nullptr;
    if (H5Aread(attr, mem.get(), static_cast<void*>(&text)) < 0 || text == nullptr) return {};
    std::string out(text);
    H5free_memory(text);
    return out;
  }
  const std::size_t n = H5Tget_size(type);
  std::string out(n, '\0');
  Handle mem(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(mem.get(), n);
  if (H5Aread(attr, mem.get(), out.data()) < 0) return {};
  out.resize(std::strlen(out.c_str()));
  return out;
}

// Root attributes into metadata: sampling_rate -> sample_rate_hz, imulab_KEY -> KEY, others as is.
herr_t collect_attr(hid_t loc, const char* name, const H5A_info_t* /*info*/, void* data) {
  auto& meta = *static_cast<Metadata*>(data);
  Handle attr(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose);
  if (!attr.valid()) return 0;
  Handle type(H5Aget_type(attr.get()), H5Tclose);
  Handle space(H5Aget_space(attr.get()), H5Sclose);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) return 0;  // arrays: not metadata we can show
  std::string value;
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls == H5T_STRING) {
    value = read_string_attr(attr.get(), type.get());
  } else if (cls == H5T_FLOAT || cls == H5T_INTEGER) {
    double d = 0.0;
    if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &d) < 0) return 0;
    value = fmt::format("{}", d);
  } else {
    return 0;
  }
  std::string key = name;
  if (key == "sampling_rate") key = "sample_rate_hz";
  if (key.rfind(kMetaPrefix, 0) == 0) key = key.substr(std::strlen(kMetaPrefix));
  meta.set(std::move(key), std::move(value));
  return 0;
}

}  // namespace

bool is_hdf5_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::array<char, 8> sig{};
  if (!in.read(sig.data(), sig.size())) return false;
  return std::memcmp(sig.data(), "\x89HDF\r\n\x1a\n", 8) == 0;
}

Recording read_broad_hdf5(const std::string& path) { return read_broad_hdf5(path, BroadReadOptions{}); }

Recording read_broad_hdf5(const std::string& path, const BroadReadOptions& options) {
  silence_hdf5();
  if (!is_hdf5_file(path)) {
    std::ifstream probe(path);
    fail(path, "", probe ? "not an HDF5 file (no HDF5 signature)" : "cannot open file");
  }
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!file.valid()) fail(path, "", "cannot open HDF5 file");
  const hid_t root = file.get();

  Recording rec;
  rec.source = path;
  rec.meta.set("source_format", "broad-hdf5");
  hsize_t idx = 0;
  H5Aiterate2(root, H5_INDEX_NAME, H5_ITER_INC, &idx, collect_attr, &rec.meta);

  for (const char* required : {"imu_acc", "imu_gyr"}) {
    if (!has_link(root, required)) fail(path, required, "dataset missing (not a BROAD-layout file?)");
  }
  std::size_t n = 0;
  std::size_t rows = 0;
  const auto acc = read_matrix(path, root, "imu_acc", 3, n);
  const auto gyr = read_matrix(path, root, "imu_gyr", 3, rows);
  auto check_rows = [&](const char* name, std::size_t r) {
    if (r != n) fail(path, name, fmt::format("has {} rows where imu_acc has {}", r, n), std::to_string(r));
  };
  check_rows("imu_gyr", rows);

  std::vector<double> time;
  if (has_link(root, "time_s")) {
    time = read_matrix(path, root, "time_s", 1, rows);
    check_rows("time_s", rows);
  }
  const auto rate = rec.meta.get_number("sample_rate_hz");
  if (time.empty() && (!rate || !(*rate > 0.0)))
    fail(path, "sampling_rate", "root attribute missing or not a positive number, and no time_s dataset",
         rec.meta.get("sample_rate_hz").value_or(""));

  rec.samples.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    auto& s = rec.samples[i];
    s.time_s = time.empty() ? double(i) / *rate : time[i];
    for (std::size_t k = 0; k < 3; ++k) {
      s.acc_sensor_mps2[Eigen::Index(k)] = acc[3 * i + k];
      s.gyr_sensor_radps[Eigen::Index(k)] = gyr[3 * i + k];
    }
    for (std::size_t k = 0; k < 3; ++k) {
      if (!std::isfinite(acc[3 * i + k]) || !std::isfinite(gyr[3 * i + k])) {
        const bool bad_acc = !std::isfinite(acc[3 * i + k]);
        fail(path, fmt::format("{}[{}, {}]", bad_acc ? "imu_acc" : "imu_gyr", i, k),
             "sensor value is not finite", fmt::format("{}", bad_acc ? acc[3 * i + k] : gyr[3 * i + k]));
      }
    }
    if (!time.empty() && !std::isfinite(time[i]))
      fail(path, fmt::format("time_s[{}]", i), "time is not finite", fmt::format("{}", time[i]));
  }

  if (has_link(root, "seq")) {
    const auto seq = read_matrix(path, root, "seq", 1, rows);
    check_rows("seq", rows);
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].sequence = std::uint32_t(seq[i]);
    rec.has_sequence = true;
  }
  if (has_link(root, "device_time_us")) {
    // Read as integers: doubles would round microsecond counts above 2^53.
    Handle d(H5Dopen2(root, "device_time_us", H5P_DEFAULT), H5Dclose);
    const auto dims = dims_of(d.get());
    if (dims.size() != 1 || dims[0] != n) fail(path, "device_time_us", "expected shape (N)");
    check_declared_rows(path, d.get(), "device_time_us", n, 1);
    std::vector<std::uint64_t> us(n);
    if (n > 0 && H5Dread(d.get(), H5T_NATIVE_UINT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, us.data()) < 0)
      fail(path, "device_time_us", "cannot read dataset");
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].device_time_us = us[i];
    rec.has_device_time = true;
  }
  if (has_link(root, "temp_c")) {
    const auto t = read_matrix(path, root, "temp_c", 1, rows);
    check_rows("temp_c", rows);
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].temperature_c = t[i];
    rec.has_temperature = true;
  }
  auto read_vec3 = [&](const char* name, std::vector<Vec3d>& dst) {
    if (!has_link(root, name)) return;
    const auto m = read_matrix(path, root, name, 3, rows);
    check_rows(name, rows);
    dst.resize(n);
    for (std::size_t i = 0; i < n; ++i) dst[i] = Vec3d(m[3 * i], m[3 * i + 1], m[3 * i + 2]);
  };
  if (options.magnetometer && has_link(root, "imu_mag")) {
    std::vector<Vec3d> mag;
    read_vec3("imu_mag", mag);
    for (std::size_t i = 0; i < n; ++i) rec.samples[i].mag_sensor_uT = mag[i];
    rec.has_mag = true;
  }
  if (options.position) read_vec3("opt_pos", rec.truth_pos_m);
  if (has_link(root, "opt_quat")) {
    const auto m = read_matrix(path, root, "opt_quat", 4, rows);
    check_rows("opt_quat", rows);
    rec.truth_q_earth_sensor.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      rec.truth_q_earth_sensor[i] = Quatd{m[4 * i], m[4 * i + 1], m[4 * i + 2], m[4 * i + 3]};
  }
  if (has_link(root, "movement")) {
    rec.movement = read_flags(path, root, "movement", rows);
    check_rows("movement", rows);
  }
  if (options.extra && has_link(root, kExtraGroup)) {
    Handle group(H5Gopen2(root, kExtraGroup, H5P_DEFAULT), H5Gclose);
    H5G_info_t ginfo{};
    H5Gget_info(group.get(), &ginfo);
    // Creation order is tracked when imulab writes the group, so columns come back in file order.
    const bool ordered = [&] {
      Handle gcpl(H5Gget_create_plist(group.get()), H5Pclose);
      unsigned flags = 0;
      H5Pget_link_creation_order(gcpl.get(), &flags);
      return (flags & H5P_CRT_ORDER_TRACKED) != 0;
    }();
    for (hsize_t i = 0; i < ginfo.nlinks; ++i) {
      std::array<char, 512> nm{};
      if (H5Lget_name_by_idx(group.get(), ".", ordered ? H5_INDEX_CRT_ORDER : H5_INDEX_NAME, H5_ITER_INC, i,
                             nm.data(), nm.size(), H5P_DEFAULT) < 0)
        continue;
      ExtraColumn col{nm.data(), read_matrix(path, group.get(), nm.data(), 1, rows)};
      if (rows != n) check_rows(nm.data(), rows);
      rec.extra.push_back(std::move(col));
    }
  }
  return rec;
}

namespace {

struct Writer {
  std::string path;
  hid_t loc;

  void check(herr_t status, const std::string& what) const {
    if (status < 0) throw std::runtime_error(fmt::format("{}: cannot write {}", path, what));
  }

  void string_attr(const std::string& name, const std::string& value) const {
    Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(type.get(), H5T_VARIABLE);
    H5Tset_cset(type.get(), H5T_CSET_UTF8);
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle a(H5Acreate2(loc, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    const char* text = value.c_str();
    check(H5Awrite(a.get(), type.get(), static_cast<const void*>(&text)), "attribute " + name);
  }

  void double_attr(const std::string& name, double value) const {
    Handle space(H5Screate(H5S_SCALAR), H5Sclose);
    Handle a(H5Acreate2(loc, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
    check(H5Awrite(a.get(), H5T_NATIVE_DOUBLE, &value), "attribute " + name);
  }
};

// An (N) or (N, cols) dataset that grows as rows are appended: chunked (16384 rows), shuffled and
// gzip-compressed.
class GrowingDataset {
 public:
  GrowingDataset(const Writer& w, hid_t where, std::string name, hid_t file_type, hid_t memory_type,
                 std::size_t cols)
      : w_(w), name_(std::move(name)), memory_type_(memory_type), cols_(cols) {
    const int rank = cols == 1 ? 1 : 2;
    const std::array<hsize_t, 2> dims{0, hsize_t(cols)}, max{H5S_UNLIMITED, hsize_t(cols)},
        chunk{16384, hsize_t(cols)};
    Handle space(H5Screate_simple(rank, dims.data(), max.data()), H5Sclose);
    Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    H5Pset_chunk(dcpl.get(), rank, chunk.data());
    H5Pset_shuffle(dcpl.get());
    H5Pset_deflate(dcpl.get(), 4);
    d_ =
        Handle(H5Dcreate2(where, name_.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
               H5Dclose);
    if (!d_.valid()) throw std::runtime_error(fmt::format("{}: cannot create dataset {}", w_.path, name_));
  }

  // `values` holds rows × cols values of the memory type, row-major.
  void append(const void* values, std::size_t rows) {
    if (rows == 0) return;
    const int rank = cols_ == 1 ? 1 : 2;
    const std::array<hsize_t, 2> size{rows_ + rows, hsize_t(cols_)}, start{rows_, 0},
        count{hsize_t(rows), hsize_t(cols_)};
    w_.check(H5Dset_extent(d_.get(), size.data()), name_);
    Handle file_space(H5Dget_space(d_.get()), H5Sclose);
    w_.check(
        H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(), nullptr),
        name_);
    Handle memory_space(H5Screate_simple(rank, count.data(), nullptr), H5Sclose);
    w_.check(H5Dwrite(d_.get(), memory_type_, memory_space.get(), file_space.get(), H5P_DEFAULT, values),
             name_);
    rows_ += rows;
  }

 private:
  const Writer& w_;
  std::string name_;
  hid_t memory_type_;
  std::size_t cols_;
  Handle d_;
  hsize_t rows_ = 0;
};

// The enum h5py uses for numpy bool, so BROAD's own Python tools read the movement flags as bool.
Handle bool_enum() {
  Handle type(H5Tenum_create(H5T_NATIVE_INT8), H5Tclose);
  const std::int8_t f = 0;
  const std::int8_t t = 1;
  H5Tenum_insert(type.get(), "FALSE", &f);
  H5Tenum_insert(type.get(), "TRUE", &t);
  return type;
}

}  // namespace

struct BroadHdf5Writer::Impl {
  std::string path;
  OutputFile out;  // beside, then renamed: never through a link, never half a file
  Handle file;
  Writer w;
  Handle movement_type = bool_enum();
  Handle extra_group;
  std::optional<GrowingDataset> acc, gyr, mag, pos, quat, movement, time, seq, device_time, temp;
  std::vector<GrowingDataset> extra;
  std::vector<std::string> extra_names;
  bool has_mag = false, has_pos = false, has_quat = false, has_movement = false;
  bool has_seq = false, has_device_time = false, has_temp = false;
  std::optional<double> stated_rate;  // Hz, the metadata's; the times are checked against it
  std::size_t rows = 0;
  double first_time = 0.0, last_time = 0.0;
  Metadata meta;
  std::string source;
  std::vector<double> buf;

  explicit Impl(std::string p)
      : path(std::move(p)),
        out(path),
        file(H5Fcreate(out.temp_path().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose),
        w{path, file.get()} {
    if (!file.valid()) throw std::runtime_error(fmt::format("{}: cannot create HDF5 file", path));
  }

  void start(const Recording& r) {
    const hid_t root = file.get();
    meta = r.meta;
    source = r.source;
    if (const auto rate = r.nominal_rate_hz(); rate && *rate > 0.0) stated_rate = rate;
    acc.emplace(w, root, "imu_acc", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 3);
    gyr.emplace(w, root, "imu_gyr", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 3);
    has_mag = r.has_mag;
    has_pos = !r.truth_pos_m.empty();
    has_quat = !r.truth_q_earth_sensor.empty();
    has_movement = !r.movement.empty();
    if (has_mag) mag.emplace(w, root, "imu_mag", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 3);
    if (has_pos) pos.emplace(w, root, "opt_pos", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 3);
    if (has_quat) quat.emplace(w, root, "opt_quat", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 4);
    if (has_movement) movement.emplace(w, root, "movement", movement_type.get(), movement_type.get(), 1);
    // What the BROAD layout has no place for, so that reading the file gives the recording back.
    if (!stated_rate) time.emplace(w, root, "time_s", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 1);
    has_seq = r.has_sequence;
    has_device_time = r.has_device_time;
    has_temp = r.has_temperature;
    if (has_seq) seq.emplace(w, root, "seq", H5T_STD_U32LE, H5T_NATIVE_UINT32, 1);
    if (has_device_time) device_time.emplace(w, root, "device_time_us", H5T_STD_U64LE, H5T_NATIVE_UINT64, 1);
    if (has_temp) temp.emplace(w, root, "temp_c", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 1);
    if (!r.extra.empty()) {
      Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
      H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
      extra_group = Handle(H5Gcreate2(root, kExtraGroup, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
      extra.reserve(r.extra.size());
      for (const auto& e : r.extra) {
        std::string name = e.name;
        std::replace(name.begin(), name.end(), '/', '_');
        if (name.empty() || name == ".") name = "_";
        extra.emplace_back(w, extra_group.get(), name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 1);
        extra_names.push_back(e.name);
      }
    }
  }

  template <typename Get>
  void put3(GrowingDataset& d, std::size_t n, Get get) {
    buf.resize(3 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3d v = get(i);
      for (std::size_t k = 0; k < 3; ++k) buf[3 * i + k] = v[Eigen::Index(k)];
    }
    d.append(buf.data(), n);
  }

  // Times that are i / rate exactly (the stated rate) need no dataset; the first that is not makes
  // one, which then gets the times before it as they were.
  void put_times(const Recording& r) {
    const std::size_t n = r.size();
    if (!time) {
      std::size_t i = 0;
      while (i < n && r.samples[i].time_s == double(rows + i) / *stated_rate) ++i;
      if (i == n) return;
      time.emplace(w, file.get(), "time_s", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 1);
      buf.resize(rows);
      for (std::size_t k = 0; k < rows; ++k) buf[k] = double(k) / *stated_rate;
      time->append(buf.data(), rows);
    }
    buf.resize(n);
    for (std::size_t i = 0; i < n; ++i) buf[i] = r.samples[i].time_s;
    time->append(buf.data(), n);
  }

  void append(const Recording& r) {
    const std::size_t n = r.size();
    auto same = [&](bool had, std::size_t size, const char* what) {
      if (had ? size != n : size != 0)
        throw std::logic_error(fmt::format("{}: a chunk whose {} differs from the first's", path, what));
    };
    same(has_pos, r.truth_pos_m.size(), "reference position");
    same(has_quat, r.truth_q_earth_sensor.size(), "reference orientation");
    same(has_movement, r.movement.size(), "movement flags");
    if (r.has_mag != has_mag || r.has_sequence != has_seq || r.has_device_time != has_device_time ||
        r.has_temperature != has_temp || r.extra.size() != extra.size())
      throw std::logic_error(fmt::format("{}: a chunk with other columns than the first", path));
    for (std::size_t e = 0; e < extra.size(); ++e)
      if (r.extra[e].name != extra_names[e] || r.extra[e].values.size() != n)
        throw std::runtime_error(fmt::format("{}: extra column '{}' has {} values for {} samples", path,
                                             r.extra[e].name, r.extra[e].values.size(), n));
    if (n == 0) return;
    put3(*acc, n, [&](std::size_t i) { return r.samples[i].acc_sensor_mps2; });
    put3(*gyr, n, [&](std::size_t i) { return r.samples[i].gyr_sensor_radps; });
    if (has_mag) put3(*mag, n, [&](std::size_t i) { return r.samples[i].mag_sensor_uT; });
    if (has_pos) put3(*pos, n, [&](std::size_t i) { return r.truth_pos_m[i]; });
    if (has_quat) {
      buf.resize(4 * n);
      for (std::size_t i = 0; i < n; ++i) {
        const auto& t = r.truth_q_earth_sensor[i];
        buf[4 * i] = t.w;
        buf[4 * i + 1] = t.x;
        buf[4 * i + 2] = t.y;
        buf[4 * i + 3] = t.z;
      }
      quat->append(buf.data(), n);
    }
    if (has_movement) movement->append(r.movement.data(), n);
    put_times(r);
    if (has_seq) {
      std::vector<std::uint32_t> v(n);
      for (std::size_t i = 0; i < n; ++i) v[i] = r.samples[i].sequence;
      seq->append(v.data(), n);
    }
    if (has_device_time) {
      std::vector<std::uint64_t> v(n);
      for (std::size_t i = 0; i < n; ++i) v[i] = r.samples[i].device_time_us;
      device_time->append(v.data(), n);
    }
    if (has_temp) {
      buf.resize(n);
      for (std::size_t i = 0; i < n; ++i) buf[i] = r.samples[i].temperature_c;
      temp->append(buf.data(), n);
    }
    for (std::size_t e = 0; e < extra.size(); ++e) extra[e].append(r.extra[e].values.data(), n);
    if (rows == 0) first_time = r.samples.front().time_s;
    last_time = r.samples.back().time_s;
    rows += n;
  }

  void commit(const Metadata& final_meta) {
    double rate = stated_rate.value_or(0.0);
    if (!(rate > 0.0) && rows > 1 && last_time > first_time)
      rate = double(rows - 1) / (last_time - first_time);
    if (!(rate > 0.0)) rate = 1.0;  // one sample and no stated rate: any rate describes it; time_s keeps it
    w.double_attr("sampling_rate", rate);
    w.string_attr("info", final_meta.get("info").value_or("Recorded with imulab; converted from " + source));
    for (const auto& [key, value] : final_meta.entries()) {
      if (key == "info" || key == "sample_rate_hz" || key == "source_format") continue;
      w.string_attr(kMetaPrefix + key, value);
    }
    acc.reset(), gyr.reset(), mag.reset(), pos.reset(), quat.reset(), movement.reset();
    time.reset(), seq.reset(), device_time.reset(), temp.reset();
    extra.clear();
    extra_group = Handle();
    if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0)
      throw std::runtime_error(path + ": cannot flush HDF5 file");
    file = Handle();  // closed before the rename
    out.commit();
  }
};

BroadHdf5Writer::BroadHdf5Writer(std::string path) : path_(std::move(path)) {}
BroadHdf5Writer::~BroadHdf5Writer() = default;

void BroadHdf5Writer::append(const Recording& chunk) {
  if (!impl_) {
    if (chunk.samples.empty()) {  // without rows a chunk cannot show its columns: the first with rows decides
      if (!first_empty_) first_empty_ = std::make_unique<Recording>(chunk);
      return;
    }
    silence_hdf5();
    impl_ = std::make_unique<Impl>(path_);
    if (first_empty_) {
      Recording first = chunk;
      first.meta = first_empty_->meta;
      first.source = first_empty_->source;
      impl_->start(first);
    } else {
      impl_->start(chunk);
    }
  }
  impl_->append(chunk);
}

void BroadHdf5Writer::commit(const Metadata* final_meta) {
  if (!impl_) {  // no rows: the columns of the first chunk, if any
    silence_hdf5();
    impl_ = std::make_unique<Impl>(path_);
    impl_->start(first_empty_ ? *first_empty_ : Recording{});
  }
  impl_->commit(final_meta != nullptr ? *final_meta : impl_->meta);
}

std::size_t BroadHdf5Writer::rows() const { return impl_ ? impl_->rows : 0; }

void write_broad_hdf5(const std::string& path, const Recording& rec) {
  BroadHdf5Writer w(path);
  w.append(rec);
  w.commit();
}

}  // namespace imulab::host

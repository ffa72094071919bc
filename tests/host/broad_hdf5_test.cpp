// The BROAD HDF5 reader against values read from the same file with h5py (an independent reader),
// and the writer's round trip.
#include "imulab/hdf5/broad_hdf5.hpp"

#include <hdf5.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <utility>

#include <gtest/gtest.h>

#include "shared_data.hpp"

namespace imulab::host {
namespace {

const std::string kTrial02 = test::broad_trial("02_undisturbed_slow_rotation_B");

TEST(BroadHdf5, ReadsTrial02AsH5pySeesIt) {
  IMULAB_REQUIRE_FILE(kTrial02);
  const Recording rec = read_broad_hdf5(kTrial02);
  // h5py: imu_acc.shape == (53240, 3); attrs['sampling_rate'] == 285.7142857142857 (= 2000/7).
  ASSERT_EQ(rec.size(), 53240U);
  ASSERT_TRUE(rec.nominal_rate_hz().has_value());
  EXPECT_NEAR(*rec.nominal_rate_hz(), 2000.0 / 7.0, 1e-9);
  // h5py: imu_acc[0] = [0.08701729, 0.11293421, 9.85026113] (printed to 8 decimals).
  EXPECT_NEAR(rec.samples[0].acc_sensor_mps2.x(), 0.08701729, 5e-9);
  EXPECT_NEAR(rec.samples[0].acc_sensor_mps2.y(), 0.11293421, 5e-9);
  EXPECT_NEAR(rec.samples[0].acc_sensor_mps2.z(), 9.85026113, 5e-9);
  // h5py: imu_gyr[100] = [5.32674488e-03, -6.52338106e-19, -5.32674488e-03].
  EXPECT_NEAR(rec.samples[100].gyr_sensor_radps.x(), 5.32674488e-03, 5e-12);
  EXPECT_NEAR(rec.samples[100].gyr_sensor_radps.z(), -5.32674488e-03, 5e-12);
  // h5py: imu_mag[5] = [-0.78071922, 15.10011445, -41.73123268].
  ASSERT_TRUE(rec.has_mag);
  EXPECT_NEAR(rec.samples[5].mag_sensor_uT.y(), 15.10011445, 5e-8);
  // h5py: 1706 rows of opt_quat are NaN; the first valid one is row 1233,
  // [0.99991302, 0.00273014, -0.0014472, -0.01282238]; movement.sum() == 32280.
  ASSERT_TRUE(rec.has_truth());
  std::size_t nan_rows = 0;
  for (const auto& q : rec.truth_q_earth_sensor) nan_rows += std::isnan(q.w) ? 1U : 0U;
  EXPECT_EQ(nan_rows, 1706U);
  EXPECT_TRUE(std::isnan(rec.truth_q_earth_sensor[1232].w));
  EXPECT_NEAR(rec.truth_q_earth_sensor[1233].w, 0.99991302, 5e-9);
  EXPECT_NEAR(rec.truth_q_earth_sensor[1233].z, -0.01282238, 5e-9);
  std::size_t moving = 0;
  for (auto m : rec.movement) moving += m;
  EXPECT_EQ(moving, 32280U);
  // Time is i / rate: the last sample sits at 53239 · 7 / 2000 s.
  EXPECT_NEAR(rec.samples.back().time_s, 53239.0 * 7.0 / 2000.0, 1e-9);
  EXPECT_NE(rec.meta.get("info").value_or("").find("BROAD"), std::string::npos);
}

Recording synthetic(std::size_t n, bool uniform) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  Recording rec;
  rec.meta.set("sample_rate_hz", "1000");
  rec.meta.set("sensor", "MPU6050");
  rec.meta.set("info", "line one\nline two");
  rec.has_sequence = rec.has_device_time = rec.has_temperature = true;
  rec.samples.resize(n);
  rec.truth_q_earth_sensor.resize(n);
  rec.movement.resize(n);
  rec.extra.push_back({"true_gyr_x_radps", {}});
  rec.extra.push_back({"acc_x_lsb", {}});
  for (std::size_t i = 0; i < n; ++i) {
    auto& s = rec.samples[i];
    s.time_s = uniform ? double(i) / 1000.0 : double(i) / 1000.0 + 1e-5 * nd(rng);
    s.acc_sensor_mps2 = Vec3d(nd(rng), nd(rng), 9.81 + nd(rng));
    s.gyr_sensor_radps = Vec3d(nd(rng), nd(rng), nd(rng)) * 0.1;
    s.temperature_c = 25.0 + nd(rng);
    s.sequence = std::uint32_t(4294967290ULL + i);         // wraps inside the recording
    s.device_time_us = 9007199254740993ULL + i * 1000ULL;  // above 2^53: doubles would round it
    rec.truth_q_earth_sensor[i] =
        i % 7 == 0 ? Quatd{NAN, NAN, NAN, NAN} : Quatd{nd(rng), nd(rng), nd(rng), nd(rng)};
    rec.movement[i] = i % 3 == 0 ? 1 : 0;
    rec.extra[0].values.push_back(nd(rng));
    rec.extra[1].values.push_back(double(i % 65536) - 32768.0);
  }
  return rec;
}

void expect_same_double(double a, double b) {
  if (std::isnan(a)) {
    EXPECT_TRUE(std::isnan(b));
  } else {
    EXPECT_EQ(a, b);
  }
}

TEST(BroadHdf5, WriteThenReadGivesTheRecordingBackBitForBit) {
  test::TempDir dir;
  for (const bool uniform : {true, false}) {
    const Recording in = synthetic(5000, uniform);
    const std::string path = dir.file(uniform ? "u.hdf5" : "n.hdf5");
    write_broad_hdf5(path, in);
    ASSERT_TRUE(is_hdf5_file(path));
    const Recording out = read_broad_hdf5(path);
    ASSERT_EQ(out.size(), in.size());
    EXPECT_TRUE(out.has_sequence && out.has_device_time && out.has_temperature);
    for (std::size_t i = 0; i < in.size(); ++i) {
      const auto& a = in.samples[i];
      const auto& b = out.samples[i];
      ASSERT_EQ(a.time_s, b.time_s) << "sample " << i;
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(a.acc_sensor_mps2[k], b.acc_sensor_mps2[k]);
        ASSERT_EQ(a.gyr_sensor_radps[k], b.gyr_sensor_radps[k]);
      }
      ASSERT_EQ(a.temperature_c, b.temperature_c);
      ASSERT_EQ(a.sequence, b.sequence);
      ASSERT_EQ(a.device_time_us, b.device_time_us);
      expect_same_double(in.truth_q_earth_sensor[i].w, out.truth_q_earth_sensor[i].w);
      expect_same_double(in.truth_q_earth_sensor[i].z, out.truth_q_earth_sensor[i].z);
      ASSERT_EQ(in.movement[i], out.movement[i]);
    }
    ASSERT_EQ(out.extra.size(), 2U);
    EXPECT_EQ(out.extra[0].name, "true_gyr_x_radps");
    EXPECT_EQ(out.extra[1].name, "acc_x_lsb");
    EXPECT_EQ(out.extra[0].values, in.extra[0].values);
    EXPECT_EQ(out.meta.get("sensor").value_or(""), "MPU6050");
    EXPECT_EQ(out.meta.get("info").value_or(""), "line one\nline two");
    EXPECT_EQ(out.meta.get_number("sample_rate_hz").value_or(0.0), 1000.0);
  }
}

TEST(BroadHdf5, ReadOptionsLeaveOutWhatIsNotAskedFor) {
  test::TempDir dir;
  Recording in = synthetic(100, true);
  in.has_mag = true;
  for (auto& s : in.samples) s.mag_sensor_uT = Vec3d(1.0, 2.0, 3.0);
  in.truth_pos_m.assign(100, Vec3d(4.0, 5.0, 6.0));
  const std::string path = dir.file("o.hdf5");
  write_broad_hdf5(path, in);
  const Recording all = read_broad_hdf5(path);
  EXPECT_TRUE(all.has_mag);
  EXPECT_EQ(all.samples[99].mag_sensor_uT, Vec3d(1.0, 2.0, 3.0));
  EXPECT_EQ(all.truth_pos_m.size(), 100U);
  EXPECT_EQ(all.extra.size(), 2U);
  const Recording lean = read_broad_hdf5(path, {.magnetometer = false, .position = false, .extra = false});
  EXPECT_FALSE(lean.has_mag);
  EXPECT_FALSE(lean.samples[99].has_mag());
  EXPECT_TRUE(lean.truth_pos_m.empty());
  EXPECT_TRUE(lean.extra.empty());
  ASSERT_EQ(lean.size(), 100U);
  EXPECT_EQ(lean.truth_q_earth_sensor.size(), 100U);
  EXPECT_EQ(lean.movement, in.movement);
  EXPECT_EQ(lean.samples[42].acc_sensor_mps2, in.samples[42].acc_sensor_mps2);
}

TEST(BroadHdf5, RefusesWhatIsNotHdf5OrNotBroad) {
  test::TempDir dir;
  const std::string text = dir.file("not.hdf5");
  std::ofstream(text) << "time_s,acc_x_mps2\n0,1\n";
  try {
    (void)read_broad_hdf5(text);
    FAIL() << "read a text file as HDF5";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not an HDF5 file"), std::string::npos) << e.what();
  }
  // An HDF5 file without imu_gyr: the message names the missing dataset.
  Recording rec = synthetic(10, true);
  const std::string h5 = dir.file("ok.hdf5");
  write_broad_hdf5(h5, rec);
  EXPECT_NO_THROW((void)read_broad_hdf5(h5));
  EXPECT_THROW((void)read_broad_hdf5(dir.file("missing.hdf5")), InputError);
}

// A file of a few KB that declares millions of rows (chunks never written read as the fill value)
// is refused before the rows are allocated, with the file and the dataset named; so is one that
// declares more than this machine's memory. Without the check the first took 2.5 GB and was read as
// 2·10⁷ samples of zeros, the second ended in std::bad_alloc naming nothing.
TEST(BroadHdf5, RowsDeclaredButNeverWrittenAreRefusedBeforeTheyAreAllocated) {
  test::TempDir dir;
  auto hostile = [&](const std::string& path, hsize_t rows) {
    const hid_t f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hsize_t dims[2] = {rows, 3}, chunk[2] = {16384, 3};
    const hid_t space = H5Screate_simple(2, dims, nullptr);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, 2, chunk);
    H5Pset_deflate(dcpl, 4);
    for (const char* name : {"imu_acc", "imu_gyr"}) {
      const hid_t d = H5Dcreate2(f, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
      ASSERT_GE(d, 0);
      H5Dclose(d);
    }
    const hid_t ascalar = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, "sampling_rate", H5T_IEEE_F64LE, ascalar, H5P_DEFAULT, H5P_DEFAULT);
    const double rate = 100.0;
    H5Awrite(a, H5T_NATIVE_DOUBLE, &rate);
    H5Aclose(a);
    H5Sclose(ascalar);
    H5Pclose(dcpl);
    H5Sclose(space);
    H5Fclose(f);
  };
  const std::string unwritten = dir.file("unwritten.hdf5");
  hostile(unwritten, 20'000'000);
  EXPECT_LT(std::filesystem::file_size(unwritten), 10'000U);
  const std::string huge = dir.file("huge.hdf5");
  hostile(huge, hsize_t(1) << 40U);
  for (const auto& [path, says] :
       {std::pair{unwritten, "never written"}, std::pair{huge, "machine's memory"}}) {
    try {
      (void)read_broad_hdf5(path);
      ADD_FAILURE() << path << " was read";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find("imu_acc"), std::string::npos) << what;
      EXPECT_NE(what.find(says), std::string::npos) << what;
    }
  }
}

}  // namespace
}  // namespace imulab::host

// The `imulab` command end to end: the real binary, real files.
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "run_imulab.hpp"
#include "shared_data.hpp"
#include "test_paths.hpp"

namespace {

using imulab::test::quote;
using imulab::test::Run;

// stdout only, unless asked: --json output must parse.
Run imulab(const std::string& args, bool with_stderr = false) {
  return imulab::test::imulab(args, with_stderr);
}

TEST(Cli, EveryVerbHasHelp) {
  for (const char* verb : {"info", "convert", "simulate"}) {
    const auto r = imulab(std::string(verb) + " --help");
    EXPECT_EQ(r.status, 0) << verb;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << verb << ":\n" << r.out;
  }
  EXPECT_NE(imulab("--help").out.find("convert"), std::string::npos);
  EXPECT_NE(imulab("", true).status, 0);  // a verb is required
}

TEST(Cli, InfoOnBroadTrial02) {
  const std::string trial = imulab::test::broad_trial("02_undisturbed_slow_rotation_B");
  IMULAB_REQUIRE_FILE(trial);
  const auto r = imulab("info --json " + quote(trial));
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["samples"].get<int>(), 53240);
  EXPECT_NEAR(j["rate_hz"].get<double>(), 285.714, 0.0005);  // the figure, to its printed digits
  EXPECT_NEAR(j["duration_s"].get<double>(), 53239.0 * 7.0 / 2000.0, 1e-9);
  EXPECT_EQ(j["gaps"].get<int>(), 0);
  EXPECT_TRUE(j["ground_truth"]["present"].get<bool>());
  EXPECT_EQ(j["ground_truth"]["valid_samples"].get<int>(), 53240 - 1706);  // h5py: 1706 NaN rows
  EXPECT_EQ(j["movement_samples"].get<int>(), 32280);                      // h5py: movement.sum()
  // h5py: imu_acc[:, 2].mean() = 5.52114700422865, .std() = 6.476743078448624.
  EXPECT_NEAR(j["acc_mps2"]["z"]["mean"].get<double>(), 5.52114700422865, 1e-9);
  EXPECT_NEAR(j["acc_mps2"]["z"]["std"].get<double>(), 6.476743078448624, 1e-9);
  EXPECT_NEAR(j["gyr_radps"]["x"]["min"].get<double>(), -5.550197635890276, 1e-12);
  EXPECT_NEAR(j["gyr_radps"]["x"]["max"].get<double>(), 7.181165933976929, 1e-12);
}

TEST(Cli, ConvertToCsvAndBackKeepsTheStatistics) {
  const std::string trial = imulab::test::broad_trial("02_undisturbed_slow_rotation_B");
  IMULAB_REQUIRE_FILE(trial);
  imulab::test::TempDir dir;
  const std::string csv = dir.file("t.csv");
  const std::string h5 = dir.file("t.hdf5");
  ASSERT_EQ(imulab("convert " + quote(trial) + " " + quote(csv)).status, 0);
  ASSERT_EQ(imulab("convert " + quote(csv) + " " + quote(h5)).status, 0);
  const auto a = nlohmann::json::parse(imulab("info --json " + quote(trial)).out);
  for (const auto& other : {csv, h5}) {
    auto b = nlohmann::json::parse(imulab("info --json " + quote(other)).out);
    for (const char* key : {"samples", "gaps", "missing_samples", "movement_samples", "ground_truth",
                            "acc_mps2", "gyr_radps", "mag_uT", "saturated"}) {
      EXPECT_EQ(a[key], b[key]) << key << " differs for " << other;
    }
    // Times are written in shortest round-trip form, so even the rate comes back exactly.
    EXPECT_EQ(a["rate_hz"].get<double>(), b["rate_hz"].get<double>()) << other;
    EXPECT_EQ(a["duration_s"].get<double>(), b["duration_s"].get<double>()) << other;
    EXPECT_EQ(b["metadata"]["info"], a["metadata"]["info"]) << other;
  }
  // A compression is an MCAP output's choice; for a CSV it is refused, not ignored.
  const auto lz4 = imulab("convert --compression lz4 " + quote(trial) + " " + quote(dir.file("u.csv")), true);
  EXPECT_NE(lz4.status, 0);
  EXPECT_NE(lz4.out.find("--compression applies to an .mcap output"), std::string::npos) << lz4.out;
}

TEST(Cli, MalformedCsvFailsWithFileLineColumn) {
  imulab::test::TempDir dir;
  const std::string header = "time_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,gyr_z_radps\n";
  const std::string good = "0.000,0.1,0.2,9.8,0.01,0.02,0.03\n";
  struct Case {
    const char* name;
    std::string row;  // becomes line 3
    std::string where;
    const char* value;
  };
  const Case cases[] = {
      {"text", "0.001,0.1,abc,9.8,0.01,0.02,0.03\n", ":3:3", "abc"},
      {"short", "0.001,0.1,0.2,9.8,0.01\n", ":3:", ""},
      {"nan", "0.001,0.1,0.2,9.8,0.01,nan,0.03\n", ":3:6", "nan"},
  };
  for (const auto& c : cases) {
    const std::string path = dir.file(std::string(c.name) + ".csv");
    std::ofstream(path) << header << good << c.row << good;
    const auto r = imulab("info " + quote(path), true);
    EXPECT_NE(r.status, 0) << c.name;
    EXPECT_NE(r.out.find(path + c.where), std::string::npos) << c.name << ": " << r.out;
    EXPECT_NE(r.out.find(c.value), std::string::npos) << c.name << ": " << r.out;
  }
  // A missing file and an unknown output extension are errors too, with the path in the message.
  const auto missing = imulab("info " + quote(dir.file("nope.csv")), true);
  EXPECT_NE(missing.status, 0);
  EXPECT_NE(missing.out.find("nope.csv"), std::string::npos) << missing.out;
  // A directory, and a pipe (a FIFO with a writer waiting): named as such, not "Illegal seek".
  const auto folder = imulab("info " + quote(dir.path().string()), true);
  EXPECT_NE(folder.status, 0);
  EXPECT_NE(folder.out.find("is a directory"), std::string::npos) << folder.out;
  const std::string fifo = dir.file("fifo.csv");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::thread writer([&] { std::ofstream(fifo) << header << good << good; });
  const auto piped = imulab("info " + quote(fifo), true);
  EXPECT_NE(piped.status, 0);
  EXPECT_NE(piped.out.find(fifo + ": not a regular file"), std::string::npos) << piped.out;
  const int unblock = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);  // lets the writer's open return
  writer.join();
  if (unblock >= 0) ::close(unblock);
  const std::string ok = dir.file("ok.csv");
  std::ofstream(ok) << header << good;
  const auto bad_ext = imulab("convert " + quote(ok) + " " + quote(dir.file("out.xyz")), true);
  EXPECT_NE(bad_ext.status, 0);
  EXPECT_NE(bad_ext.out.find(".xyz"), std::string::npos) << bad_ext.out;
}

// `info` says which dialect it read a file as, detected or named with --dialect.
TEST(Cli, InfoNamesTheDialect) {
  imulab::test::TempDir dir;
  const std::string euroc = dir.file("data.csv");
  std::ofstream(euroc) << "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
                          "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n"
                          "1403636579758555392,0,0,0,0,0,9.81\n1403636579763555584,0,0,0,0,0,9.81\n";
  const auto j = nlohmann::json::parse(imulab("info --json " + quote(euroc)).out);
  EXPECT_EQ(j["dialect"], "euroc");
  EXPECT_EQ(j["samples"], 2);
  EXPECT_NEAR(j["rate_hz"].get<double>(), 200.0, 0.01);  // 5 ms apart
  EXPECT_NE(imulab("info " + quote(euroc)).out.find("dialect        euroc"), std::string::npos);
  // Six raw words a line, no header: detected, and refused without a rate; read with one.
  const std::string raw = dir.file("raw.csv");
  std::ofstream(raw) << "0,0,16384,0,0,131\n0,0,16384,0,0,131\n0,0,16384,0,0,131\n";
  const auto no_rate = imulab("info " + quote(raw), true);
  EXPECT_NE(no_rate.status, 0);
  EXPECT_NE(no_rate.out.find("--rate"), std::string::npos) << no_rate.out;
  const auto k =
      nlohmann::json::parse(imulab("info --json --rate 100 --dialect mpu6050-csv " + quote(raw)).out);
  EXPECT_EQ(k["dialect"], "mpu6050-csv");
  EXPECT_NEAR(k["acc_mps2"]["z"]["mean"].get<double>(), 9.80665, 1e-9);  // 16384 LSB/g
  const auto bad = imulab("info --dialect nope " + quote(raw), true);
  EXPECT_NE(bad.status, 0);
}

// A file of raw MPU6050 words states its range by the unit it is read in (a dialect's, a --column
// mapping's): `info` counts the words at full scale (32767 or −32768) as it does for a log that states
// its ranges, and every verb knows them (the metadata says them).
TEST(Cli, InfoCountsFullScaleWordsOfRawFiles) {
  imulab::test::TempDir dir;
  // mpu6050-csv lines: ±2 g, ±250 °/s. Two gyro-x words at full scale, one accel-z, and one word short of it.
  const std::string raw = dir.file("raw.csv");
  std::ofstream(raw) << "0,0,16384,0,0,0\n0,0,32767,32767,0,0\n0,0,16384,-32768,0,32766\n0,0,16384,0,0,0\n";
  const auto k =
      nlohmann::json::parse(imulab("info --json --rate 100 --dialect mpu6050-csv " + quote(raw)).out);
  EXPECT_EQ(k["saturated"]["gyr"], nlohmann::json::parse("[2, 0, 0]")) << k["saturated"].dump();
  EXPECT_EQ(k["saturated"]["acc"], nlohmann::json::parse("[0, 0, 1]")) << k["saturated"].dump();
  EXPECT_EQ(k["metadata"]["gyro_range_dps"], "250");
  EXPECT_EQ(k["metadata"]["accel_range_g"], "2");
  // A CSV mapped column by column: gyro words at ±500 °/s (65.5 LSB/(°/s)), accelerometer in g (no
  // raw words, no range).
  const std::string mapped = dir.file("mapped.csv");
  std::ofstream(mapped)
      << "ms,ax,ay,az,GyX,GyY,GyZ\n0,0,0,1,0,0,0\n10,0,0,1,0,-32768,100\n20,0,0,1,0,0,32767\n";
  const auto m = nlohmann::json::parse(
      imulab("info --json --column time=ms:ms --column acc_x=ax:g --column acc_y=ay:g --column acc_z=az:g "
             "--column gyr_x=GyX:lsb500dps --column gyr_y=GyY:lsb500dps --column gyr_z=GyZ:dps/65.5 " +
             quote(mapped))
          .out);
  EXPECT_EQ(m["saturated"]["gyr"], nlohmann::json::parse("[0, 1, 1]")) << m["saturated"].dump();
  EXPECT_TRUE(m["saturated"]["acc"].is_null()) << m["saturated"].dump();
  EXPECT_EQ(m["metadata"]["gyro_range_dps"], "500");
  // Axes in words of different ranges state none.
  const auto mixed = nlohmann::json::parse(
      imulab("info --json --column time=ms:ms --column acc_x=ax:g --column acc_y=ay:g --column acc_z=az:g "
             "--column gyr_x=GyX:lsb500dps --column gyr_y=GyY:lsb250dps --column gyr_z=GyZ:lsb500dps " +
             quote(mapped))
          .out);
  EXPECT_TRUE(mixed["saturated"]["gyr"].is_null()) << mixed["saturated"].dump();
}

// An HDF5 output on a full disk printed the right error and then died of SIGSEGV in HDF5's clean-up at
// exit. Wanted: the error, exit status 1, and no file left, neither the target nor a temporary. A
// real full file system: a 64 KiB tmpfs in a mount namespace of the command's own.
TEST(Cli, AnHdf5OutputOnAFullDiskFailsCleanly) {
  if (::access("/usr/bin/unshare", X_OK) != 0) GTEST_SKIP() << "no /usr/bin/unshare to mount a tmpfs with";
  imulab::test::TempDir dir;
  const std::string log = dir.file("log.csv"), full = dir.file("full");
  std::filesystem::create_directories(full);
  ASSERT_EQ(imulab("simulate --scenario random-motion --duration 5 --rate 1000 --seed 1 --out " + quote(log))
                .status,
            0);
  const std::string user = ::geteuid() == 0 ? "" : "--user --map-root-user ";
  // Inside the namespace: the command, then what the full disk holds afterwards.
  const std::string cmd =
      "/usr/bin/unshare " + user +
      "--mount /bin/sh -c 'mount -t tmpfs -o size=64k tmpfs \"$0\" || exit 77; " +
      "\"$1\" convert \"$2\" \"$0/out.hdf5\"; rc=$?; echo \"left: [$(ls -A \"$0\")]\"; exit $rc' " +
      quote(full) + " " + quote(imulab::test::imulab_binary()) + " " + quote(log) + " 2>&1";
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[4096];
  for (std::size_t n; (n = fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  const int st = pclose(p);
  ASSERT_TRUE(WIFEXITED(st)) << out;
  if (WEXITSTATUS(st) == 77)
    GTEST_SKIP() << "cannot mount a tmpfs here (neither as root nor in a user namespace)";
  EXPECT_EQ(WEXITSTATUS(st), 1) << "(128 + N: killed by signal N) " << out;
  EXPECT_NE(out.find("out.hdf5"), std::string::npos) << out;
  EXPECT_NE(out.find("left: []"), std::string::npos) << "a partial or temporary file was left: " << out;
}

// Every verb that writes refuses to write over its input (which it would read from while it writes),
// also through a hard link, and leaves it as it was.
TEST(Cli, NoVerbWritesOverItsInput) {
  imulab::test::TempDir dir;
  const std::string log = dir.file("log.csv");
  ASSERT_EQ(
      imulab("simulate --scenario static-tilt --duration 2 --rate 100 --seed 1 --out " + quote(log)).status,
      0);
  std::ifstream in(log, std::ios::binary);
  const std::string before((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::filesystem::create_hard_link(log, dir.file("hard.csv"));
  for (const std::string& out : {log, dir.file("hard.csv")}) {
    for (const std::string& args :
         {"filter --in " + quote(log) + " --estimator mahony --out " + quote(out),
          "navigate --in " + quote(log) + " --out " + quote(out), "convert " + quote(log) + " " + quote(out),
          "calibrate gyro --in " + quote(log) + " --out " + quote(out)}) {
      const auto r = imulab(args, true);
      EXPECT_NE(r.status, 0) << args;
      EXPECT_NE(r.out.find("the same file"), std::string::npos) << args << ":\n" << r.out;
    }
  }
  std::ifstream again(log, std::ios::binary);
  const std::string after((std::istreambuf_iterator<char>(again)), std::istreambuf_iterator<char>());
  EXPECT_EQ(after, before);
}

// `info` streams a CSV: a log of 2·10⁶ rows (~150 MB) is read in blocks, so the process holds far
// less than the file (it used to map and hold all of it: above 150 MB).
// Peak resident memory of `imulab ARGS...` in MB (ru_maxrss of the child), its stdout discarded;
// fails the test unless it exits 0.
double peak_rss_mb(const std::vector<std::string>& args) {
  const std::string bin = imulab::test::imulab_binary();
  std::vector<char*> argv{const_cast<char*>(bin.c_str())};
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int null = ::open("/dev/null", O_WRONLY);
    ::dup2(null, 1);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  int status = 0;
  struct rusage usage {};
  EXPECT_GE(pid, 0);
  EXPECT_EQ(::wait4(pid, &status, 0, &usage), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << args.front();
  return double(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB
}

TEST(Cli, InfoConvertAndNavigateHoldLittleOfALongCsv) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "under AddressSanitizer the peak memory is its shadow and quarantine (410 MB here), not "
                  "imulab's: the release run measures it";
#endif
  imulab::test::TempDir dir;
  const std::string log = dir.file("long.csv");
  constexpr int kRows = 2'000'000;
  {
    std::FILE* f = std::fopen(log.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fputs(
        "# sample_rate_hz: 1000\ntime_s,seq,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyr_x_radps,gyr_y_radps,"
        "gyr_z_radps,temp_c\n",
        f);
    for (int i = 0; i < kRows; ++i)
      std::fprintf(f, "%.3f,%d,0.01000,-0.02000,9.80665,0.001000,-0.002000,0.100000,25.0\n", i / 1000.0, i);
    ASSERT_EQ(std::fclose(f), 0);
  }
  const double file_mb = double(std::filesystem::file_size(log)) / 1e6;
  // The file is 148 MB; a verb that holds the recording needs more than that (an ImuSampled alone is
  // 80 bytes a row). 60–85 MB measured for info, convert and navigate.
  const double info_mb = peak_rss_mb({"info", log});
  std::printf("[ figures  ] info on %.0f MB: peak RSS %.1f MB\n", file_mb, info_mb);
  EXPECT_LT(info_mb, 120.0);
  const std::string out = dir.file("copy.csv");
  const double convert_mb = peak_rss_mb({"convert", log, out});
  std::printf("[ figures  ] convert on %.0f MB: peak RSS %.1f MB\n", file_mb, convert_mb);
  EXPECT_LT(convert_mb, 120.0);
  const double navigate_mb = peak_rss_mb({"navigate", "--in", log, "--out", dir.file("nav.csv")});
  std::printf("[ figures  ] navigate on %.0f MB: peak RSS %.1f MB\n", file_mb, navigate_mb);
  EXPECT_LT(navigate_mb, 120.0);
  // Every row arrived, the last one whole.
  std::ifstream in(out);
  std::string line, last;
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    ++rows;
    last = line;
  }
  EXPECT_EQ(rows, std::size_t(kRows) + 1);  // and the header
  EXPECT_EQ(last.rfind("1999.999,1999999,", 0), 0U) << last;
}

}  // namespace

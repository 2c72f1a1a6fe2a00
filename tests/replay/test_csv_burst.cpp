// The CSV burst reader: every accepted layout and every rejected input of
// docs/csv-format.md, on real files where the file path matters.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <random>
#include <filesystem>
#include <fstream>

#include "milltwin/replay/csv_burst.hpp"
#include "milltwin/synth/drive_burst.hpp"

namespace fs = std::filesystem;
using milltwin::replay::CsvError;
using milltwin::replay::CsvOptions;
using milltwin::replay::parse_csv_burst;
using milltwin::replay::read_csv_burst;
using milltwin::replay::TimeUnit;

namespace {

constexpr double kRadPerSecPerRpm = 2.0 * 3.14159265358979323846 / 60.0;

fs::path temp_dir() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("milltwin-replay-test-" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

fs::path write_file(const std::string& name, const std::string& text) {
  const fs::path p = temp_dir() / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

// Expects rejection with "NAME:LINE: ..." where the reason contains `reason_part`.
void expect_rejected(const std::string& text, std::size_t line, const std::string& reason_part,
                     const CsvOptions& opt = {}) {
  try {
    parse_csv_burst("in.csv", text, opt);
    FAIL() << "accepted, expected rejection: " << reason_part;
  } catch (const CsvError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(e.reason().find(reason_part), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).rfind("in.csv:" + std::to_string(line) + ": ", 0), 0u) << e.what();
  }
}

}  // namespace

TEST(CsvBurst, ReadsPlainCommaFile) {
  const auto b = parse_csv_burst("a.csv", "time_s,rpm,torque_Nm,power_W\n0,400,4,167.5\n0.001,401,4.1,172.2\n");
  ASSERT_EQ(b.samples(), 2u);
  EXPECT_DOUBLE_EQ(b.t_s[1], 0.001);
  EXPECT_DOUBLE_EQ(b.rpm[1], 401);
  EXPECT_DOUBLE_EQ(b.torque_Nm[1], 4.1);
  EXPECT_DOUBLE_EQ(b.power_W[1], 172.2);
  EXPECT_FALSE(b.power_computed);
  EXPECT_TRUE(b.notices.empty());
  EXPECT_TRUE(b.gaps.empty());
  EXPECT_DOUBLE_EQ(b.sample_period_s, 0.001);
  EXPECT_DOUBLE_EQ(b.duration_s(), 0.001);
}

TEST(CsvBurst, ContentHashIsSha256OfTheBytes) {
  const std::string text = "time_s,rpm,torque_Nm\n0,1,2\n0.001,1,2\n";
  EXPECT_EQ(parse_csv_burst("a.csv", text).content_sha256, "0eece0fc77a54a92d39c4ca30d734d70270a481e03bae7548d8d76653ce8ef62");
  EXPECT_EQ(read_csv_burst(write_file("hash.csv", text).string()).content_sha256,
            "0eece0fc77a54a92d39c4ca30d734d70270a481e03bae7548d8d76653ce8ef62");
}

TEST(CsvBurst, DetectsSemicolonTabBomAndCrlf) {
  const auto semi = parse_csv_burst("s.csv", "\xEF\xBB\xBFtime_s;rpm;torque_Nm;power_W\r\n0;400;4;1\r\n0.001;400;4;2\r\n");
  ASSERT_EQ(semi.samples(), 2u);
  EXPECT_DOUBLE_EQ(semi.power_W[1], 2);
  const auto tab = parse_csv_burst("t.tsv", "time_s\trpm\ttorque_Nm\tpower_W\n0\t400\t4\t1\n0.001\t400\t4\t2\n");
  ASSERT_EQ(tab.samples(), 2u);
  EXPECT_DOUBLE_EQ(tab.torque_Nm[0], 4);
}

TEST(CsvBurst, ColumnsInAnyOrderCaseInsensitiveWithEveryAlias) {
  const char* times[] = {"time_s", "T_S", "Time"};
  const char* speeds[] = {"rpm", "Speed_RPM", "SPEED"};
  const char* torques[] = {"torque_Nm", "TORQUE"};
  const char* powers[] = {"power_W", "Power"};
  for (const char* t : times)
    for (const char* s : speeds)
      for (const char* q : torques)
        for (const char* p : powers) {
          const std::string text = std::string(p) + "," + q + "," + s + "," + t + "\n7,4,400,0\n8,4.5,401,0.001\n";
          const auto b = parse_csv_burst("x.csv", text);
          ASSERT_EQ(b.samples(), 2u) << text;
          EXPECT_DOUBLE_EQ(b.t_s[1], 0.001);
          EXPECT_DOUBLE_EQ(b.rpm[1], 401);
          EXPECT_DOUBLE_EQ(b.torque_Nm[1], 4.5);
          EXPECT_DOUBLE_EQ(b.power_W[1], 8);
        }
}

TEST(CsvBurst, MillisecondTimeColumnsAreScaled) {
  for (const char* name : {"t_ms", "TIME_MS"}) {
    const auto b = parse_csv_burst("ms.csv", std::string(name) + ",rpm,torque_Nm\n0,400,4\n1,400,4\n2,400,4\n");
    EXPECT_DOUBLE_EQ(b.t_s[2], 0.002) << name;
    EXPECT_DOUBLE_EQ(b.sample_period_s, 0.001);
  }
}

// Epoch milliseconds: the period is the step as written, exactly 1 ms, not the step of
// the ~1.7e9 s values (a 2.4e-7 s ulp: 4194 ulps, 72 ppm short).
TEST(CsvBurst, EpochMillisecondTimesGiveTheExactPeriod) {
  std::string text = "t_ms,rpm,torque_Nm\n";
  for (long long k = 0; k < 2000; ++k) text += std::to_string(1766400000000LL + k) + ",400,4\n";
  const auto b = parse_csv_burst("epoch_ms.csv", text);
  EXPECT_EQ(b.sample_period_s, 0.001);
  EXPECT_TRUE(b.gaps.empty());
  EXPECT_NEAR(b.t_s[1999] - b.t_s[0], 1.999, 1e-6);
}

TEST(CsvBurst, QuotedHeaderNamesAndSpacesAreAccepted) {
  const auto b = parse_csv_burst("q.csv", "\"time_s\", \"rpm\" ,torque_Nm\n 0 , 400 ,+4\n0.001,400,4\n");
  EXPECT_DOUBLE_EQ(b.torque_Nm[0], 4);
  EXPECT_DOUBLE_EQ(b.rpm[0], 400);
}

TEST(CsvBurst, UnknownColumnsAreIgnoredAndNamedOnce) {
  const auto b = parse_csv_burst("u.csv", "time_s,temp_C,rpm,torque_Nm,power_W,note\n0,25,400,4,1,a\n0.001,26,400,4,1,b\n");
  ASSERT_EQ(b.samples(), 2u);
  ASSERT_EQ(b.notices.size(), 1u);
  EXPECT_NE(b.notices[0].find("ignoring unknown columns: temp_C, note"), std::string::npos) << b.notices[0];
}

TEST(CsvBurst, WithoutPowerColumnPowerIsTorqueTimesAngularSpeed) {
  const auto b = parse_csv_burst("np.csv", "time_s,rpm,torque_Nm\n0,400,4\n0.001,300,5\n");
  EXPECT_TRUE(b.power_computed);
  EXPECT_NEAR(b.power_W[0], 4 * 400 * kRadPerSecPerRpm, 1e-12);
  EXPECT_NEAR(b.power_W[1], 5 * 300 * kRadPerSecPerRpm, 1e-12);
  ASSERT_EQ(b.notices.size(), 1u);
  EXPECT_NE(b.notices[0].find("power computed"), std::string::npos);
}

TEST(CsvBurst, OverridesReplaceAutoDetection) {
  CsvOptions opt;
  opt.delimiter = ';';
  opt.time_column = "zeit";
  opt.time_unit = TimeUnit::milliseconds;
  opt.rpm_column = "drehzahl";
  opt.torque_column = "moment";
  opt.power_column = "leistung";
  // Commas in the header would win auto-detection; the override says ';'.
  const auto b = parse_csv_burst("de.csv", "zeit;drehzahl;moment;leistung;a,b,c\n0;400;4;1;x\n1;400;4;2;y\n", opt);
  ASSERT_EQ(b.samples(), 2u);
  EXPECT_DOUBLE_EQ(b.t_s[1], 0.001);
  EXPECT_DOUBLE_EQ(b.power_W[1], 2);
  // A named column that is absent is an error naming it.
  CsvOptions missing;
  missing.power_column = "P_kW";
  expect_rejected("time_s,rpm,torque_Nm\n0,1,2\n", 1, "missing required power column 'P_kW'", missing);
}

TEST(CsvBurst, LastRowWithoutFinalNewlineIsARow) {
  const auto b = parse_csv_burst("n.csv", "time_s,rpm,torque_Nm\n0,400,4\n0.001,401,5");
  ASSERT_EQ(b.samples(), 2u);
  EXPECT_DOUBLE_EQ(b.torque_Nm[1], 5);
  const auto crlf = parse_csv_burst("n.csv", "time_s,rpm,torque_Nm\r\n0,400,4\r\n0.001,401,5\r");
  EXPECT_EQ(crlf.samples(), 2u);
}

TEST(CsvBurst, GapsAreAcceptedReportedAndCounted) {
  std::string text = "time_s,rpm,torque_Nm\n";
  std::size_t line = 1, gap_line = 0;
  for (int i = 0; i < 100; ++i) {
    if (i >= 40 && i < 45) continue;  // 5 missing samples
    ++line;
    if (i == 45) gap_line = line;
    text += std::to_string(i * 0.001) + ",400,4\n";
  }
  const auto b = parse_csv_burst("g.csv", text);
  EXPECT_EQ(b.samples(), 95u);
  ASSERT_EQ(b.gaps.size(), 1u);
  EXPECT_EQ(b.gaps[0].missing_samples, 5);
  EXPECT_EQ(b.gaps[0].line, gap_line);
  EXPECT_NEAR(b.gaps[0].t_start_s, 0.039, 1e-12);
  EXPECT_NEAR(b.gaps[0].t_end_s, 0.045, 1e-12);
  EXPECT_EQ(b.missing_samples(), 5);
  ASSERT_EQ(b.notices.size(), 2u);  // the gap, and the computed power
  EXPECT_NE(b.notices[0].find("1 gap(s), 5 missing samples (first at line"), std::string::npos) << b.notices[0];
  // With a stated nominal period of 2 ms, the 1 ms steps are not gaps and the
  // 6 ms step misses 2 samples.
  CsvOptions opt;
  opt.nominal_period_s = 0.002;
  const auto b2 = parse_csv_burst("g.csv", text, opt);
  ASSERT_EQ(b2.gaps.size(), 1u);
  EXPECT_EQ(b2.gaps[0].missing_samples, 2);
}

TEST(CsvBurst, NegativeSpeedGivesOneWarningWithLineAndCount) {
  const auto b = parse_csv_burst("neg.csv", "time_s,rpm,torque_Nm\n0,400,4\n0.001,-3.5,4\n0.002,-1,4\n");
  EXPECT_EQ(b.samples(), 3u);
  ASSERT_EQ(b.warnings.size(), 1u);
  EXPECT_EQ(b.warnings[0].rfind("neg.csv:3: negative speed -3.5 rpm (2 rows", 0), 0u) << b.warnings[0];
}

TEST(CsvBurst, RejectsBadFieldsWithFileLineAndReason) {
  const std::string h = "time_s,rpm,torque_Nm\n0,400,4\n";
  expect_rejected(h + "0.001,abc,4\n", 3, "not a number: 'abc' in column 'rpm'");
  expect_rejected(h + "0.001,400,4x\n", 3, "not a number: '4x' in column 'torque_Nm'");
  expect_rejected(h + "0.001,,4\n", 3, "empty field in column 'rpm'");
  expect_rejected(h + "0.001,400\n", 3, "row has 2 fields, header has 3");
  expect_rejected(h + "0.001,400,4,5\n", 3, "row has 4 fields, header has 3");
  expect_rejected(h + "0.001,nan,4\n", 3, "not a finite number: 'nan'");
  expect_rejected(h + "0.001,400,inf\n", 3, "not a finite number: 'inf'");
  expect_rejected(h + "0.001,400,-Infinity\n", 3, "not a finite number");
  expect_rejected(h + "0.001,400,1e999\n", 3, "out of range");
  expect_rejected(h + "0,400,4\n", 3, "time 0 s repeats");
  expect_rejected(h + "0.002,400,4\n0.001,400,4\n", 4, "time goes backwards: 0.001 s after 0.002 s");
}

TEST(CsvBurst, RejectsEmptyHeaderOnlyAndMissingColumns) {
  expect_rejected("", 1, "empty file");
  expect_rejected("time_s,rpm,torque_Nm\n", 2, "no data rows");
  expect_rejected("time_s,rpm,torque_Nm", 2, "no data rows");
  expect_rejected("\n0,1,2\n", 1, "empty header line");
  expect_rejected("time_s,torque_Nm\n0,1\n", 1, "missing required speed column");
  expect_rejected("rpm,torque_Nm\n0,1\n", 1, "missing required time column");
  expect_rejected("time_s,rpm\n0,1\n", 1, "missing required torque column");
  expect_rejected("time_s,t_ms,rpm,torque_Nm\n0,0,1,2\n", 1, "ambiguous time columns 'time_s' and 't_ms'");
}

TEST(CsvBurst, LineNumbersCountBomAndCrlfLines) {
  expect_rejected("\xEF\xBB\xBFtime_s;rpm;torque_Nm\r\n0;1;2\r\n0.001;1;2\r\n0.002;x;2\r\n", 4, "not a number: 'x'");
}

TEST(CsvBurst, RejectsBinaryGarbage) {
  std::string garbage = "time_s,rpm,torque_Nm\n0,400,4\n";
  garbage += std::string("\x7f" "ELF\x02\x01\x01\0\0\0", 10);
  expect_rejected(garbage, 3, "binary data");
  // A binary file from its first byte.
  std::string png("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16);
  expect_rejected(png, 1, "binary data");
}

TEST(CsvBurst, RejectsAMegabyteLineInBoundedMemory) {
  // A 64 MiB line is refused once it passes csv.max_line_bytes; the reader's
  // memory stays bounded (checked in a child process by its peak RSS).
  const fs::path p = temp_dir() / "long_line.csv";
  {
    std::ofstream f(p, std::ios::binary);
    f << "time_s,rpm,torque_Nm\n0,400,4\n0.001,";
    const std::string block(1 << 20, '7');
    for (int i = 0; i < 64; ++i) f << block;
    f << ",4\n";
  }
  try {
    read_csv_burst(p.string());
    FAIL() << "accepted a 64 MiB line";
  } catch (const CsvError& e) {
    EXPECT_EQ(e.line(), 3u);
    EXPECT_NE(e.reason().find("line longer than 65536 bytes"), std::string::npos) << e.what();
  }
#if !defined(__SANITIZE_ADDRESS__)
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      read_csv_burst(p.string());
    } catch (const CsvError&) {
    }
    ::_exit(0);
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  rusage usage{};
  ::getrusage(RUSAGE_CHILDREN, &usage);
  EXPECT_LT(usage.ru_maxrss, 40 * 1024) << "peak RSS of the reader, KiB";  // far below the 64 MiB line
#endif
  fs::remove(p);
}

TEST(CsvBurst, FileErrorsNameTheFile) {
  try {
    read_csv_burst((temp_dir() / "absent.csv").string());
    FAIL();
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("absent.csv: cannot open"), std::string::npos) << e.what();
  }
  try {
    read_csv_burst(temp_dir().string());
    FAIL();
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
}

TEST(CsvBurst, StreamingReaderAgreesWithInMemoryParserAcrossChunkBoundaries) {
  // 40 000 rows (> 1 MiB) so lines straddle the reader's chunks.
  milltwin::synth::DriveBurstParams p;
  p.duration_s = 40;
  const auto burst = milltwin::synth::synthesize_drive_burst(p);
  const std::string text = milltwin::synth::to_csv(burst);
  ASSERT_GT(text.size(), 1u << 20);
  const auto a = read_csv_burst(write_file("big.csv", text).string());
  const auto b = parse_csv_burst("big.csv", text);
  ASSERT_EQ(a.samples(), burst.t_s.size());
  EXPECT_EQ(a.t_s, b.t_s);
  EXPECT_EQ(a.rpm, b.rpm);
  EXPECT_EQ(a.torque_Nm, b.torque_Nm);
  EXPECT_EQ(a.power_W, b.power_W);
  EXPECT_EQ(a.content_sha256, b.content_sha256);
  for (std::size_t i = 0; i < a.samples(); i += 997) EXPECT_NEAR(a.torque_Nm[i], burst.torque_Nm[i], 5e-6);
}

TEST(CsvBurst, BundledFormatExamplesAllReadAlike) {
  const fs::path dir = fs::path(MILLTWIN_SOURCE_DIR) / "data" / "formats";
  const auto ref = read_csv_burst((dir / "comma.csv").string());
  ASSERT_EQ(ref.samples(), 1000u);
  for (const char* name : {"semicolon_bom_crlf.csv", "tab_ms.tsv", "no_power_extra_column.csv"}) {
    const auto b = read_csv_burst((dir / name).string());
    ASSERT_EQ(b.samples(), ref.samples()) << name;
    for (std::size_t i = 0; i < b.samples(); ++i) {
      ASSERT_NEAR(b.t_s[i], ref.t_s[i], 1e-9) << name;
      ASSERT_DOUBLE_EQ(b.rpm[i], ref.rpm[i]) << name;
      // computed power differs from the written one by the writer's rounding only
      ASSERT_NEAR(b.power_W[i], ref.power_W[i], 0.01) << name;
    }
  }
}

TEST(CsvBurst, InvalidOptionsAreRejectedByName) {
  CsvOptions opt;
  opt.gap_factor = 1.0;
  EXPECT_THROW(parse_csv_burst("o.csv", "time_s,rpm,torque_Nm\n0,1,2\n", opt), CsvError);
  try {
    parse_csv_burst("o.csv", "time_s,rpm,torque_Nm\n0,1,2\n", opt);
  } catch (const CsvError& e) {
    EXPECT_NE(std::string(e.what()).find("csv.gap_factor"), std::string::npos);
  }
}

TEST(CsvBurst, FastDecimalPathGivesTheSameDoublesAsFromChars) {
  // Plain decimals take a fast path; every value must be the correctly rounded
  // double, bit for bit what std::from_chars gives.
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> mag(-6, 6);
  std::string text = "time_ms,rpm,torque_Nm\n";  // 1 ms steps
  std::vector<std::string> fields;
  const char* formats[] = {"%.0f", "%.3f", "%.6f", "%.9f", "%.12f", "%.17g", "%.15e", "%+.4f"};
  for (int i = 0; i < 20000; ++i) {
    char buf[64];
    const double v = (rng() & 1 ? -1 : 1) * std::pow(10.0, mag(rng));
    std::snprintf(buf, sizeof buf, formats[i % 8], v);
    fields.push_back(buf);
    text += std::to_string(i) + ",400," + buf + "\n";
  }
  const auto b = parse_csv_burst("fast.csv", text);
  ASSERT_EQ(b.samples(), fields.size());
  for (std::size_t i = 0; i < fields.size(); ++i) {
    std::string_view f = fields[i];
    if (f.front() == '+') f.remove_prefix(1);
    double expected = 0;
    std::from_chars(f.data(), f.data() + f.size(), expected);
    ASSERT_EQ(std::memcmp(&expected, &b.torque_Nm[i], sizeof(double)), 0) << fields[i];
  }
}

// Named channels (csv.channels, replay --channel, a daemon's named registers): the columns
// asked for are read like the three, the others still ignored with a notice.
TEST(CsvBurst, NamedChannelColumnsAreReadInTheOrderAsked) {
  CsvOptions opt;
  opt.channel_columns = {"vial_temperature_C", "motor_current_A"};
  const auto b = parse_csv_burst("a.csv",
                                 "time_s,rpm,Motor_Current_A,torque_Nm,note,vial_temperature_C\n"
                                 "0,400,12.5,4,x,25.25\n0.001,401,12.75,4.1,y,25.5\n",
                                 opt);
  ASSERT_EQ(b.channels.size(), 2u);
  EXPECT_EQ(b.channels[0].name, "vial_temperature_C");
  EXPECT_EQ(b.channels[0].unit, "C");
  EXPECT_EQ(b.channels[0].values, (std::vector<double>{25.25, 25.5}));
  EXPECT_EQ(b.channels[1].name, "motor_current_A");  // matched ignoring case
  EXPECT_EQ(b.channels[1].unit, "A");
  EXPECT_EQ(b.channels[1].values, (std::vector<double>{12.5, 12.75}));
  ASSERT_EQ(b.notices.size(), 2u);
  EXPECT_NE(b.notices[0].find("ignoring unknown columns: note"), std::string::npos) << b.notices[0];
  // Without asking, the same file reads as before: the extra columns are unknown.
  const auto plain = parse_csv_burst("a.csv", "time_s,rpm,torque_Nm,vial_temperature_C\n0,400,4,25\n0.001,401,4,25\n");
  EXPECT_TRUE(plain.channels.empty());
  EXPECT_NE(plain.notices[0].find("ignoring unknown columns: vial_temperature_C"), std::string::npos);
}

TEST(CsvBurst, NamedChannelProblemsNameTheFileLineAndColumn) {
  CsvOptions opt;
  opt.channel_columns = {"vial_temperature_C"};
  const std::string h = "time_s,rpm,torque_Nm,vial_temperature_C\n0,400,4,25\n";
  expect_rejected("time_s,rpm,torque_Nm\n0,400,4\n", 1, "missing channel column 'vial_temperature_C'", opt);
  expect_rejected(h + "0.001,400,4,hot\n", 3, "not a number: 'hot' in column 'vial_temperature_C'", opt);
  expect_rejected(h + "0.001,400,4,\n", 3, "empty field in column 'vial_temperature_C'", opt);
  CsvOptions clash;
  clash.channel_columns = {"torque_Nm"};
  expect_rejected(h, 1, "is both a drive column and the channel 'torque_Nm'", clash);
  CsvOptions twice;
  twice.channel_columns = {"vial_temperature_C", "vial_temperature_C"};
  try {
    parse_csv_burst("in.csv", h, twice);
    FAIL() << "a channel asked for twice was accepted";
  } catch (const CsvError& e) {
    EXPECT_STREQ(e.what(), "in.csv: csv.channels: 'vial_temperature_C' is given twice");
  }
}

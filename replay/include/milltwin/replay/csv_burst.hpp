// milltwin::replay — reads recorded drive bursts (CSV, one row per 1 ms sample of
// speed, torque and power). Formats accepted: docs/csv-format.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace milltwin::replay {

enum class TimeUnit { auto_detect, seconds, milliseconds };

// Everything here is auto-detected when left unset; config and flags set it.
struct CsvOptions {
  std::optional<char> delimiter;  // ',', ';' or '\t'
  std::optional<std::string> time_column, rpm_column, torque_column, power_column;
  TimeUnit time_unit = TimeUnit::auto_detect;   // from the time column's name
  std::optional<double> nominal_period_s;       // default: the median time step
  double gap_factor = 1.5;                      // a step > gap_factor × period is a gap
  // A median time step beyond this (s) is taken for a wrong time unit (milliseconds
  // read as seconds) and the file is refused with a suggestion.
  double max_period_s = 0.5;
  std::size_t max_line_bytes = 64 * 1024;       // longer lines are rejected
  // Named channels to read beside the three (csv.channels, replay --channel, the daemon's
  // named registers): each must be a column of the file (its header name, matched
  // exactly, else ignoring case), numbers on every row. Their unit is the name's last
  // part after '_' (vial_temperature_C: C).
  std::vector<std::string> channel_columns;
};

// A named channel's samples, one per row (the same length as t_s).
struct ChannelSeries {
  std::string name;  // as asked for (vial_temperature_C)
  std::string unit;  // the name's part after its last '_' ("C"); "" when none
  std::vector<double> values;
};

// A rejected file: what() is "FILE:LINE: reason" (LINE 0 when no line applies).
class CsvError : public std::runtime_error {
 public:
  CsvError(std::string file, std::size_t line, std::string reason);
  const std::string& file() const { return file_; }
  std::size_t line() const { return line_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_;
  std::size_t line_;
  std::string reason_;
};

struct Gap {
  double t_start_s = 0;  // last sample before the gap
  double t_end_s = 0;    // first sample after it
  std::int64_t missing_samples = 0;
  std::size_t line = 0;  // line of the first sample after the gap
};

// One burst, as structure of arrays (all four, and each channel's values, the same length).
struct Burst {
  std::string file;
  std::string content_sha256;  // of the file's bytes
  std::vector<double> t_s, rpm, torque_Nm, power_W;
  std::vector<ChannelSeries> channels;  // CsvOptions::channel_columns, in that order
  bool power_computed = false;  // no power column: torque × angular speed
  double sample_period_s = 0;   // nominal period used for gap detection
  std::vector<Gap> gaps;
  std::vector<std::string> notices;   // informational, "FILE: ..." (unknown columns, gaps, ...)
  std::vector<std::string> warnings;  // physically doubtful values, "FILE:LINE: ..."

  std::size_t samples() const { return t_s.size(); }
  std::int64_t missing_samples() const;
  double duration_s() const { return t_s.empty() ? 0.0 : t_s.back() - t_s.front(); }
};

// Reads and validates a whole file, streaming it through a bounded buffer (memory
// grows with the number of rows, 32 bytes each, never with a line's length).
// Throws CsvError for a file it rejects; nothing is half-returned.
Burst read_csv_burst(const std::string& path, const CsvOptions& options = {});

// Hex SHA-256 of bytes: the identity of a burst (a file's bytes, or a live window's samples).
std::string sha256_hex(const void* data, std::size_t bytes);

// Same rules on text already in memory (`name` is used in messages).
Burst parse_csv_burst(const std::string& name, const std::string& text, const CsvOptions& options = {});

}  // namespace milltwin::replay

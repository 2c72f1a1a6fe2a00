#include "milltwin/synth/drive_burst.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <stdexcept>

namespace milltwin::synth {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

DriveBurst synthesize_drive_burst(const DriveBurstParams& p) {
  const auto n = static_cast<std::size_t>(std::llround(p.duration_s / p.sample_period_s));
  DriveBurst b;
  b.t_s.resize(n);
  b.rpm.resize(n);
  b.torque_Nm.resize(n);
  b.power_W.resize(n);
  std::mt19937_64 rng(p.seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double f_rev = p.setpoint_rpm / 60.0;
  const double phase = 2 * kPi * u01(rng);
  double jam_left_s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * p.sample_period_s;
    if (jam_left_s <= 0 && u01(rng) < p.jams_per_s * p.sample_period_s) jam_left_s = p.jam_duration_s;
    // A jam: torque rises in a half-sine while the drive fights back.
    double jam = 0;
    if (jam_left_s > 0) {
      jam = p.jam_torque_Nm * std::sin(kPi * (1.0 - jam_left_s / p.jam_duration_s));
      jam_left_s -= p.sample_period_s;
    }
    // The load's torque excursion; the drive answers along its torque–speed law,
    // so speed moves in opposite phase.
    const double load = p.revolution_torque_amplitude_Nm * std::sin(2 * kPi * f_rev * t + phase) + jam;
    const double hf = p.hf_torque_amplitude_Nm * std::sin(2 * kPi * p.hf_frequency_Hz * t);
    const double torque = p.mean_torque_Nm + load + hf + p.torque_noise_Nm * unit(rng);
    const double rpm = p.setpoint_rpm + load / p.law_slope_Nm_per_rpm + p.rpm_noise * unit(rng);
    b.t_s[i] = p.t0_s + t;
    b.rpm[i] = rpm;
    b.torque_Nm[i] = torque;
    b.power_W[i] = torque * rpm * 2 * kPi / 60.0;
  }
  return b;
}

DriveBurstParams batch_burst_params(bool softer_than_media, double milling_time_h, std::uint64_t seed) {
  DriveBurstParams p;
  p.seed = seed;
  if (softer_than_media) {
    p.mean_torque_Nm = 3.6 + 0.25 * milling_time_h;
    p.revolution_torque_amplitude_Nm = 0.45 + 0.12 * milling_time_h;
  } else {
    p.mean_torque_Nm = 5.0 - 0.25 * milling_time_h;
    p.revolution_torque_amplitude_Nm = 0.9 - 0.1 * milling_time_h;
  }
  return p;
}

std::string to_csv(const DriveBurst& b, const CsvStyle& s) {
  std::string out;
  out.reserve(b.t_s.size() * 40);
  const char d = s.delimiter;
  const char* eol = s.crlf ? "\r\n" : "\n";
  if (s.bom) out += "\xEF\xBB\xBF";
  out += s.time_in_ms ? "t_ms" : "time_s";
  out += d;
  out += "rpm";
  out += d;
  out += "torque_Nm";
  if (s.with_power) { out += d; out += "power_W"; }
  if (s.extra_column) { out += d; out += "temperature_C"; }
  out += eol;
  char buf[160];
  for (std::size_t i = 0; i < b.t_s.size(); ++i) {
    int len = s.time_in_ms ? std::snprintf(buf, sizeof buf, "%.3f", b.t_s[i] * 1e3)
                           : std::snprintf(buf, sizeof buf, "%.6f", b.t_s[i]);
    len += std::snprintf(buf + len, sizeof buf - static_cast<std::size_t>(len), "%c%.4f%c%.5f", d, b.rpm[i], d, b.torque_Nm[i]);
    if (s.with_power) len += std::snprintf(buf + len, sizeof buf - static_cast<std::size_t>(len), "%c%.3f", d, b.power_W[i]);
    if (s.extra_column) len += std::snprintf(buf + len, sizeof buf - static_cast<std::size_t>(len), "%c%.1f", d, 25.0);
    out.append(buf, static_cast<std::size_t>(len));
    if (s.final_newline || i + 1 < b.t_s.size()) out += eol;
  }
  return out;
}

void write_csv(const std::string& path, const DriveBurst& burst, const CsvStyle& style) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot write " + path);
  const std::string text = to_csv(burst, style);
  f.write(text.data(), static_cast<std::streamsize>(text.size()));
  if (!f) throw std::runtime_error("write failed: " + path);
}

}  // namespace milltwin::synth

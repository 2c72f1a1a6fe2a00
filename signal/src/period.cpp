#include "milltwin/signal/signal.hpp"

#include <fftw3.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace milltwin::signal {

double median_time_step_s(std::span<const double> t_s) {
  if (t_s.size() < 2) return std::numeric_limits<double>::quiet_NaN();
  std::vector<double> d(t_s.size() - 1);
  for (std::size_t i = 1; i < t_s.size(); ++i) d[i - 1] = t_s[i] - t_s[i - 1];
  const std::size_t mid = d.size() / 2;
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(mid), d.end());
  const double upper = d[mid];
  if (d.size() % 2 == 1) return upper;
  // Even count: the lower middle is the largest of the partition below mid.
  const double lower = *std::max_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

namespace {

// FFTW's planner (plan creation and destruction) is not thread-safe even across
// distinct plans; fftw_execute is. One PeriodFinder per thread is therefore only
// safe if planning is serialised process-wide.
std::mutex& planner_mutex() {
  static std::mutex m;
  return m;
}

// Plans kept per finder. Bursts come in a handful of lengths, so this is never
// reached in normal use; it only bounds memory for a long-running process fed
// many distinct lengths (least recently used plan is dropped).
constexpr std::size_t kMaxCachedPlans = 32;

// Grids longer than this multiple of the sample count are almost surely bad
// timestamps or a wrong sample period, not a real gappy burst.
constexpr double kMaxGridPerSample = 64.0;

// One r2c plan of length n with its aligned buffers and the Hann window.
struct Plan {
  explicit Plan(std::size_t len) : n(len), window(len) {
    const double denom = static_cast<double>(n - 1);
    for (std::size_t k = 0; k < n; ++k)
      window[k] = 0.5 * (1.0 - std::cos(2.0 * std::numbers::pi * static_cast<double>(k) / denom));
    // Raw resources last, so nothing after them can throw and leak them.
    in = static_cast<double*>(fftw_malloc(sizeof(double) * n));
    out = static_cast<fftw_complex*>(fftw_malloc(sizeof(fftw_complex) * (n / 2 + 1)));
    if (in != nullptr && out != nullptr) {
      std::lock_guard<std::mutex> lock(planner_mutex());
      plan = fftw_plan_dft_r2c_1d(static_cast<int>(n), in, out, FFTW_ESTIMATE);
    }
    if (plan == nullptr) {
      fftw_free(in);
      fftw_free(out);
      throw std::runtime_error("PeriodFinder: FFTW could not allocate or plan a transform of length " +
                               std::to_string(n));
    }
  }
  ~Plan() {
    {
      std::lock_guard<std::mutex> lock(planner_mutex());
      fftw_destroy_plan(plan);
    }
    fftw_free(in);
    fftw_free(out);
  }
  Plan(const Plan&) = delete;
  Plan& operator=(const Plan&) = delete;

  std::size_t n;
  std::vector<double> window;  // symmetric Hann of length n
  double* in = nullptr;
  fftw_complex* out = nullptr;
  fftw_plan plan = nullptr;
  std::uint64_t last_used = 0;
};

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("PeriodFinder: " + what); }

}  // namespace

struct PeriodFinder::Impl {
  std::map<std::size_t, std::unique_ptr<Plan>> plans;
  // Plans created: the number of distinct lengths, unless the bound above made a
  // length be planned again after eviction.
  std::size_t made = 0;
  std::uint64_t tick = 0;

  Plan& plan_for(std::size_t n) {
    ++tick;
    auto it = plans.find(n);
    if (it == plans.end()) {
      if (plans.size() >= kMaxCachedPlans) {
        auto oldest = std::min_element(plans.begin(), plans.end(), [](const auto& a, const auto& b) {
          return a.second->last_used < b.second->last_used;
        });
        plans.erase(oldest);
      }
      it = plans.emplace(n, std::make_unique<Plan>(n)).first;
      ++made;
    }
    it->second->last_used = tick;
    return *it->second;
  }
  Plan* transform(std::span<const double> t_s, std::span<const double> x, double sample_period_s);
};

PeriodFinder::PeriodFinder() : impl_(std::make_unique<Impl>()) {}
PeriodFinder::~PeriodFinder() = default;

std::size_t PeriodFinder::plans_made() const { return impl_->made; }

// Puts the samples on the grid, removes the mean, applies the window and transforms;
// nullptr when there are too few grid points.
Plan* PeriodFinder::Impl::transform(std::span<const double> t_s, std::span<const double> x, double sample_period_s) {
  if (t_s.size() != x.size()) bad("t_s and x differ in length");
  if (!(sample_period_s > 0.0) || !std::isfinite(sample_period_s)) bad("sample_period_s must be positive and finite");
  const std::size_t m = t_s.size();
  if (m == 0) return nullptr;

  for (std::size_t i = 0; i < m; ++i) {
    if (!std::isfinite(t_s[i]) || !std::isfinite(x[i])) bad("non-finite time or value at index " + std::to_string(i));
    if (i > 0 && t_s[i] < t_s[i - 1]) bad("t_s must be non-decreasing (index " + std::to_string(i) + ")");
  }

  // Grid extent, checked before llround so a huge span cannot overflow it.
  const double span_steps = (t_s[m - 1] - t_s[0]) / sample_period_s;
  const double limit = std::min(kMaxGridPerSample * static_cast<double>(m), static_cast<double>(INT_MAX - 1));
  if (!(span_steps + 1.0 <= limit)) {
    std::ostringstream msg;
    msg << "time span " << (t_s[m - 1] - t_s[0]) << " s at a sample period of " << sample_period_s
        << " s needs a grid of about " << span_steps + 1.0 << " points for " << m
        << " samples (more than " << kMaxGridPerSample << "x): bad timestamps or sample period?";
    bad(msg.str());
  }
  const std::size_t n = static_cast<std::size_t>(std::llround(span_steps)) + 1;
  if (n < 4) return nullptr;

  // Mean relative to the first sample: exact for a constant signal, so it maps to
  // an all-zero grid and reports no peak instead of a rounding-noise one.
  const double shift = x[0];
  double sum = 0.0;
  for (std::size_t i = 0; i < m; ++i) sum += x[i] - shift;
  const double mean_d = sum / static_cast<double>(m);

  Plan& p = plan_for(n);
  std::fill(p.in, p.in + n, 0.0);
  // Samples landing on the same grid point (timestamp jitter) are averaged; k is
  // non-decreasing because t_s is, so such samples are consecutive.
  std::size_t prev_k = SIZE_MAX;
  std::size_t same = 0;
  // t - t0 >= 0, so floor(x + 0.5) rounds as llround does, at a fraction of its cost.
  const double inv_dt = 1.0 / sample_period_s;
  for (std::size_t i = 0; i < m; ++i) {
    const auto k = static_cast<std::size_t>((t_s[i] - t_s[0]) * inv_dt + 0.5);
    const double v = (x[i] - shift) - mean_d;
    if (k == prev_k) {
      ++same;
      p.in[k] += (v - p.in[k]) / static_cast<double>(same);
    } else {
      p.in[k] = v;
      same = 1;
      prev_k = k;
    }
  }
  for (std::size_t k = 0; k < n; ++k) p.in[k] *= p.window[k];

  fftw_execute(p.plan);
  return &p;
}

std::optional<double> PeriodFinder::dominant_period_s(std::span<const double> t_s, std::span<const double> x,
                                                      double sample_period_s, double min_frequency_Hz) {
  if (std::isnan(min_frequency_Hz)) bad("min_frequency_Hz is NaN");
  Plan* planned = impl_->transform(t_s, x, sample_period_s);
  if (planned == nullptr) return std::nullopt;
  Plan& p = *planned;
  const std::size_t n = p.n;

  const std::size_t last = n / 2;
  const double df = 1.0 / (static_cast<double>(n) * sample_period_s);
  auto power = [&](std::size_t k) { return p.out[k][0] * p.out[k][0] + p.out[k][1] * p.out[k][1]; };
  std::size_t best = 0;
  double best_power = 0.0;
  for (std::size_t k = 1; k <= last; ++k) {
    if (static_cast<double>(k) * df < min_frequency_Hz) continue;
    const double pk = power(k);
    if (pk > best_power) {
      best_power = pk;
      best = k;
    }
  }
  if (best == 0) return std::nullopt;  // constant signal or no eligible bin

  double delta = 0.0;
  if (best < last) {
    const double pa = power(best - 1), pc = power(best + 1);
    if (pa > 0.0 && pc > 0.0) {
      // ln|X| = 0.5 ln|X|^2; the factor cancels in delta but is kept for clarity.
      const double a = 0.5 * std::log(pa), b = 0.5 * std::log(best_power), c = 0.5 * std::log(pc);
      const double denom = a - 2.0 * b + c;
      // Not concave only when k-1 is an ignored bin stronger than the peak; the
      // clamp keeps the refinement within the peak bin in that case.
      if (denom < 0.0) delta = std::clamp(0.5 * (a - c) / denom, -0.5, 0.5);
    }
  }
  const double f = (static_cast<double>(best) + delta) * df;
  return 1.0 / f;
}

Spectrum PeriodFinder::amplitude_spectrum(std::span<const double> t_s, std::span<const double> x,
                                          double sample_period_s) {
  Spectrum out;
  Plan* planned = impl_->transform(t_s, x, sample_period_s);
  if (planned == nullptr) return out;
  const Plan& p = *planned;
  // |X_k| x 2 / sum(w): a sine of amplitude A at a bin's frequency reads A.
  double wsum = 0.0;
  for (double w : p.window) wsum += w;
  const double df = 1.0 / (static_cast<double>(p.n) * sample_period_s);
  for (std::size_t k = 1; k <= p.n / 2; ++k) {
    out.frequency_Hz.push_back(static_cast<double>(k) * df);
    out.amplitude.push_back(2.0 * std::hypot(p.out[k][0], p.out[k][1]) / wsum);
  }
  return out;
}

}  // namespace milltwin::signal

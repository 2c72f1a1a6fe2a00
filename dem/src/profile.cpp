// The step profile (step_profile.hpp): wall time per stage and per thread, barrier waits,
// each thread's CPU time. Reads clocks only; changes no bit of the simulation.
#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>

#include "engine.hpp"

namespace milltwin::dem {

using namespace detail;

namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace

const char* step_stage_name(StepStage s) {
  switch (s) {
    case StepStage::ball_pass: return "ball pass (kicks, drift)";
    case StepStage::wait_ball_pass: return "wait 1: after the ball pass";
    case StepStage::books: return "books (serial)";
    case StepStage::bodies_half: return "bodies' half step, rebuild test (serial)";
    case StepStage::rebuild: return "neighbour rebuild (serial part)";
    case StepStage::rebuild_team: return "neighbour rebuild (shared part)";
    case StepStage::live_bins: return "live bins, team shares (serial)";
    case StepStage::wait_serial: return "wait 2: after the serial part";
    case StepStage::force_bb: return "force pass, ball pairs";
    case StepStage::force_bw: return "force pass, ball-wall pairs";
    case StepStage::wait_force: return "wait 3: after the force pass";
    case StepStage::sums: return "sums per ball";
    case StepStage::bodies_full: return "body torques, bodies' full step (serial)";
    case StepStage::wait_sums: return "wait 4: after the sums";
    case StepStage::contact_work: return "contacts' work (team)";
    case StepStage::wait_work: return "wait 5: after the contacts' work";
    case StepStage::count: break;
  }
  return "?";
}

std::string format_step_profile(const StepProfile& p, const std::string& label, int balls, int threads) {
  if (p.steps == 0) return {};
  std::string out;
  char line[512];
  const double per = 1e6 / static_cast<double>(p.steps);
  std::snprintf(line, sizeof line, "profile %s balls=%d threads=%d steps=%lld on_team=%lld rebuilds=%lld regions=%lld (us per step)\n",
                label.c_str(), balls, threads, static_cast<long long>(p.steps), static_cast<long long>(p.steps_on_team),
                static_cast<long long>(p.rebuilds), static_cast<long long>(p.regions));
  out += line;
  const int nt = p.steps_on_team > 0 ? static_cast<int>(p.threads.size()) : 1;
  for (int s = 0; s < kStepStages; ++s) {
    double any = 0;
    for (int t = 0; t < nt; ++t) any += p.threads[static_cast<std::size_t>(t)].stage_s[static_cast<std::size_t>(s)];
    if (any == 0) continue;
    std::snprintf(line, sizeof line, "profile   %-44s", step_stage_name(static_cast<StepStage>(s)));
    out += line;
    for (int t = 0; t < nt; ++t) {
      std::snprintf(line, sizeof line, "  t%d %8.3f", t, per * p.threads[static_cast<std::size_t>(t)].stage_s[static_cast<std::size_t>(s)]);
      out += line;
    }
    out += '\n';
  }
  for (int t = 0; t < nt; ++t) {
    const StepProfile::Thread& q = p.threads[static_cast<std::size_t>(t)];
    double work = 0, wait = 0;
    for (int s = 0; s < kStepStages; ++s) (is_wait(static_cast<StepStage>(s)) ? wait : work) += q.stage_s[static_cast<std::size_t>(s)];
    std::snprintf(line, sizeof line, "profile   t%d: work %.3f wait %.3f wall %.3f cpu %.3f us per step; waits %lld (yielded %lld, slept %lld)\n",
                  t, per * work, per * wait, per * q.wall_s, per * q.cpu_s, static_cast<long long>(q.waits),
                  static_cast<long long>(q.waits_yielded), static_cast<long long>(q.waits_slept));
    out += line;
  }
  return out;
}

void Simulation::Impl::lap_now(StepStage stage) {
  ProfThread& p = prof[static_cast<std::size_t>(thread_id())];
  const std::int64_t t1 = now_ns();
  p.acc.stage_s[static_cast<std::size_t>(stage)] += 1e-9 * static_cast<double>(t1 - p.last_ns);
  p.last_ns = t1;
}

void Simulation::Impl::prof_count_wait(int how) {
  StepProfile::Thread& a = prof[static_cast<std::size_t>(thread_id())].acc;
  ++a.waits;
  if (how == 1) ++a.waits_yielded;
  if (how == 2) ++a.waits_slept;
}

void Simulation::Impl::prof_region_begin() {
  if (!prof_on) return;
  ProfThread& p = prof[static_cast<std::size_t>(thread_id())];
  p.region_cpu0_s = thread_cpu_s();
  p.last_ns = p.region_wall0_ns = now_ns();
}

void Simulation::Impl::prof_region_end() {
  if (!prof_on) return;
  ProfThread& p = prof[static_cast<std::size_t>(thread_id())];
  p.acc.cpu_s += thread_cpu_s() - p.region_cpu0_s;
  p.acc.wall_s += 1e-9 * static_cast<double>(now_ns() - p.region_wall0_ns);
}

void Simulation::set_step_profile(bool on) {
  Impl& m = *impl_;
  m.prof_on = on;
  m.prof.assign(static_cast<std::size_t>(m.threads), Impl::ProfThread{});
  for (Impl::ProfThread& t : m.prof) t.last_ns = now_ns();
  m.prof_total = StepProfile{};
  m.prof_total.rebuilds = -m.rebuilds;  // the count since now (see step_profile)
}

int Simulation::thread_count() const { return impl_->threads; }

StepProfile Simulation::step_profile() const {
  const Impl& m = *impl_;
  StepProfile p = m.prof_total;
  p.rebuilds += m.rebuilds;
  for (const Impl::ProfThread& t : m.prof) p.threads.push_back(t.acc);
  return p;
}

}  // namespace milltwin::dem

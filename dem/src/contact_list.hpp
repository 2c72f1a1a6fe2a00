// Private: the engine's candidate pairs of a ball and a partner (ball or wall primitive),
// structure of arrays. What the force pass reads and writes every step is in compact
// arrays of its own; the books' inputs (written only for touching pairs) and the event
// records (touched once a step for touching pairs) are apart, so a non-touching
// candidate costs a few bytes. Data and declarations; contact_list.cpp defines them.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "milltwin/dem/contact_model.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem::detail {

enum : std::uint8_t {
  kTouch = 1,    // touching at this step's force pass
  kActive = 2,   // an event is open (touching at the last step)
  kSliding = 4,  // at the Coulomb limit at this step
  kClosed = 8,   // was active, separated at this step
};

// Written by the force pass of a touching pair, read by the books.
struct alignas(64) ContactOut {  // three cache lines, each contact's its own
  Vec3 n;                   // unit normal from a towards b
  Vec3 damp_t;              // tangential damping force on a (0 while sliding)
  Vec3 spring_t;            // the rest of the tangential force (all of it while sliding)
  Vec3 roll_a, roll_b;      // rolling-friction torques on a and b; wall pairs: roll_b is the contact point
  double damp_n_N = 0;      // normal damping force on a along n (its vector: n * damp_n_N)
  double f_hertz_N = 0;
  double u_n_J = 0, u_t_new_J = 0;
  double u_r_new_J = 0;       // the rolling spring's energy after this step (epsd; 0 for the other models)
  double w_p_new_J = 0;       // the plastic work since the contact began, after this step (thornton; else 0)
  double body_torque_Nm = 0;  // wall pairs: torque of the ball on the body about its axis
};
static_assert(sizeof(ContactOut) == 192, "three cache lines");

// Persistent per pair: spring energy at the last step and the running event. Its first
// cache line is what every model's books touch each step; the second holds the state of
// the sub-models (epsd, thornton, jkr), touched only when a pair of the table runs one
// (Impl::sub_models), so the common Hertz–Mindlin contact reads and writes one line.
struct alignas(64) ContactCold {
  double u_t_J = 0;
  double ev_start_s = 0;
  std::int64_t ev_steps = 0;
  double ev_force_sum_N = 0, ev_force_max_N = 0, ev_dissipated_J = 0;
  // exact screening: the event's dissipation since the current window (ev_win) began,
  // and its parts in earlier windows (a chain in Impl::parts; -1: none)
  double ev_win_J = 0;
  int ev_win = 0;
  int ev_parts = -1;
  // --- the sub-models' line
  // The rolling spring (RollingModel::epsd): its torque on ball a (b takes the opposite),
  // persistent while touching, and its energy at the last step.
  Vec3 roll_spring_Nm;
  double u_r_J = 0;
  // The normal spring's state, by the pair's model (a pair runs one: jkr needs hertz,
  // material.cpp): thornton, the largest overlap of this contact so far (m); jkr, the
  // attached branch's sqrt(a) at the last step, where the next step's Newton solve starts
  // (m^1/2; 0: a new contact, solved from a cold start); hertz, unused. 0 at a separation.
  double normal_spring_state = 0;
  // The elastic-plastic normal spring's (thornton) plastic work at the last step; the
  // event's plastic work.
  double w_p_J = 0;
  // JKR cohesion: the normal spring's energy at the last step (from d = 0 along the attached
  // branch), released into the cohesion book when the contact snaps off; 0 otherwise.
  double u_coh_J = 0;
  double ev_plastic_J = 0;
};
static_assert(sizeof(ContactCold) == 128 && offsetof(ContactCold, roll_spring_Nm) == 64,
              "two cache lines: the books' and the sub-models'");

// This step's work of each force component (J) of a touching contact: computed by the
// books (contact_work), packed for a team's serial sums, never stored per candidate.
struct ContactWork {
  double nd = 0, td = 0, sl = 0, roll = 0, pl = 0, total = 0, work = 0;
};

// A candidate's factors of the law that depend on its balls (contact_model.hpp),
// computed at the rebuild: the law takes no division for R* and m* per step.
using PairK = contact::PairFactors;

// A contact the merge of a rebuild found missing among the new candidates while its event
// was open (internal ball indices after the rebuild's sort; b: a ball or a primitive).
struct LostContact {
  int a = 0, b = 0;
  bool wall = false;
  ContactCold cold;
};

struct ContactList {
  std::vector<int> a, b, pc;          // ball (internal index); ball (a < b) or primitive; pair constants
  std::vector<PairK> pk;              // per candidate, set at the rebuild
  std::vector<double> rs2;            // ball pairs: (r_a + r_b)^2, the force pass's first test; walls: 0
  std::vector<std::uint8_t> flags;
  std::vector<Vec3> disp;             // tangential displacement (m), persistent
  std::vector<Vec3> fa, ta, tb;       // force on a, torques on a and b (b: ball pairs only)
  std::vector<ContactOut> out;
  std::vector<ContactCold> cold;
  // Live candidates. A candidate whose gap at the rebuild exceeds how far the pair can have
  // closed since (twice the largest ball displacement; ball–wall: that plus the walls'
  // displacement bound) is apart and was apart at the last step: the force pass would
  // only find so. Candidates are binned by that gap at the rebuild, the bins' bits are
  // set as the bound grows, and the force pass visits the set bits only (in index order).
  static constexpr int kGapBins = 8;  // bins of positive gaps; bin 0: touching or active at the rebuild
  std::vector<double> gap0;           // at the rebuild (ball pairs: or at the re-base): gap (m); <= 0 for touching or active pairs
  std::vector<int> bin_items;         // candidates by bin
  std::array<int, kGapBins + 2> bin_start{};
  double bin_width = 0;
  int live_bins = 0;                  // bins [0, live_bins) are live
  std::vector<std::uint64_t> live;    // bit k: candidate k is visited by the force pass

  std::size_t size() const { return a.size(); }
  // The per-step slots (fa, ta, tb, out) are read only for pairs touching at this
  // step, which the force pass has just written: a rebuild only sizes them (size_slots)
  // instead of zeroing ~250 bytes per candidate.
  // Sizes every array to m for merge_part, keeping what they hold (the rebuild's target
  // lists are reused: no per-rebuild zeroing of what merge_part overwrites anyway).
  void resize_for_merge(std::size_t m);
  // After the merge (flags known): bin the candidates by gap0; none live yet.
  void bin_by_gap(double skin);
  // Makes live every bin whose smallest gap may be within `closing` (m); `margin` covers
  // the rounding of the gaps and displacements.
  void grow_live(double closing, double margin);
  void size_slots();
  void swap(ContactList& o);
};

// The candidates one thread of a rebuild found for its range of balls, sorted by (a, b).
struct Candidates {
  std::vector<int> a, b, pc;
  std::vector<PairK> pk;
  std::vector<double> rs2, gap0;
  std::size_t size() const { return a.size(); }
  void clear();
  void push(int ia, int ib, int ipc, const PairK& k, double r2, double gap);
};

// The merge of a rebuild, one range of balls at a time: the candidates of `part` go to
// `dest` from index `at` on, taking over the persistent state of the old contacts with
// the same key (old's [k0, k1) holds every old contact whose ball a is in the part's
// range). An old contact still touching is always among the candidates (its gap is below
// the skin); should one with an open event be missing, it is appended to `lost` for the
// books. Parts merged into consecutive ranges in ball order give the serial merge's list.
void merge_part(const ContactList& old, std::size_t k0, std::size_t k1, const Candidates& part, ContactList& dest,
                std::size_t at, bool wall, std::vector<LostContact>& lost);

}  // namespace milltwin::dem::detail

// milltwin::dem — what the twin exists to measure: energy by mechanism, drive work,
// time series at the drive's resolution and contact events (docs/science.md §3 and §5).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace milltwin::dem {

// Energy dissipated by each mechanism of the contact model (J), cumulative since the
// start. Each is the work the corresponding force component does against the relative
// motion at the contact, evaluated with the full-step velocities of velocity Verlet, so
// that the sum of all works equals the change of kinetic energy to rounding.
struct Dissipation {
  double normal_damping_J = 0;
  double tangential_damping_J = 0;
  // Coulomb sliding: while a contact slides, the work of its whole tangential force less
  // the change of its spring's energy. While it sticks, the spring's work not stored in it:
  // the energy the incremental Mindlin spring sheds (or gains) when its stiffness changes
  // with the overlap (small, either sign).
  double sliding_J = 0;
  // Rolling resistance: the work of the rolling torques against the relative rotation;
  // epsd: less the change of its springs' energy (like sliding_J, it takes the small
  // energy a spring sheds or gains when its stiffness changes with the overlap), and the
  // springs' energy left at a separation.
  double rolling_J = 0;
  // Plastic deformation (NormalModel::thornton): the plastic work of the elastic-plastic
  // normal springs, a function of each contact's largest overlap (contact_model.hpp).
  double plastic_J = 0;
  // Adhesion (Cohesion::jkr): what the JKR springs hold when they snap off (their energy
  // counts from zero overlap; the hysteresis of an approach and separation).
  double cohesion_J = 0;
  // Diagnostic, already inside sliding_J: its part booked while sticking.
  double sticking_spring_residual_J = 0;
  double total_J() const { return normal_damping_J + tangential_damping_J + sliding_J + rolling_J + plastic_J + cohesion_J; }
};

// The state's energy (J), at the current step.
struct EnergyState {
  double kinetic_translational_J = 0;
  double kinetic_rotational_J = 0;
  double potential_J = 0;          // -m g . x, relative to the origin
  double elastic_normal_J = 0;     // Hertz springs: 8/15 Y* sqrt(R*) d_n^2.5
  double elastic_tangential_J = 0; // tangential springs: S_t |d_t|^2 / 2
  double elastic_rolling_J = 0;    // rolling springs (RollingModel::epsd): |M_r|^2 / (2 k_r); 0 otherwise
  double mechanical_J() const {
    return kinetic_translational_J + kinetic_rotational_J + potential_J + elastic_normal_J + elastic_tangential_J +
           elastic_rolling_J;
  }
};

// Per driven body (rotating or responsive), cumulative.
struct BodyAccount {
  double work_on_balls_J = 0;   // work done on the balls by the body's walls
  // Work the motor does, integral of T w dt at the motor: responsive: the torque law's
  // (bearing drag booked apart); rotating and prescribed: the work that keeps the
  // prescribed motion, which is all done on the balls (= work_on_balls_J).
  double motor_work_J = 0;
  double drag_dissipated_J = 0;    // responsive: bearing drag, integral of drag w^2 dt
  // Responsive with lateral play: dissipated by the lateral damper (and the stop's damping).
  double damper_dissipated_J = 0;
  double kinetic_J = 0;            // current: responsive: 1/2 I w^2 + 1/2 m |du/dt|^2 (lateral)
  double lateral_elastic_J = 0;    // current: energy stored in the lateral spring / stop
  double speed_rad_s = 0;       // current
  double motor_torque_Nm = 0;   // current: responsive: T(w) - drag w; rotating: torque that keeps the speed
  double ball_torque_Nm = 0;    // current torque of the balls on the body about its axis
};

// One record of the time series: averages over [t_end_s - interval, t_end_s).
struct SeriesSample {
  double t_end_s = 0;
  double dissipated_power_W = 0;
  std::vector<double> drive_power_W;  // per body (index = body id); 0 for fixed bodies
  std::vector<double> motor_power_W;  // per body: the motor's T w (BodyAccount::motor_work_J per second)
  std::vector<double> speed_rad_s;    // per body, mean over the interval
  std::vector<double> torque_Nm;      // per body, mean motor torque over the interval
};

enum class PartnerKind : std::uint8_t { ball, body };

// A contact's life from first overlap to separation.
struct ContactEvent {
  int ball = -1;                 // ball id (creation order)
  PartnerKind partner_kind = PartnerKind::ball;
  int partner = -1;              // ball id or body id
  double start_s = 0;
  double duration_s = 0;
  double mean_normal_force_N = 0;  // time average of the Hertz force over the contact
  double max_normal_force_N = 0;
  double dissipated_J = 0;         // all mechanisms
  double plastic_J = 0;            // of which plastic work (NormalModel::thornton; 0 otherwise)
};

// What the closed events above a force threshold dissipated in one window (J): at 0.5x,
// 1x and 2x the screening threshold (Simulation::screening).
struct ScreeningWindow {
  double half_threshold_J = 0, threshold_J = 0, double_threshold_J = 0;
};

// Streaming statistics of closed events: histograms by mean force (log bins), by
// duration (log bins) and by the event's own dissipated energy (log bins: the spectrum the
// scale-up's `spectrum` dose model reads), with the dissipated energy per bin, and screened
// dissipation.
struct EventStatisticsSettings {
  double force_min_N = 1e-3, force_max_N = 1e5;
  double duration_min_s = 1e-7, duration_max_s = 10.0;
  double energy_min_J = 1e-12, energy_max_J = 10.0;
  int bins_per_decade = 10;
  double screening_force_N = 1000.0;  // events with a larger mean force are screened out
};

class EventStatistics {
 public:
  explicit EventStatistics(const EventStatisticsSettings& s = {});
  void add(const ContactEvent& e);

  const EventStatisticsSettings& settings() const { return s_; }
  std::int64_t event_count() const { return count_; }
  double dissipated_J() const { return dissipated_J_; }            // of closed events
  double screened_out_J() const { return screened_out_J_; }        // of events above the threshold
  double screened_dissipated_J() const { return dissipated_J_ - screened_out_J_; }
  // Bin b covers [edge(b), edge(b+1)); values below the range fall in bin 0, above in the last.
  int force_bins() const { return static_cast<int>(force_count_.size()); }
  int duration_bins() const { return static_cast<int>(duration_count_.size()); }
  int energy_bins() const { return static_cast<int>(energy_count_.size()); }
  double force_edge_N(int b) const;
  double duration_edge_s(int b) const;
  double energy_edge_J(int b) const;
  // By the event's dissipated energy: counts, the energy of all events in the bin, and of
  // those the screening keeps (mean force at most screening_force_N).
  const std::vector<std::int64_t>& energy_counts() const { return energy_count_; }
  const std::vector<double>& energy_dissipated_J() const { return energy_all_; }
  const std::vector<double>& energy_kept_J() const { return energy_kept_; }
  const std::vector<std::int64_t>& force_counts() const { return force_count_; }
  const std::vector<std::int64_t>& duration_counts() const { return duration_count_; }
  const std::vector<double>& force_energy_J() const { return force_energy_; }
  const std::vector<double>& duration_energy_J() const { return duration_energy_; }
  // The plastic work of the events (NormalModel::thornton; 0 otherwise), in all and per
  // force bin, and of the events above the screening threshold.
  double plastic_J() const { return plastic_J_; }
  double screened_out_plastic_J() const { return screened_out_plastic_J_; }
  const std::vector<double>& force_plastic_J() const { return force_plastic_; }
  // Fraction of the dissipated energy in events with mean force below edge(b+1): monotone, last = 1.
  std::vector<double> cumulative_energy_fraction_by_force() const;
  std::vector<double> cumulative_energy_fraction_by_duration() const;

 private:
  EventStatisticsSettings s_;
  std::int64_t count_ = 0;
  double dissipated_J_ = 0, screened_out_J_ = 0;
  double plastic_J_ = 0, screened_out_plastic_J_ = 0;
  std::vector<std::int64_t> force_count_, duration_count_, energy_count_;
  std::vector<double> force_energy_, duration_energy_, force_plastic_, energy_all_, energy_kept_;
};

}  // namespace milltwin::dem

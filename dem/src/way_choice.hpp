// Private: the adaptive team's choice between the team and one thread, chunk by chunk
// (SimulationSettings::adaptive_team), from what each way's last chunk cost per unit of
// work. Both ways give the same bits: the choice decides only how fast a run goes.
#pragma once

namespace milltwin::dem::detail {

struct WayChoice {
  // A chunk is ~10 ms of wall on the shipped mills: 64 chunks at a ratio of 2 are ~1.3 s,
  // the time a change of the host's state goes unnoticed (16 cost ~4 % on the attritor
  // when the team is the slower way, measured).
  static constexpr double kProbeChunks = 64.0;
  double team_s_per_work = 0, one_s_per_work = 0;  // each way's last chunk (0: not measured yet)
  int chunks_since_probe = 0;                      // chunks since the slower way was last tried
  bool favoured_team = true;                       // the way the choice runs on
  bool confirming = false;                         // the favoured way's last chunk disagreed once

  // Each way once (the team first), then the faster. The slower is tried again (the
  // machine's load changes) after kProbeChunks chunks times how much slower it was (at
  // most 1024), so re-trying costs less than 1/kProbeChunks of the time at any ratio. The favoured way is left only
  // when it measures the slower twice running: after a chunk that says otherwise (the
  // favoured way met a hiccup of the host, or the probe of the other way ran fast) the
  // favoured way runs one more chunk, and the choice follows what that chunk and the
  // other way's last one say.
  bool next_on_team() {
    if (team_s_per_work == 0.0) return true;
    if (one_s_per_work == 0.0) return false;
    const bool faster_team = team_s_per_work <= one_s_per_work;
    if (faster_team == favoured_team) {
      confirming = false;
    } else if (!confirming) {
      confirming = true;
      return favoured_team;  // measure the favoured way once more before leaving it
    } else {
      favoured_team = faster_team;  // confirmed
      confirming = false;
      chunks_since_probe = 0;
    }
    const double ratio = favoured_team ? one_s_per_work / team_s_per_work : team_s_per_work / one_s_per_work;
    const double probe_every = kProbeChunks * ratio < 1024.0 ? kProbeChunks * ratio : 1024.0;
    if (++chunks_since_probe >= probe_every) {
      chunks_since_probe = 0;
      return !favoured_team;
    }
    return favoured_team;
  }
  void measured(bool team, double s_per_work) { (team ? team_s_per_work : one_s_per_work) = s_per_work; }
};

}  // namespace milltwin::dem::detail

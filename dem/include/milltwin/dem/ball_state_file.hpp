#pragma once
// Restart files of ball states (a mill's settled fill, the hopper's settled beads): text,
// every double a C99 hex float so that a reload is bit-exact, written aside and renamed so
// that a file is only ever seen whole. One reader and one writer for every kind of file;
// a kind names its first line, the values its header carries and what its rows are called.
//
//   KIND                       e.g. "milltwin-settled 1"
//   fingerprint HEX16          of the settings that produced the state
//   NAME HEXFLOAT              one line per value the kind carries, in the kind's order
//   COUNT_NAME N               e.g. "balls 514"
//   x y z vx vy vz wx wy wz r  N rows, SI units (m, m/s, rad/s, m)
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "milltwin/dem/result.hpp"
#include "milltwin/dem/vec3.hpp"

namespace milltwin::dem {

struct BallState {
  Vec3 x_m, v_m_per_s, w_rad_s;
  double radius_m = 0;
};

struct BallStateFileKind {
  std::string first_line;               // "milltwin-settled 1"
  std::vector<std::string> value_names;  // header values after the fingerprint, in order
  std::string count_name;               // "balls", "beads"
  std::string description;              // for errors: "milltwin settled-state file"
};

struct BallStateFile {
  std::uint64_t fingerprint = 0;
  std::vector<double> values;  // one per kind.value_names, same order
  std::vector<BallState> balls;
};

Status write_ball_state_file(const std::string& path, const BallStateFileKind& kind, const BallStateFile& file);
// Errors: "PATH: cannot open", "PATH: not a DESCRIPTION (or truncated)".
Result<BallStateFile> read_ball_state_file(const std::string& path, const BallStateFileKind& kind);

}  // namespace milltwin::dem

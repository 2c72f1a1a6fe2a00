#include "milltwin/dem/sink.hpp"

#include <cmath>

namespace milltwin::dem {

Status validate_sink(const SinkSettings& s) {
  if (!std::isfinite(norm(s.point_m))) return Error{"sink.point_m must be finite"};
  const double n = norm(s.normal);
  if (!(n > 0.0) || !std::isfinite(n)) return Error{"sink.normal must be a non-zero vector"};
  return Ok{};
}

}  // namespace milltwin::dem

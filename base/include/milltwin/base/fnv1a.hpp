// FNV-1a, 64 bit: the one hash behind milltwin's state hashes (the engine's golden hash),
// settled-state and result-cache fingerprints. A change here changes every stored
// fingerprint and the golden hash: keep it as it is.
#pragma once

#include <cstdint>
#include <cstring>
#include <string_view>

namespace milltwin {

struct Fnv1a {
  static constexpr std::uint64_t kOffsetBasis = 1469598103934665603ull;
  static constexpr std::uint64_t kPrime = 1099511628211ull;
  std::uint64_t value = kOffsetBasis;

  void byte(unsigned char c) { value = (value ^ c) * kPrime; }
  void text(std::string_view s) {
    for (unsigned char c : s) byte(c);
  }
  // A double's 8 bytes of bits, least significant first.
  void bits(double v) {
    std::uint64_t u;
    std::memcpy(&u, &v, sizeof u);
    for (int i = 0; i < 8; ++i) byte(static_cast<unsigned char>((u >> (8 * i)) & 0xffu));
  }
};

}  // namespace milltwin

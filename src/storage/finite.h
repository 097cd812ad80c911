// Finiteness checks of stored real values (NaN or Inf in observations, actions, rewards or
// states is damage, never data). Branch-free first pass, so it vectorizes: it runs on every
// value a dataset writer adds.
#pragma once

#include <cstdint>
#include <cstring>
#include <span>

namespace apb::storage {

inline bool AllFinite(std::span<const float> v) {
  uint32_t bad = 0;
  for (const float x : v) {
    uint32_t bits;
    std::memcpy(&bits, &x, 4);
    bad |= (bits & 0x7F800000u) == 0x7F800000u;  // exponent all ones: Inf or NaN
  }
  return bad == 0;
}

// Index of the first non-finite value, or -1.
inline int64_t FirstNonFinite(std::span<const float> v) {
  if (AllFinite(v)) return -1;
  for (size_t i = 0; i < v.size(); ++i)
    if (!AllFinite(v.subspan(i, 1))) return static_cast<int64_t>(i);
  return -1;
}

}  // namespace apb::storage

// CRC-32C: the standard check value, agreement with a bitwise reference at every length and
// alignment, and that extending a CRC equals the CRC of the concatenation (what appending
// datasets rely on).
#include "storage/crc32c.h"

#include <cstring>
#include <vector>

#include <gtest/gtest.h>

#include "common/rng.h"

namespace apb::storage {
namespace {

// The definition, one bit at a time (reflected polynomial 0x82F63B78, inverted in and out).
uint32_t Reference(const uint8_t* p, size_t n) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
  }
  return ~c;
}

TEST(Crc32cTest, StandardCheckValue) {
  EXPECT_EQ(Crc32c(0, "123456789", 9), 0xE3069283u);  // the catalogue's check value
  EXPECT_EQ(Crc32c(0, nullptr, 0), 0u);
}

TEST(Crc32cTest, MatchesTheBitwiseDefinitionAtEveryLengthAndAlignment) {
  Rng rng(5);
  std::vector<uint8_t> bytes(300);
  for (uint8_t& b : bytes) b = static_cast<uint8_t>(rng.Below(256));
  for (size_t offset = 0; offset < 8; ++offset)
    for (size_t n = 0; n + offset <= bytes.size(); n += 7)
      ASSERT_EQ(Crc32c(0, bytes.data() + offset, n), Reference(bytes.data() + offset, n))
          << offset << " " << n;
}

TEST(Crc32cTest, ExtendingEqualsTheCrcOfTheConcatenation) {
  std::vector<uint8_t> bytes(1000);
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<uint8_t>(i * 31 + 7);
  for (size_t split : {0, 1, 13, 500, 999, 1000}) {
    const uint32_t head = Crc32c(0, bytes.data(), split);
    EXPECT_EQ(Crc32c(head, bytes.data() + split, bytes.size() - split),
              Crc32c(0, bytes.data(), bytes.size()));
  }
}

}  // namespace
}  // namespace apb::storage

// CRC-32C (Castagnoli; the iSCSI/ext4 checksum) of the values apb stores: every dataset it
// writes carries the CRC of its raw little-endian bytes in row-major order as the attribute
// `crc32c`, and every reader recomputes it (docs/datasets.md, "Integrity"). Chosen over HDF5's
// Fletcher-32 filter for speed (SSE4.2 crc32 instruction, several GB/s against ~150 MiB/s) and
// because it runs on our side of H5Dread: a damaged chunk index that makes HDF5 return fill
// values, or a redirected chunk, changes the CRC although no filter ever sees the bytes.
#pragma once

#include <cstddef>
#include <cstdint>

namespace apb::storage {

// Extends `crc` (0 for an empty input) by `n` bytes: Crc32c(Crc32c(0, a), b) = Crc32c(0, ab).
uint32_t Crc32c(uint32_t crc, const void* data, size_t n);

}  // namespace apb::storage

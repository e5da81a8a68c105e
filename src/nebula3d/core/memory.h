// Memory that a step may take, checked before it allocates (CONTRACT §6: a
// run that cannot fit is refused with one line, not killed by the kernel).
#pragma once
#include <cstdint>
#include <string>

namespace neb {

// MemAvailable of /proc/meminfo, in bytes (all of it where there is none).
// NEB_TEST_AVAILABLE_MIB stands in for a small machine in tests and fuzzing.
std::uint64_t available_memory_bytes();

// InputError "not enough memory: WHAT needs about N MiB but only M MiB are
// available[ (ADVICE)]" unless `bytes` fits.
void require_memory(std::uint64_t bytes, const std::string& what, const std::string& advice = "");

// The bytes of `count` elements of `size` bytes, or InputError naming
// `what` when the product overflows or exceeds available memory. Readers call
// it with the sizes of a file's header before they allocate (issue #25).
std::uint64_t checked_bytes(std::uint64_t count, std::uint64_t size, const std::string& what);

}  // namespace neb

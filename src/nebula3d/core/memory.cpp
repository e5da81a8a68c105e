#include "nebula3d/core/memory.h"

#include <cstdlib>
#include <fstream>
#include <limits>

#include <fmt/core.h>

#include "nebula3d/core/error.h"

namespace neb {

std::uint64_t available_memory_bytes() {
  if (const char* t = std::getenv("NEB_TEST_AVAILABLE_MIB")) return std::uint64_t(std::atof(t) * 1048576.0);
  std::ifstream in("/proc/meminfo");
  std::string key, unit;
  std::uint64_t kb = 0;
  while (in >> key >> kb >> unit)
    if (key == "MemAvailable:") return kb * 1024;
  return ~0ull;
}

void require_memory(std::uint64_t bytes, const std::string& what, const std::string& advice) {
  const std::uint64_t have = available_memory_bytes();
  if (bytes < have) return;
  fail(fmt::format("not enough memory: {} needs about {:.0f} MiB but only {:.0f} MiB are available{}", what,
                   bytes / 1048576.0, have / 1048576.0, advice.empty() ? "" : " (" + advice + ")"));
}

std::uint64_t checked_bytes(std::uint64_t count, std::uint64_t size, const std::string& what) {
  require(size == 0 || count <= std::numeric_limits<std::uint64_t>::max() / size,
          what + " is impossibly large (" + std::to_string(count) + " elements)");
  require_memory(count * size, what);
  return count * size;
}

}  // namespace neb

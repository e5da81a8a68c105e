// An allocator for the large volume arrays: blocks of 4 MiB or more are
// aligned to 2 MiB and advised for transparent huge pages
// (madvise(MADV_HUGEPAGE), Linux's "madvise" THP mode, Debian's default).
// A 512³ field is 512 MiB: with 4 KiB pages its first touch takes 131 072
// page faults, which on a virtual machine cost more than the arithmetic of
// the hold level itself (perf: 40 % of a 512³ run in page faults and
// clearing); with 2 MiB pages, 256. Elsewhere it is std::allocator.
#pragma once
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace neb {

template <class T>
struct HugePageAllocator {
  using value_type = T;
  HugePageAllocator() = default;
  template <class U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}

  static constexpr std::size_t huge = std::size_t(2) << 20, threshold = std::size_t(4) << 20;

  T* allocate(std::size_t n) {
    const std::size_t bytes = n * sizeof(T);
    if (bytes < threshold) return static_cast<T*>(::operator new(bytes));
    const std::size_t rounded = (bytes + huge - 1) / huge * huge;
    void* p = std::aligned_alloc(huge, rounded);
    if (!p) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    madvise(p, rounded, MADV_HUGEPAGE);
#endif
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) < threshold)
      ::operator delete(p);
    else
      std::free(p);
  }
  template <class U>
  bool operator==(const HugePageAllocator<U>&) const noexcept { return true; }
};

}  // namespace neb

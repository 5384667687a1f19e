#include "core/heap.hpp"

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>

#if defined(__SANITIZE_ADDRESS__)
#define CALBENCH_FOREIGN_ALLOCATOR 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(memory_sanitizer) || __has_feature(thread_sanitizer)
#define CALBENCH_FOREIGN_ALLOCATOR 1
#endif
#endif

namespace calbench::core {

void use_huge_pages_for_the_heap() {
#ifndef CALBENCH_FOREIGN_ALLOCATOR
  constexpr std::size_t kPad = std::size_t{64} << 20, kHuge = std::size_t{2} << 20;
  // Grow by 64 MiB, give nothing back below that, and keep blocks under
  // 32 MiB in the heap (larger ones, a recording's rows, have their own huge
  // pages: core/huge_pages.hpp).
  if (!::mallopt(M_TOP_PAD, static_cast<int>(kPad)) || !::mallopt(M_TRIM_THRESHOLD, static_cast<int>(2 * kPad)) ||
      !::mallopt(M_MMAP_THRESHOLD, static_cast<int>(kPad / 2)))
    return;
  // A block larger than what the heap has left makes it grow now; freed, the
  // heap's free top starts at the block, where the next allocations come from.
  void* block = std::malloc(kHuge);
  if (!block) return;
  const auto start = reinterpret_cast<std::uintptr_t>(block);
  std::free(block);
  const auto end = reinterpret_cast<std::uintptr_t>(::sbrk(0));
  if (end <= start || end - start > 2 * kPad) return;  // not the brk heap
  const std::uintptr_t aligned = (start + kHuge - 1) & ~(kHuge - 1);
  if (aligned >= end) return;
  // The heap's first bytes up to the 2 MiB boundary cannot be a huge page:
  // a block that is never freed (nor touched past its header, so it costs no
  // memory) fills them, and the next allocations start at the boundary.
  constexpr std::size_t kHeader = 2 * sizeof(std::size_t);
  if (aligned - start > 2 * kHeader) {
    [[maybe_unused]] static void* filler = std::malloc(aligned - start - 2 * kHeader);
  }
  ::madvise(reinterpret_cast<void*>(aligned), end - aligned, MADV_HUGEPAGE);
#endif
}

void use_the_heap_of_a_server() {
#ifndef CALBENCH_FOREIGN_ALLOCATOR
  ::mallopt(M_ARENA_MAX, 2);
  ::malloc_trim(0);
#endif
}

void give_back_free_memory() {
#ifndef CALBENCH_FOREIGN_ALLOCATOR
  ::malloc_trim(0);
#endif
}

}  // namespace calbench::core

#pragma once
// An allocator for the few very large arrays (a recording's rows: 50 MB for a
// 34 MB file) that asks the kernel for transparent huge pages. Filling 50 MB
// of fresh 4 KiB pages costs 12 000 page faults — on a virtual machine, as much
// time as parsing the file; with 2 MiB pages it costs 25. Small arrays come
// from the ordinary heap.
#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>

namespace calbench::core {

template <typename T>
struct HugePageAllocator {
  using value_type = T;
  static constexpr std::size_t kHugePage = std::size_t{2} << 20;

  HugePageAllocator() = default;
  template <typename U>
  HugePageAllocator(const HugePageAllocator<U>&) noexcept {}

  T* allocate(std::size_t n) {
    if (n > SIZE_MAX / sizeof(T)) throw std::bad_array_new_length();
    if (n * sizeof(T) < kHugePage) return std::allocator<T>{}.allocate(n);
    const std::size_t bytes = rounded(n);
    // Anonymous mappings are page-aligned; ask for one huge page more and trim
    // to a 2 MiB boundary so that the kernel can back it with huge pages.
    void* raw = ::mmap(nullptr, bytes + kHugePage, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (raw == MAP_FAILED) throw std::bad_alloc();
    auto* base = static_cast<char*>(raw);
    const auto addr = reinterpret_cast<std::uintptr_t>(base);
    char* aligned = base + ((kHugePage - addr % kHugePage) % kHugePage);
    if (aligned > base) ::munmap(base, static_cast<std::size_t>(aligned - base));
    const std::size_t tail = static_cast<std::size_t>(base + bytes + kHugePage - (aligned + bytes));
    if (tail > 0) ::munmap(aligned + bytes, tail);
    ::madvise(aligned, bytes, MADV_HUGEPAGE);  // advice only: without THP, ordinary pages
    return reinterpret_cast<T*>(aligned);
  }
  void deallocate(T* p, std::size_t n) noexcept {
    if (n * sizeof(T) < kHugePage) return std::allocator<T>{}.deallocate(p, n);
    ::munmap(p, rounded(n));
  }

  friend bool operator==(const HugePageAllocator&, const HugePageAllocator&) { return true; }

 private:
  static std::size_t rounded(std::size_t n) { return (n * sizeof(T) + kHugePage - 1) / kHugePage * kHugePage; }
};

}  // namespace calbench::core

#pragma once
// The process's heap in transparent huge pages, where the kernel allows them
// (/sys/kernel/mm/transparent_hugepage/enabled: madvise or always).
//
// On a virtual machine a page fault costs 6-9 µs, and a command that loads a
// recording touches its memory once: `calbench compare` of imu_tk's recording
// took 940 of its 1 750 faults in copying the samples into segments, more time
// than the fits (docs/notes/start-up.md). The allocator is told to grow its
// heap 64 MiB at a time and the kernel to back that with 2 MiB pages, so the
// same memory costs a few dozen faults. Memory is taken from the kernel in
// 2 MiB pieces as it is touched, not 64 MiB at once.
//
// Called once, first thing in main(). It does nothing under a sanitizer (its
// allocator is not glibc's) or when the heap is not where glibc's brk heap
// would be; it is advice, so a kernel without THP keeps 4 KiB pages.
namespace calbench::core {

void use_huge_pages_for_the_heap();

// For a process that runs for days (`calbench serve`): two arenas however many
// threads (each run has its own thread, and every arena kept what its run
// freed: 17 `paper` runs left the station at 270 MB). With
// give_back_free_memory() after each run, a run keeps the fast heap of
// use_huge_pages_for_the_heap() and the station gives it back when it ends.
void use_the_heap_of_a_server();
// Returns the free memory of every arena to the kernel (after a run).
void give_back_free_memory();

}  // namespace calbench::core

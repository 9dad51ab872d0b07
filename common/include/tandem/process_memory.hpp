#pragma once
// How a tandem process keeps the memory it frees. glibc's defaults give the top of the heap back
// to the kernel as soon as 128 KiB of it is free and map larger blocks on their own, so a process
// that builds and drops the same large buffers again and again (a replay pass, a simulated run,
// a camera frame) page-faults the same memory in anew each time. On a VM a fault costs ~8 us.
namespace tandem {

// Blocks up to kHeapBlockMax come from the heap, and up to kKeptFree of freed heap is kept for
// reuse rather than returned. Called once by every tandem executable (cli::parse) and by the
// benchmarks, before any work; idempotent.
void keep_freed_memory();

constexpr long kHeapBlockMax = 4L << 20;  // bytes: above a 1280x720 colour frame (2.8 MB)
constexpr long kKeptFree = 64L << 20;     // bytes

}  // namespace tandem

#pragma once
// How a tandem process keeps the memory it frees. glibc's defaults map a block over 128 KiB on its
// own and give the top of the heap back once more than twice the largest freed such block is free
// (both thresholds follow the largest block freed so far), so a process that builds and drops the
// same large buffers again and again (a replay pass, a simulated run, a camera frame) can
// page-fault the same memory in anew each time. On a VM a fault costs ~8 us.
namespace tandem {

// Blocks up to kHeapBlockMax come from the heap, and a heap keeps up to kKeptFree of freed memory
// at its top for reuse rather than returning it (the main heap; a thread's arena is at most 64 MiB
// and so keeps up to its own peak). Called once by every tandem executable (cli::parse) and by the
// benchmarks, before any work; idempotent. It overrides glibc.malloc tunables given in the
// environment.
void keep_freed_memory();

constexpr long kHeapBlockMax = 4L << 20;  // bytes: above a 1280x720 colour frame (2.8 MB)
constexpr long kKeptFree = 64L << 20;     // bytes

}  // namespace tandem

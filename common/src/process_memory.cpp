#include <tandem/process_memory.hpp>

#include <malloc.h>

namespace tandem {

// Measured on logs/dynamic_live.lcm replayed again and again in one process (the benchmark, or a
// regression run): with glibc's defaults the heap was trimmed after every pass from about the
// 60th on, 330 page faults a pass, and a pass took 9.1 ms instead of 4.0 ms; the vision service
// on the live bus (640x480, 20 s) faulted 33 893 pages instead of 1 783.
void keep_freed_memory() {
  // a fixed M_MMAP_THRESHOLD also stops glibc moving it (and the trim threshold with it)
  mallopt(M_MMAP_THRESHOLD, static_cast<int>(kHeapBlockMax));
  mallopt(M_TRIM_THRESHOLD, static_cast<int>(kKeptFree));
}

}  // namespace tandem

#include "lasersnap/core/memory.h"

#include <cstdlib>  // defines __GLIBC__ on glibc

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace lasersnap {

void RetainFreedMemory() {
#if defined(__GLIBC__)
  // Blocks up to 32 MiB (the ceiling of glibc's own adaptive threshold; a 1600x1200 float
  // image is 7.3 MiB) come from the heap, not from mmap; the heap's top is trimmed only once
  // 512 MiB of it are free.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
#endif
}

}  // namespace lasersnap

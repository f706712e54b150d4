#pragma once

namespace lasersnap {

// Process-wide allocator setting for the applications (the command line tool, the studio and
// the benchmarks): memory a reconstruction frees is kept for the next one instead of being
// handed back to the system. glibc returns large blocks (over 128 KiB at first: every image
// buffer) to the system on free and the next reconstruction touches them fresh, one page
// fault per 4 KiB; on a virtual machine a fault costs microseconds. Measured on the bundled
// sample (640x480, this 2-core VM): the whole reconstruction repeated in one process took
// 22 ms with ~1850 page faults each time; with this setting 10.4 ms and none (the line
// extraction alone 10 -> 2.0 ms). One `lasersnap reconstruct` run: 35 -> 25 ms, as buffers
// freed early in the run serve later stages. The first reconstruction of a process still
// touches its memory fresh. Does nothing on other C libraries.
void RetainFreedMemory();

}  // namespace lasersnap

#pragma once
/// \file How much memory a reader may still take, and refusing inputs that would not fit before
/// anything is allocated for them.
#include <string>

namespace sd {

/// Bytes a new allocation can take without swapping or failing: MemAvailable of /proc/meminfo
/// (else the physical memory), and no more than the address-space limit (RLIMIT_AS) leaves above
/// the process's current size.
double available_memory_bytes();

/// Throws InvalidInput "<what>: needs about <need>, more than the <available> of memory available"
/// when `need_bytes` exceeds available_memory_bytes().
void check_memory(double need_bytes, const std::string& what);

}  // namespace sd

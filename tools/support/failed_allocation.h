#pragma once
// The size of the allocation that failed last (0 when none failed or it is not known), so that
// "out of memory" can say how much was asked for. The tools replace the global operator new to
// record it (failed_allocation.cpp; not under the sanitizers, which bring their own).
#include <cstddef>

namespace sd::tools {

std::size_t failed_allocation_bytes();

}  // namespace sd::tools

#pragma once
// Ceres in a Catch2 test: Ceres brings glog, whose CHECK macros would replace Catch's; they are
// dropped here, before the test includes Catch. Include this first.
#include <ceres/gradient_checker.h>

#include "costs.h"
#undef CHECK
#undef CHECK_EQ
#undef CHECK_NE
#undef CHECK_LT
#undef CHECK_LE
#undef CHECK_GT
#undef CHECK_GE
#undef CHECK_NOTNULL

#pragma once
// What the gradient tests of training share: double-precision rows and the central-difference step and
// tolerance they are held to.
#include "train/rows.h"

namespace flow4d::test {

// Central differences with h = 1e-6: truncation error ~h^2 f''' (1e-12 here) and rounding ~1e-16 |L| / h
// (1e-9 for |L| ~ 10). A gradient passes when max |analytic - numeric| / max(1, max |numeric|) <= 1e-6,
// three orders above that noise and far below any real mistake (a missing term is O(1)).
inline constexpr double kStep = 1e-6;
inline constexpr double kGradTolerance = 1e-6;

using Rd = train::Rows<double>;
using Rf = train::Rows<float>;

}  // namespace flow4d::test

#pragma once
// Two executions of a sample must agree bit for bit: site count, pc0's sites, the flow, and every layer
// either of them kept (the real sites only). For the Vulkan executor's recording variants (guessed sizes,
// replayed command buffers) against a plain recording.
#include <gtest/gtest.h>

#include "model/window_input.h"
#include "tests/bitwise.h"

namespace flow4d::test {

inline void expect_same_output(const model::ModelOutput& a, const model::ModelOutput& b) {
  EXPECT_EQ(a.sites, b.sites);
  EXPECT_EQ(a.pc0_site, b.pc0_site);
  ASSERT_EQ(a.residual.size(), b.residual.size());
  EXPECT_TRUE(bitwise_equal(a.residual, b.residual)) << "the flow differs";
  ASSERT_EQ(a.layers.size(), b.layers.size());
  for (const auto& [name, rows] : b.layers) {
    ASSERT_TRUE(a.layers.count(name)) << name;
    const core::RowMatrix& r = a.layers.at(name);
    ASSERT_EQ(r.rows(), rows.rows()) << name << ": a layer should hold the real sites only";
    EXPECT_TRUE(bitwise_equal(std::span(r.data(), size_t(r.size())), std::span(rows.data(), size_t(rows.size()))))
        << name;
  }
}

}  // namespace flow4d::test

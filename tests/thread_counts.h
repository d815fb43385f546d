#pragma once
// Runs a check under several OpenMP thread counts: the CPU builders and kernels must give the same result
// however their work is split.
#include <omp.h>

#include <initializer_list>

namespace flow4d::test {

// f(threads) with omp_set_num_threads(threads) for each count, the previous count restored after each.
template <class F>
void for_thread_counts(std::initializer_list<int> counts, F f) {
  const int before = omp_get_max_threads();
  for (int threads : counts) {
    omp_set_num_threads(threads);
    f(threads);
    omp_set_num_threads(before);
  }
}

}  // namespace flow4d::test

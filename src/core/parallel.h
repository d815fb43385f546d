#pragma once
// Exceptions and OpenMP: an exception may not leave a parallel region, nor an iteration of a worksharing
// loop; one that does ends the process (std::terminate, SIGABRT) instead of reaching the caller, so a
// std::bad_alloc on a large input aborted where a smaller one gave a clean MemoryError. Every region that
// allocates or can throw runs its bodies through one ParallelErrors and rethrows after the region:
//
//   core::ParallelErrors errors;
//   #pragma omp parallel for schedule(dynamic)
//   for (int64_t b = 0; b < blocks; ++b) errors.run([&] { ... });
//   errors.rethrow();
//
// The pragmas (schedules, if clauses, reductions) stay as they were, so no result changes. Every thread
// still meets every worksharing loop and barrier of the region (OpenMP requires it); after the first
// exception the bodies still to start return at once, and the first exception is the one rethrown.
#include <atomic>
#include <exception>
#include <mutex>
#include <utility>

namespace flow4d::core {

class ParallelErrors {
 public:
  // Runs body() unless an earlier body threw; keeps what it throws instead of letting it leave.
  template <class Body>
  void run(Body&& body) noexcept {
    if (failed_.load(std::memory_order_relaxed)) return;
    try {
      std::forward<Body>(body)();
    } catch (...) {
      keep(std::current_exception());
    }
  }
  // After the region: throws the first exception a body threw, if any.
  void rethrow() {
    if (first_) std::rethrow_exception(std::exchange(first_, nullptr));
  }
  bool failed() const { return failed_.load(std::memory_order_relaxed); }

 private:
  void keep(std::exception_ptr e) noexcept {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!first_) first_ = std::move(e);
    failed_.store(true, std::memory_order_relaxed);
  }
  std::atomic<bool> failed_{false};
  std::mutex mutex_;
  std::exception_ptr first_;
};

}  // namespace flow4d::core

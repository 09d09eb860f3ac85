// A deterministic parallel loop with progress reporting and cancellation on the calling thread.
#pragma once
#include <cstddef>
#include <functional>

namespace egk {

// Returns true to go on, false to cancel. Called on the calling thread only.
using ProgressPoll = std::function<bool(double fraction)>;

// Runs body(begin, end) over [0, count) in chunks on `threads` worker threads (>= 1) while the calling
// thread polls progress about every 50 ms. Each index is processed by exactly one call, so results that
// depend only on the index do not depend on the thread count. Throws Error(Cancelled) if progress
// returned false, and rethrows the first exception a worker threw.
void parallel_for(std::size_t count, unsigned threads, std::size_t chunk,
                  const std::function<void(std::size_t, std::size_t)>& body, const ProgressPoll& progress);

// Runs work(t) for t = 0 .. workers - 1 (workers >= 1), each on a thread of its own where threads can be
// had (else some one after another: work that splits by t gives the same results), and rethrows the first
// exception one threw, once all have stopped.
template <class Work>
void for_each_worker(unsigned workers, Work&& work) {
  parallel_for(
      workers, workers, 1,
      [&](std::size_t begin, std::size_t end) {
        for (std::size_t t = begin; t < end; ++t) work(unsigned(t));
      },
      nullptr);
}

// Bytes that each large sparse matrix of the fit (the refinement's G, the terms' Phi) may keep stored:
// an eighth of the physical memory (1 GiB where it cannot be read). What does not fit is computed again
// at each use, with the same numbers, so this trades time for memory and never changes a result.
std::size_t stored_matrix_budget();

}  // namespace egk

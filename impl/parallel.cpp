#include "parallel.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>
#ifdef __unix__
#include <unistd.h>
#endif

#include "errors.hpp"

namespace egk {

void parallel_for(std::size_t count, unsigned threads, std::size_t chunk,
                  const std::function<void(std::size_t, std::size_t)>& body, const ProgressPoll& progress) {
  if (progress && !progress(0.0)) throw Error(ErrorCode::Cancelled, "cancelled by the progress callback");
  if (chunk == 0) chunk = 1;
  std::atomic<std::size_t> next{0}, done{0};
  std::atomic<bool> stop{false};
  std::exception_ptr failure;
  std::mutex mutex;
  std::condition_variable finished;
  unsigned running = threads;

  auto worker = [&] {
    try {
      for (;;) {
        if (stop.load(std::memory_order_relaxed)) break;
        const std::size_t begin = next.fetch_add(chunk);
        if (begin >= count) break;
        const std::size_t end = std::min(count, begin + chunk);
        body(begin, end);
        done.fetch_add(end - begin, std::memory_order_relaxed);
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!failure) failure = std::current_exception();
      stop = true;
    }
    std::lock_guard<std::mutex> lock(mutex);
    if (--running == 0) finished.notify_all();
  };

  std::vector<std::thread> pool;
  pool.reserve(threads);
  try {
    for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  } catch (const std::system_error&) {  // no more threads to be had: those started do all the work
    std::lock_guard<std::mutex> lock(mutex);
    running -= threads - unsigned(pool.size());
  }
  if (pool.empty()) {  // not one: the calling thread does it
    running = 1;
    worker();
  }
  bool cancelled = false;
  {
    std::unique_lock<std::mutex> lock(mutex);
    while (running > 0) {
      finished.wait_for(lock, std::chrono::milliseconds(50));
      if (progress && running > 0 && !cancelled) {
        lock.unlock();
        const double fraction = count ? double(done.load()) / double(count) : 1.0;
        if (!progress(fraction)) {
          cancelled = true;
          stop = true;
        }
        lock.lock();
      }
    }
  }
  for (auto& thread : pool) thread.join();
  if (failure) std::rethrow_exception(failure);
  if (cancelled) throw Error(ErrorCode::Cancelled, "cancelled by the progress callback");
  if (progress && !progress(1.0)) throw Error(ErrorCode::Cancelled, "cancelled by the progress callback");
}

std::size_t stored_matrix_budget() {
  std::size_t physical = std::size_t(8) << 30;
#if defined(_SC_PHYS_PAGES) && defined(_SC_PAGESIZE)
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages > 0 && page > 0) physical = std::size_t(pages) * std::size_t(page);
#endif
  return physical / 8;
}

}  // namespace egk

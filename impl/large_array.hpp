#pragma once
// Memory for large arrays (1 MiB and up): 2 MiB-aligned and advised as transparent huge pages where the
// system has them, so that it faults in once per 2 MiB instead of once per 4 KiB. That matters where faults
// are dear: on the 2-core virtual machine of the benchmarks, the refinement's 60 MB for Blunt Fin (15,000
// faults in 4 KiB pages) cost about 0.4 s of wall time, 2,000 faults with the advice; a 1024^2 X-ray's
// images and ray domain (about 80 MB) about 0.1 s.

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <new>
#include <utility>
#include <vector>
#ifdef __linux__
#include <sys/mman.h>
#endif

namespace egk {

constexpr std::size_t kHugePage = std::size_t(2) << 20;

inline void* allocate_large(std::size_t bytes) {
  if (bytes < kHugePage / 2) {
    if (void* p = std::malloc(std::max<std::size_t>(bytes, 1))) return p;
    throw std::bad_alloc();
  }
  if (bytes > std::size_t(-1) - kHugePage) throw std::bad_alloc();
  const std::size_t size = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, size);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, size, MADV_HUGEPAGE);  // advice only: without it the memory takes 4 KiB pages
#endif
  return p;
}

template <class T>
struct LargeAllocator {
  using value_type = T;
  LargeAllocator() = default;
  template <class U>
  LargeAllocator(const LargeAllocator<U>&) {}
  T* allocate(std::size_t n) {
    if (n > std::size_t(-1) / sizeof(T)) throw std::bad_alloc();
    return static_cast<T*>(allocate_large(n * sizeof(T)));
  }
  void deallocate(T* p, std::size_t) { std::free(p); }
  template <class U>
  bool operator==(const LargeAllocator<U>&) const {
    return true;
  }
  template <class U>
  bool operator!=(const LargeAllocator<U>&) const {
    return false;
  }
};

// A vector whose storage comes from allocate_large.
template <class T>
using LargeArray = std::vector<T, LargeAllocator<T>>;

// As LargeAllocator, but a vector's elements made without a value are default-initialised: for a
// trivial type, not written at all. For scratch arrays that threads fill, so that their pages are first
// touched (faulted in and zeroed by the system) in parallel, not by a serial fill beforehand.
template <class T>
struct UninitialisedAllocator : LargeAllocator<T> {
  template <class U>
  struct rebind {
    using other = UninitialisedAllocator<U>;
  };
  UninitialisedAllocator() = default;
  template <class U>
  UninitialisedAllocator(const UninitialisedAllocator<U>&) {}
  template <class U>
  void construct(U* p) {
    ::new (static_cast<void*>(p)) U;
  }
  template <class U, class... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

// A vector of elements that `ScratchArray<T> a(n)` leaves unwritten (T trivial): every one must be
// written before it is read.
template <class T>
using ScratchArray = std::vector<T, UninitialisedAllocator<T>>;

}  // namespace egk

// Counts heap allocations: include in exactly one translation unit of a test binary, which
// then replaces malloc and the global operator new. Set g_counting around the code that must
// not allocate; g_allocations holds the count. Under AddressSanitizer (or ThreadSanitizer,
// whose runtime must see every allocation) malloc is not hooked
// (CML_TEST_HOOK_MALLOC is 0): Eigen's own check (EIGEN_RUNTIME_NO_MALLOC, defined before
// any Eigen header) then catches Eigen's allocations.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <new>

// Counting allocator: every heap allocation in this binary while g_counting is set.
namespace {
long g_allocations = 0;
bool g_counting = false;
void CountAllocation() {
  if (g_counting) ++g_allocations;
}
}  // namespace

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CML_TEST_HOOK_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define CML_TEST_HOOK_MALLOC 0
#else
#define CML_TEST_HOOK_MALLOC 1
#endif
#else
#define CML_TEST_HOOK_MALLOC 1
#endif

#if CML_TEST_HOOK_MALLOC
// glibc's allocator under its internal names: the hooks count, then forward to it, so
// Eigen's aligned_malloc (std::malloc) and MuJoCo's mallocs in the libraries are counted too. The
// names are reserved, and glibc's: declared, not defined here, hence the NOLINTs.
extern "C" {
void* __libc_malloc(size_t size);                // NOLINT(bugprone-reserved-identifier)
void* __libc_calloc(size_t count, size_t size);  // NOLINT(bugprone-reserved-identifier)
void* __libc_realloc(void* ptr, size_t size);    // NOLINT(bugprone-reserved-identifier)
void* malloc(size_t size) {
  CountAllocation();
  return __libc_malloc(size);
}
void* calloc(size_t count, size_t size) {
  CountAllocation();
  return __libc_calloc(count, size);
}
void* realloc(void* ptr, size_t size) {
  CountAllocation();
  return __libc_realloc(ptr, size);
}
}
#endif

// These operators replace the global pair (malloc-based new, free-based delete); GCC 12
// sees free() behind operator delete and takes it for a mismatch.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t size) {
  CountAllocation();
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  CountAllocation();
  const std::size_t a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) { return operator new(size, align); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

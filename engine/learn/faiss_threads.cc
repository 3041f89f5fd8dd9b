// engine/learn/faiss_threads.cc
// FAISS on the calling thread (see the header for why and the measurements).
#include "engine/learn/faiss_threads.h"

#include <dlfcn.h>
#include <omp.h>

#include <mutex>

namespace ul::learn {
namespace {

// Looked up at run time: Debian's BLAS is chosen by alternatives (OpenBLAS from `make deps`,
// the reference BLAS otherwise), and only OpenBLAS has threads to set.
void OneOpenBlasThread() {
  static std::once_flag once;
  std::call_once(once, [] {
    using SetThreads = void (*)(int);
    if (auto set = reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) set(1);
  });
}

}  // namespace

FaissOnCallingThread::FaissOnCallingThread() : saved_(omp_get_max_threads()) {
  omp_set_num_threads(1);
  OneOpenBlasThread();
}

FaissOnCallingThread::~FaissOnCallingThread() { omp_set_num_threads(saved_); }

}  // namespace ul::learn

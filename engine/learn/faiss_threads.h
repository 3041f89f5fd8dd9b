// engine/learn/faiss_threads.h
// FAISS on the calling thread. The engine spreads its work over TBB threads (frames, centre
// graph rows); FAISS's OpenMP team on top of them, and OpenBLAS's threads inside its searches,
// oversubscribe a 2-core machine: every search ends in spin-waits that a busy core turns into
// whole time slices. Measured (bench/RESULTS.md "learn", session 11): `train` on KITTI 00 took
// 2.7-3.4 s with FAISS's default team and 1.3-1.4 s with one thread, and 2.2-16.5 s against
// 1.4-1.5 s while another process kept one core busy; on the 300-frame synthetic drive 9.1 s
// against 8.5 s, and 16.9 s against 11.0 s under that load. No FAISS result here depends on the
// thread count.
#pragma once

namespace ul::learn {

/// While alive, OpenMP regions opened by this thread (FAISS's searches, HNSW builds, IVF
/// training) run on this thread alone; the thread's previous team size comes back after. An
/// OpenMP thread count is per thread, so each thread that calls FAISS needs its own guard.
/// The first guard also sets OpenBLAS (when it is the BLAS loaded) to one thread for the rest of
/// the process: its count is process-wide, and nothing in the engine wants BLAS threads.
class FaissOnCallingThread {
 public:
  FaissOnCallingThread();
  ~FaissOnCallingThread();
  FaissOnCallingThread(const FaissOnCallingThread&) = delete;
  FaissOnCallingThread& operator=(const FaissOnCallingThread&) = delete;

 private:
  int saved_;
};

}  // namespace ul::learn

// A minimal parallel loop for independent rehearsals (fitting, diagnosis,
// campaigns): tasks are numbered, each writes only its own result slot, so
// the answer is the same for any number of threads.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace traverse {

// Threads to use: `requested` when > 0, else every hardware thread.
inline int thread_count(int requested) {
    if (requested > 0) return requested;
    const unsigned h = std::thread::hardware_concurrency();
    return h == 0 ? 1 : int(h);
}

// Runs task(i, worker) for i in [0, n) on up to `threads` threads (worker in
// [0, threads)). The first exception a task throws is rethrown here.
inline void parallel_for(size_t n, int threads, const std::function<void(size_t, int)>& task) {
    const int t = std::max(1, std::min<int>(threads, int(n)));
    if (t <= 1) {
        for (size_t i = 0; i < n; ++i) task(i, 0);
        return;
    }
    std::atomic<size_t> next{0};
    std::exception_ptr error;
    std::mutex error_mutex;
    auto work = [&](int worker) {
        for (size_t i = next++; i < n; i = next++) {
            try {
                task(i, worker);
            } catch (...) {
                std::lock_guard<std::mutex> lock(error_mutex);
                if (!error) error = std::current_exception();
                next = n;
            }
        }
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < t; ++w) pool.emplace_back(work, w);
    work(0);
    for (std::thread& th : pool) th.join();
    if (error) std::rethrow_exception(error);
}

}  // namespace traverse

// shh_threads.hpp: shh::parallel_for, the one thread helper of the grid builder, lookup and extension.
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py). Plain C++17:
// edit it here, not in generated/.
//
// It only splits an index range: each index is computed by the body alone, so the results are the same
// for any thread count as long as the body writes only its own indices. Link with -pthread.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace shh {

// The workers for `threads`: itself when > 0, else every core (0: every core).
inline std::size_t worker_count(int threads) {
    return threads > 0 ? std::size_t(threads) : std::max(1u, std::thread::hardware_concurrency());
}

// The range length that cuts [0, n) into about `workers` equal ranges, rounded up to a multiple of
// `grain` (whole kernel blocks): one range per worker.
inline std::size_t balanced_chunk(std::size_t n, std::size_t workers, std::size_t grain) {
    workers = std::max<std::size_t>(1, workers), grain = std::max<std::size_t>(1, grain);
    return std::max<std::size_t>(grain, ((n + workers - 1) / workers + grain - 1) / grain * grain);
}

// Calls body(begin, end) on the ranges [0, chunk), [chunk, 2 chunk), ... of [0, n) from
// min(worker_count(threads), number of ranges) threads, the calling thread one of them; the ranges are
// handed out in order as threads come free. The first exception a body throws is rethrown here once
// every thread has stopped.
template <class Body>
void parallel_for(std::size_t n, int threads, std::size_t chunk, Body&& body) {
    chunk = std::max<std::size_t>(1, chunk);
    const std::size_t workers = std::min(worker_count(threads), (n + chunk - 1) / chunk);
    if (workers <= 1) {
        for (std::size_t begin = 0; begin < n; begin += chunk) body(begin, std::min(n, begin + chunk));
        return;
    }
    std::atomic<std::size_t> next{0};
    std::exception_ptr failure;
    std::mutex failed;
    const auto work = [&] {
        for (std::size_t begin; (begin = next.fetch_add(chunk)) < n;) {
            try {
                body(begin, std::min(n, begin + chunk));
            } catch (...) {
                std::lock_guard<std::mutex> lock(failed);
                if (!failure) failure = std::current_exception();
            }
        }
    };
    std::vector<std::thread> pool;
    for (std::size_t t = 1; t < workers; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    if (failure) std::rethrow_exception(failure);
}

}  // namespace shh

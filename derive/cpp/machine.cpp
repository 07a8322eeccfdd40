// Machine probe for the benchmark model: peak floating-point rate of one core and write
// bandwidth (cache-resident and streaming, 1 thread and all OpenMP threads).
//
// Built by derive/machine.py with  g++ -std=c++17 -O3 -march=native -fopenmp .
// Usage:  machine [--cache-bytes N] [--stream-bytes N] [--reps N]
// Prints one JSON object on stdout (see machine.py for the meaning of every field).
//
// Peak FP rate: NACC independent accumulator chains acc = acc * a + b, each step one fused
// multiply-add instruction on a full vector register, so throughput (not latency) bounds
// the loop.  Widths: scalar (one lane), 256-bit and 512-bit (whichever the target has).
// Write bandwidth: a plain store loop p[i] = v (the std::fill pattern; the compiler emits
// ordinary, not non-temporal, vector stores), repeated over one buffer; the time covers
// only the stores (the buffers are allocated and touched before timing).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <immintrin.h>
#include <omp.h>

namespace {

using Clock = std::chrono::steady_clock;

double now_ns() {
    return std::chrono::duration<double, std::nano>(Clock::now().time_since_epoch()).count();
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

inline void clobber() { asm volatile("" ::: "memory"); }

template <class T>
inline void keep(T& x) { asm volatile("" : "+v"(x)); }  // x stays in a vector register ("v": any of 32)

// --- fused multiply-add on one register of each width -------------------------------

// Without FMA hardware __builtin_fma is a library call: the scalar step is then a multiply
// and an add (two instructions; "fma_hardware": false in the output says so).
#if defined(__FMA__)
constexpr bool kFmaHardware = true;
inline double fma_d(double a, double b, double c) { return __builtin_fma(a, b, c); }
inline float fma_f(float a, float b, float c) { return __builtin_fmaf(a, b, c); }
#else
constexpr bool kFmaHardware = false;
inline double fma_d(double a, double b, double c) { return a * b + c; }
inline float fma_f(float a, float b, float c) { return a * b + c; }
#endif
struct ScalarD { using T = double; static constexpr int lanes = 1;
    static T set(double v) { return v; }
    static T fma(T a, T b, T c) { return fma_d(a, b, c); }
    static double sum(T a) { return a; } };
struct ScalarF { using T = float; static constexpr int lanes = 1;
    static T set(double v) { return float(v); }
    static T fma(T a, T b, T c) { return fma_f(a, b, c); }
    static double sum(T a) { return a; } };
#if defined(__AVX2__) && defined(__FMA__)
struct V256D { using T = __m256d; static constexpr int lanes = 4;
    static T set(double v) { return _mm256_set1_pd(v); }
    static T fma(T a, T b, T c) { return _mm256_fmadd_pd(a, b, c); }
    static double sum(T a) { double t[4]; _mm256_storeu_pd(t, a); return t[0] + t[1] + t[2] + t[3]; } };
struct V256F { using T = __m256; static constexpr int lanes = 8;
    static T set(double v) { return _mm256_set1_ps(float(v)); }
    static T fma(T a, T b, T c) { return _mm256_fmadd_ps(a, b, c); }
    static double sum(T a) { float t[8]; _mm256_storeu_ps(t, a); double s = 0; for (float x : t) s += x; return s; } };
#endif
#if defined(__AVX512F__)
struct V512D { using T = __m512d; static constexpr int lanes = 8;
    static T set(double v) { return _mm512_set1_pd(v); }
    static T fma(T a, T b, T c) { return _mm512_fmadd_pd(a, b, c); }
    static double sum(T a) { double t[8]; _mm512_storeu_pd(t, a); double s = 0; for (double x : t) s += x; return s; } };
struct V512F { using T = __m512; static constexpr int lanes = 16;
    static T set(double v) { return _mm512_set1_ps(float(v)); }
    static T fma(T a, T b, T c) { return _mm512_fmadd_ps(a, b, c); }
    static double sum(T a) { float t[16]; _mm512_storeu_ps(t, a); double s = 0; for (float x : t) s += x; return s; } };
#endif

double g_sink = 0;  // results are accumulated here so that no chain is dead code

// FMA instructions per ns of `iters` steps of NACC (<= 24) independent chains.  The chains
// are separate local variables (not an array) so that each lives in its own register, and
// an empty asm per chain per step forbids merging, hoisting or re-vectorising the steps.
#define SHH_CHAINS(F) F(0) F(1) F(2) F(3) F(4) F(5) F(6) F(7) F(8) F(9) F(10) F(11) \
    F(12) F(13) F(14) F(15) F(16) F(17) F(18) F(19) F(20) F(21) F(22) F(23)
template <class V, int NACC>
double fma_run(long iters) {
    static_assert(NACC <= 24, "at most 24 chains");
    using T = typename V::T;
#define SHH_DECL(k) T c##k = V::set(1.0 + 1e-3 * k);
    SHH_CHAINS(SHH_DECL)
#undef SHH_DECL
    T a = V::set(0.9999999), b = V::set(1e-7);  // fixed point 1: no overflow, no subnormals
    keep(a); keep(b);
    double t0 = now_ns();
    for (long i = 0; i < iters; ++i) {
#define SHH_STEP(k) if constexpr (NACC > k) { c##k = V::fma(c##k, a, b); keep(c##k); }
        SHH_CHAINS(SHH_STEP)
#undef SHH_STEP
    }
    double t1 = now_ns();
    double s = 0;
#define SHH_SUM(k) if constexpr (NACC > k) s += V::sum(c##k);
    SHH_CHAINS(SHH_SUM)
#undef SHH_SUM
    g_sink += s;
    return double(iters) * NACC / (t1 - t0);
}

struct PeakResult { double fma_instr_per_ns; int lanes; int accumulators; };

template <class V>
PeakResult peak(int reps) {
    // Calibrate to about 20 ms per repetition, then take the median over repetitions.
    // Three chain counts, 8, 16 and 24 (latency 4 cycles x 2 FMA ports needs 8 in flight;
    // more hides latency up to 6 cycles x 4 ports).  The best of the medians is reported.
    PeakResult best{0, V::lanes, 0};
    auto one = [&](auto run, int nacc) {
        long iters = 1 << 16;
        while (true) {
            double t0 = now_ns();
            run(iters);
            double dt = now_ns() - t0;
            if (dt > 5e6) { iters = long(iters * 2e7 / dt) + 1; break; }
            iters *= 4;
        }
        std::vector<double> r;
        for (int k = 0; k < reps; ++k) r.push_back(run(iters));
        double m = median(r);
        if (m > best.fma_instr_per_ns) best = PeakResult{m, V::lanes, nacc};
    };
    one([](long n) { return fma_run<V, 8>(n); }, 8);
    one([](long n) { return fma_run<V, 16>(n); }, 16);
    one([](long n) { return fma_run<V, 24>(n); }, 24);
    return best;
}

// --- write bandwidth -----------------------------------------------------------------

__attribute__((noinline)) void fill(double* p, size_t n, double v) {
    for (size_t i = 0; i < n; ++i) p[i] = v;
}

double* alloc(size_t bytes) {
    void* p = nullptr;
    size_t rounded = (bytes + 4095) / 4096 * 4096;
    if (posix_memalign(&p, 4096, rounded) != 0) { std::fprintf(stderr, "allocation of %zu bytes failed\n", bytes); std::exit(2); }
    return static_cast<double*>(p);
}

// Bytes per ns of plain stores, median over `reps` repetitions.
//   per_thread_buffer: every thread writes its own buffer of `bytes` (the cache case), each
//     repetition being as many passes as make about 20 ms;
//   otherwise: the threads split one buffer of `bytes` (the streaming case), one pass per
//     repetition.
// Every thread touches its part twice before timing (page faults, first-touch placement);
// the clock runs from a barrier before the passes to a barrier after them, on the master.
double write_bw(size_t bytes, int threads, int reps, bool per_thread_buffer) {
    size_t n_total = bytes / sizeof(double);
    std::vector<double*> bufs;
    double* shared = nullptr;
    if (per_thread_buffer) { for (int t = 0; t < threads; ++t) bufs.push_back(alloc(bytes)); }
    else shared = alloc(n_total * sizeof(double));
    auto slice = [&](int t, double*& p, size_t& n) {
        if (per_thread_buffer) { p = bufs[t]; n = n_total; return; }
        size_t chunk = (n_total / threads + 7) / 8 * 8;  // 64-byte multiples
        size_t lo = std::min(n_total, chunk * size_t(t)), hi = std::min(n_total, lo + chunk);
        if (t == threads - 1) hi = n_total;
        p = shared + lo; n = hi - lo;
    };
    double written = double(n_total * sizeof(double)) * (per_thread_buffer ? threads : 1);  // per pass
    long passes = per_thread_buffer ? std::max(1L, long(20e6 * 50 / (double(n_total) * sizeof(double)))) : 1;
    std::vector<double> r;
    double t0 = 0;
#pragma omp parallel num_threads(threads)
    {
        int t = omp_get_thread_num();
        double* p; size_t n; slice(t, p, n);
        fill(p, n, 1.0);
        fill(p, n, 2.0);
        clobber();
        for (int rep = 0; rep < reps; ++rep) {
#pragma omp barrier
#pragma omp master
            t0 = now_ns();
            for (long k = 0; k < passes; ++k) { fill(p, n, 3.0 + rep + k); clobber(); }
#pragma omp barrier
#pragma omp master
            r.push_back(written * passes / (now_ns() - t0));
        }
    }
    double check = 0;
    for (int t = 0; t < threads; ++t) { double* p; size_t n; slice(t, p, n); if (n) check += p[n - 1]; }
    g_sink += check;
    for (double* p : bufs) std::free(p);
    std::free(shared);
    return median(r);
}

}  // namespace

int main(int argc, char** argv) {
    size_t cache_bytes = 256 << 10, stream_bytes = size_t(1) << 30;
    int reps = 5;
    for (int i = 1; i + 1 < argc; i += 2) {
        std::string a = argv[i];
        if (a == "--cache-bytes") cache_bytes = std::strtoull(argv[i + 1], nullptr, 10);
        else if (a == "--stream-bytes") stream_bytes = std::strtoull(argv[i + 1], nullptr, 10);
        else if (a == "--reps") reps = std::atoi(argv[i + 1]);
        else { std::fprintf(stderr, "unknown option %s\n", a.c_str()); return 2; }
    }
    int threads = omp_get_max_threads();

    // Warm up the core (frequency ramp) before the first measurement.
    { double t0 = now_ns(); while (now_ns() - t0 < 1e8) fma_run<ScalarD, 12>(1 << 14); }

    struct Row { const char* name; int bits; PeakResult d, f; };
    std::vector<Row> rows;
    rows.push_back({"scalar", 0, peak<ScalarD>(reps), peak<ScalarF>(reps)});
#if defined(__AVX2__) && defined(__FMA__)
    rows.push_back({"256", 256, peak<V256D>(reps), peak<V256F>(reps)});
#endif
#if defined(__AVX512F__)
    rows.push_back({"512", 512, peak<V512D>(reps), peak<V512F>(reps)});
#endif

    double wc1 = write_bw(cache_bytes, 1, reps, true);
    double wcN = write_bw(cache_bytes, threads, reps, true);
    double ws1 = write_bw(stream_bytes, 1, reps, false);
    double wsN = write_bw(stream_bytes, threads, reps, false);

    auto best = [&](bool dbl, bool slots) {
        double m = 0;
        for (auto& r : rows) {
            const PeakResult& p = dbl ? r.d : r.f;
            m = std::max(m, p.fma_instr_per_ns * p.lanes * (slots ? 1 : 2));
        }
        return m;
    };
    std::printf("{\n");
    std::printf("  \"threads\": %d,\n  \"reps\": %d,\n  \"fma_hardware\": %s,\n", threads, reps,
                kFmaHardware ? "true" : "false");
    std::printf("  \"flops_per_ns\": {\"double\": %.6g, \"float\": %.6g},\n", best(true, false), best(false, false));
    std::printf("  \"fp_instr_slots_per_ns\": {\"double\": %.6g, \"float\": %.6g},\n", best(true, true), best(false, true));
    std::printf("  \"fma_by_width\": {");
    for (size_t k = 0; k < rows.size(); ++k) {
        auto& r = rows[k];
        std::printf("%s\n    \"%s\": {\"double\": {\"lanes\": %d, \"accumulators\": %d, \"fma_instr_per_ns\": %.6g, "
                    "\"flops_per_ns\": %.6g}, \"float\": {\"lanes\": %d, \"accumulators\": %d, \"fma_instr_per_ns\": %.6g, "
                    "\"flops_per_ns\": %.6g}}",
                    k ? "," : "", r.name, r.d.lanes, r.d.accumulators, r.d.fma_instr_per_ns,
                    2 * r.d.fma_instr_per_ns * r.d.lanes, r.f.lanes, r.f.accumulators, r.f.fma_instr_per_ns,
                    2 * r.f.fma_instr_per_ns * r.f.lanes);
    }
    std::printf("\n  },\n");
    std::printf("  \"write_bytes_per_ns\": {\n");
    std::printf("    \"cache\": {\"bytes\": %zu, \"one_thread\": %.6g, \"all_threads\": %.6g},\n", cache_bytes, wc1, wcN);
    std::printf("    \"stream\": {\"bytes\": %zu, \"one_thread\": %.6g, \"all_threads\": %.6g}\n", stream_bytes, ws1, wsN);
    std::printf("  },\n");
    std::printf("  \"sink\": %.3g\n}\n", g_sink);
    return 0;
}

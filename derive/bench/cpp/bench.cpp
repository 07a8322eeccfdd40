// Accuracy-cost benchmark driver for one band count (compiled by derive/bench/native.py with
// -DBENCH_L=<L>). Every method runs on the same directions:
//   bench <points.bin> <n_accuracy> <out_dir> <n_cache> <stream_bytes> <samples> <threads> <levels>
// levels: a bit mask, 1 = value, 2 = grad, 4 = hessian.
// points.bin: float64 AoS xyz; the first n_accuracy rows are the accuracy set, the rest (at least
// n_cache) are random directions reused for timing. For each (method, precision, level) it writes
// the accuracy-set outputs, in shh's AoS layout as float64, to
// <out_dir>/<method>-<precision>-<level>.bin and prints one JSON line per timing regime.
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <new>
#include <string>
#include <vector>

#include "shh.hpp"
#include "shh_products.hpp"
#include "shh_scd.hpp"
#if BENCH_L <= 8
#include "shh_closed_form.hpp"
#endif
#include "sphericart.hpp"

namespace {

constexpr int L = BENCH_L;
constexpr std::size_t N = std::size_t(L) * L;
constexpr int CHANNELS = 3;  // contracted kernels: RGB
const char* LEVELS[3] = {"value", "grad", "hessian"};
constexpr std::size_t PER_COEFF[3] = {1, 4, 13};  // scalars written per coefficient and point

// 64-byte aligned storage: every block of shh's blocked layout then starts a cache line (the
// layout's design point; sphericart gets the same alignment).
template <typename T>
struct Aligned {
    using value_type = T;
    Aligned() = default;
    template <typename U>
    Aligned(const Aligned<U>&) {}
    T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t(64))); }
    void deallocate(T* p, std::size_t) { ::operator delete(p, std::align_val_t(64)); }
    bool operator==(const Aligned&) const { return true; }
    bool operator!=(const Aligned&) const { return false; }
};
template <typename T>
using Buffer = std::vector<T, Aligned<T>>;

// One point set in both layouts, in precision T.
template <typename T>
struct Points {
    std::size_t n = 0;
    Buffer<T> x, y, z, xyz;
    Points() = default;
    Points(const std::vector<double>& aos, std::size_t count, std::size_t offset = 0) : n(count) {
        std::size_t avail = aos.size() / 3 - offset;
        x.resize(n), y.resize(n), z.resize(n), xyz.resize(3 * n);
        for (std::size_t p = 0; p < n; ++p) {
            const double* v = &aos[3 * (offset + p % avail)];
            x[p] = T(v[0]), y[p] = T(v[1]), z[p] = T(v[2]);
            xyz[3 * p] = x[p], xyz[3 * p + 1] = y[p], xyz[3 * p + 2] = z[p];
        }
    }
};

// Outputs of one method in its native layout; `to_aos` converts to shh's AoS layout.
template <typename T>
struct Outputs {
    Buffer<T> a, b, c;
};

// A method: compute(level, points, outputs) on [begin, end) of the points is what is timed.
template <typename T>
struct Method {
    std::string name;
    std::function<void(int, const Points<T>&, std::size_t, std::size_t, Outputs<T>&)> compute;
    std::function<std::size_t(int)> scalars_per_point;            // written per point at a level
    std::function<void(int, const Points<T>&, const Outputs<T>&, std::vector<double>&)> to_aos;
};

// --- shh blocked batches (the fast path) --------------------------------------------------------------

template <typename T, class Ns>
Method<T> shh_block(const char* name) {
    Method<T> m;
    m.name = name;
    m.scalars_per_point = [](int level) { return PER_COEFF[level] * N; };
    m.compute = [](int level, const Points<T>& P, std::size_t b, std::size_t e, Outputs<T>& o) {
        const std::size_t n = e - b;
        // a chunk [b, e) starting on a block boundary owns the outputs from b * Q on (blocked layout)
        T* ylm = o.a.data() + b * N;
        T* grad = o.b.data() + b * 3 * N;
        T* hess = o.c.data() + b * 9 * N;
        if (level == 0) Ns::value(P.x.data() + b, P.y.data() + b, P.z.data() + b, n, ylm);
        if (level == 1) Ns::grad(P.x.data() + b, P.y.data() + b, P.z.data() + b, n, ylm, grad);
        if (level == 2) Ns::hessian(P.x.data() + b, P.y.data() + b, P.z.data() + b, n, ylm, grad, hess);
    };
    m.to_aos = [](int level, const Points<T>& P, const Outputs<T>& o, std::vector<double>& out) {
        const std::size_t n = P.n, per = PER_COEFF[level] * N;
        out.assign(n * per, 0.0);
        for (std::size_t p = 0; p < n; ++p)
            for (std::size_t i = 0; i < N; ++i) {
                double* dst = &out[p * per];
                dst[i] = double(o.a[shh::block_index<T>(p, i, N, n)]);
                if (level >= 1)
                    for (std::size_t q = 0; q < 3; ++q)
                        dst[N + 3 * i + q] = double(o.b[shh::block_index<T>(p, 3 * i + q, 3 * N, n)]);
                if (level >= 2)
                    for (std::size_t q = 0; q < 9; ++q)
                        dst[4 * N + 9 * i + q] = double(o.c[shh::block_index<T>(p, 9 * i + q, 9 * N, n)]);
            }
    };
    return m;
}

#define SHH_ENTRY(ns, suffix)                                                                              \
    template <typename T>                                                                                  \
    struct ns##_entry {                                                                                    \
        static void value(const T* x, const T* y, const T* z, std::size_t n, T* a) {                       \
            ns::sh##suffix<L, T>(x, y, z, n, a);                                                           \
        }                                                                                                  \
        static void grad(const T* x, const T* y, const T* z, std::size_t n, T* a, T* b) {                  \
            ns::sh_grad##suffix<L, T>(x, y, z, n, a, b);                                                   \
        }                                                                                                  \
        static void hessian(const T* x, const T* y, const T* z, std::size_t n, T* a, T* b, T* c) {         \
            ns::sh_hessian##suffix<L, T>(x, y, z, n, a, b, c);                                             \
        }                                                                                                  \
    };
namespace ssh_ns = shh;
namespace scd_ns = shh::scd;
SHH_ENTRY(ssh_ns, _normalized_block)
SHH_ENTRY(scd_ns, _normalized_block)
#if BENCH_L <= 8
namespace cf_ns = shh::closed_form;
SHH_ENTRY(cf_ns, _normalized_block)
#endif

// --- shh AoS batches: (n, 3) in, rows out (the layout of NumPy arrays and sphericart) --------------
// packed: Hessians as six entries per harmonic (xx xy xz yy yz zz) instead of nine.

template <typename T>
Method<T> shh_batch(const char* name, bool packed) {
    Method<T> m;
    m.name = name;
    const std::size_t hw = packed ? 6 : 9;
    m.scalars_per_point = [hw](int level) { return (level == 2 ? 4 + hw : PER_COEFF[level]) * N; };
    m.compute = [packed, hw](int level, const Points<T>& P, std::size_t b, std::size_t e, Outputs<T>& o) {
        const std::size_t n = e - b;
        const T* xyz = P.xyz.data() + 3 * b;
        T* ylm = o.a.data() + b * N;
        T* grad = o.b.data() + b * 3 * N;
        T* hess = o.c.data() + b * hw * N;
        if (level == 0) shh::sh_normalized_batch<L, T>(xyz, n, ylm);
        if (level == 1) shh::sh_grad_normalized_batch<L, T>(xyz, n, ylm, grad);
        if (level == 2 && !packed) shh::sh_hessian_normalized_batch<L, T>(xyz, n, ylm, grad, hess);
        if (level == 2 && packed) shh::sh_hessian_packed_normalized_batch<L, T>(xyz, n, ylm, grad, hess);
    };
    m.to_aos = [hw](int level, const Points<T>& P, const Outputs<T>& o, std::vector<double>& out) {
        constexpr int full_of_packed[9] = {0, 1, 2, 1, 3, 4, 2, 4, 5};
        const std::size_t n = P.n, per = PER_COEFF[level] * N;
        out.assign(n * per, 0.0);
        for (std::size_t p = 0; p < n; ++p)
            for (std::size_t i = 0; i < N; ++i) {
                double* dst = &out[p * per];
                dst[i] = double(o.a[p * N + i]);
                if (level >= 1)
                    for (std::size_t q = 0; q < 3; ++q) dst[N + 3 * i + q] = double(o.b[(p * N + i) * 3 + q]);
                if (level >= 2)
                    for (std::size_t q = 0; q < 9; ++q)
                        dst[4 * N + 9 * i + q] = double(o.c[(p * N + i) * hw + (hw == 9 ? q : full_of_packed[q])]);
            }
    };
    return m;
}

// --- shh contracted (C = 3 channels): f, grad f, Hessian f per channel ---------------------

template <typename T>
Method<T> shh_contract(const std::vector<T>& coeffs) {
    Method<T> m;
    m.name = "shh-contract-rgb";
    m.scalars_per_point = [](int level) { return PER_COEFF[level] * CHANNELS; };
    m.compute = [&coeffs](int level, const Points<T>& P, std::size_t b, std::size_t e, Outputs<T>& o) {
        const std::size_t n = e - b;
        T* f = o.a.data() + b * CHANNELS;
        T* g = o.b.data() + b * 3 * CHANNELS;
        T* h = o.c.data() + b * 9 * CHANNELS;
        const T *x = P.x.data() + b, *y = P.y.data() + b, *z = P.z.data() + b;
        if (level == 0) shh::sh_contract_normalized_block<L, CHANNELS, T>(x, y, z, n, coeffs.data(), f);
        if (level == 1) shh::sh_grad_contract_normalized_block<L, CHANNELS, T>(x, y, z, n, coeffs.data(), f, g);
        if (level == 2) shh::sh_hessian_contract_normalized_block<L, CHANNELS, T>(x, y, z, n, coeffs.data(), f, g, h);
    };
    m.to_aos = [](int level, const Points<T>& P, const Outputs<T>& o, std::vector<double>& out) {
        const std::size_t n = P.n, per = PER_COEFF[level] * CHANNELS;
        out.assign(n * per, 0.0);
        for (std::size_t p = 0; p < n; ++p)
            for (int c = 0; c < CHANNELS; ++c) {
                double* dst = &out[p * per];
                dst[c] = double(o.a[shh::block_index<T>(p, c, CHANNELS, n)]);
                if (level >= 1)
                    for (int q = 0; q < 3; ++q)
                        dst[CHANNELS + 3 * c + q] = double(o.b[shh::block_index<T>(p, 3 * c + q, 3 * CHANNELS, n)]);
                if (level >= 2)
                    for (int q = 0; q < 9; ++q)
                        dst[4 * CHANNELS + 9 * c + q] = double(o.c[shh::block_index<T>(p, 9 * c + q, 9 * CHANNELS, n)]);
            }
    };
    return m;
}

// --- sphericart's C++ library: AoS in, (n, N), (n, 3, N), (n, 3, 3, N) out, no CS phase ------------

template <typename T>
Method<T> sphericart_cpp(sphericart::SphericalHarmonics<T>& calc) {
    Method<T> m;
    m.name = "sphericart-cpp";
    m.scalars_per_point = [](int level) { return PER_COEFF[level] * N; };
    m.compute = [&calc](int level, const Points<T>& P, std::size_t b, std::size_t e, Outputs<T>& o) {
        const std::size_t n = e - b;
        const T* xyz = P.xyz.data() + 3 * b;
        T* sph = o.a.data() + b * N;
        T* d = o.b.data() + b * 3 * N;
        T* dd = o.c.data() + b * 9 * N;
        if (level == 0) calc.compute_array(xyz, 3 * n, sph, n * N);
        if (level == 1) calc.compute_array_with_gradients(xyz, 3 * n, sph, n * N, d, 3 * n * N);
        if (level == 2) calc.compute_array_with_hessians(xyz, 3 * n, sph, n * N, d, 3 * n * N, dd, 9 * n * N);
    };
    m.to_aos = [](int level, const Points<T>& P, const Outputs<T>& o, std::vector<double>& out) {
        const std::size_t n = P.n, per = PER_COEFF[level] * N;
        out.assign(n * per, 0.0);
        for (std::size_t p = 0; p < n; ++p)
            for (int l = 0; l < L; ++l)
                for (int mm = -l; mm <= l; ++mm) {
                    const std::size_t i = std::size_t(l * (l + 1) + mm);
                    const double sign = (std::abs(mm) % 2) ? -1.0 : 1.0;  // Condon-Shortley phase
                    double* dst = &out[p * per];
                    dst[i] = sign * double(o.a[p * N + i]);
                    if (level >= 1)
                        for (int q = 0; q < 3; ++q) dst[N + 3 * i + q] = sign * double(o.b[(p * 3 + q) * N + i]);
                    if (level >= 2)
                        for (int q = 0; q < 9; ++q) dst[4 * N + 9 * i + q] = sign * double(o.c[(p * 9 + q) * N + i]);
                }
    };
    return m;
}

// --- central finite differences of shh's normalising value kernel ------------------------------

template <typename T>
Method<T> finite_differences() {
    Method<T> m;
    m.name = "finite-differences";
    m.scalars_per_point = [](int level) { return PER_COEFF[level] * N; };
    m.compute = [](int level, const Points<T>& P, std::size_t b, std::size_t e, Outputs<T>& o) {
        const std::size_t n = e - b;
        const T eps = std::numeric_limits<T>::epsilon();
        const T hg = std::cbrt(eps), hh = std::sqrt(std::sqrt(eps));  // optimal steps for O(h^2) rules
        T* ylm = o.a.data() + b * N;
        T* grad = o.b.data() + b * 3 * N;
        T* hess = o.c.data() + b * 9 * N;
        // scratch reused across calls (grown, never shrunk), so timing excludes allocation
        thread_local Buffer<T> dx, dy, dz, plus, minus, pp, pm;
        for (auto* v : {&dx, &dy, &dz}) v->resize(std::max(v->size(), n));
        for (auto* v : {&plus, &minus, &pp, &pm}) v->resize(std::max(v->size(), n * N));
        const T *x = P.x.data() + b, *y = P.y.data() + b, *z = P.z.data() + b;
        auto eval = [&](T sa, int a, T sb, int bb, T* out) {  // Y at v + sa e_a + sb e_bb
            for (std::size_t p = 0; p < n; ++p) {
                T v[3] = {x[p], y[p], z[p]};
                v[a] += sa;
                if (bb >= 0) v[bb] += sb;
                dx[p] = v[0], dy[p] = v[1], dz[p] = v[2];
            }
            shh::sh_normalized_block<L, T>(dx.data(), dy.data(), dz.data(), n, out);
        };
        shh::sh_normalized_block<L, T>(x, y, z, n, ylm);
        if (level == 0) return;
        for (int a = 0; a < 3; ++a) {
            eval(hg, a, 0, -1, plus.data());
            eval(-hg, a, 0, -1, minus.data());
            for (std::size_t p = 0; p < n; ++p)
                for (std::size_t i = 0; i < N; ++i) {
                    const std::size_t q = shh::block_index<T>(p, i, N, n);
                    grad[shh::block_index<T>(p, 3 * i + a, 3 * N, n)] = (plus[q] - minus[q]) / (2 * hg);
                }
        }
        if (level == 1) return;
        for (int a = 0; a < 3; ++a)
            for (int c = a; c < 3; ++c) {
                if (a == c) {
                    eval(hh, a, 0, -1, plus.data());
                    eval(-hh, a, 0, -1, minus.data());
                } else {
                    eval(hh, a, hh, c, plus.data());
                    eval(-hh, a, -hh, c, minus.data());
                    eval(hh, a, -hh, c, pp.data());
                    eval(-hh, a, hh, c, pm.data());
                }
                for (std::size_t p = 0; p < n; ++p)
                    for (std::size_t i = 0; i < N; ++i) {
                        const std::size_t q = shh::block_index<T>(p, i, N, n);
                        const T v = a == c ? (plus[q] - 2 * ylm[q] + minus[q]) / (hh * hh)
                                           : (plus[q] + minus[q] - pp[q] - pm[q]) / (4 * hh * hh);
                        hess[shh::block_index<T>(p, 9 * i + 3 * a + c, 9 * N, n)] = v;
                        hess[shh::block_index<T>(p, 9 * i + 3 * c + a, 9 * N, n)] = v;
                    }
            }
    };
    m.to_aos = shh_block<T, ssh_ns_entry<T>>("").to_aos;
    return m;
}

// --- timing ---------------------------------------------------------------------------------

double now_ns() {
    return double(std::chrono::duration_cast<std::chrono::nanoseconds>(
                      std::chrono::steady_clock::now().time_since_epoch()).count());
}

// Only the arrays a level writes are allocated (and touched, so page faults stay out of timing).
template <typename T>
void allocate(Outputs<T>& o, std::size_t n, std::size_t per_coeff_a, int level) {
    o.a.assign(n * per_coeff_a, T(0));
    o.b.assign(level >= 1 ? 3 * n * per_coeff_a : 1, T(0));
    o.c.assign(level >= 2 ? 9 * n * per_coeff_a : 1, T(0));
}

// ns per point: median over `samples` of (time for `reps` calls on all points) / (reps * n)
template <typename T>
double time_method(const Method<T>& m, int level, const Points<T>& P, Outputs<T>& o, int samples, int threads,
                   double min_sample_ns) {
    auto run_once = [&]() {
        if (threads == 1 || m.name == "sphericart-cpp") {
            m.compute(level, P, 0, P.n, o);  // sphericart threads internally (OpenMP)
            return;
        }
#pragma omp parallel num_threads(threads)
        {
            const std::size_t t = std::size_t(omp_get_thread_num()), nt = std::size_t(omp_get_num_threads());
            // chunks start on block boundaries (16 points: a whole block for float and double)
            const std::size_t blocks = (P.n + 15) / 16;
            const std::size_t b = std::min(P.n, 16 * (blocks * t / nt)), e = std::min(P.n, 16 * (blocks * (t + 1) / nt));
            m.compute(level, P, b, e, o);
        }
    };
    run_once();  // warm-up (also first-touch of any page not yet touched)
    double t0 = now_ns();
    run_once();
    double one = std::max(now_ns() - t0, 1.0);
    int reps = std::max(1, int(min_sample_ns / one));
    std::vector<double> per_point;
    for (int s = 0; s < samples; ++s) {
        t0 = now_ns();
        for (int r = 0; r < reps; ++r) run_once();
        per_point.push_back((now_ns() - t0) / (double(reps) * double(P.n)));
    }
    std::sort(per_point.begin(), per_point.end());
    return per_point[per_point.size() / 2];
}

template <typename T>
void run_all(const char* precision, std::vector<Method<T>>& methods, const std::vector<double>& aos,
             std::size_t n_acc, const std::string& out_dir, std::size_t n_cache, double stream_bytes, int samples,
             int threads, int level_mask) {
    Points<T> acc(aos, n_acc), cache(aos, n_cache, n_acc);
    for (auto& m : methods) {
        for (int level = 0; level < 3; ++level) {
            if (!(level_mask & (1 << level))) continue;
            Outputs<T> o;
            const std::size_t per_coeff_a = m.scalars_per_point(0);  // per point, array a
            allocate(o, acc.n, per_coeff_a, level);
            m.compute(level, acc, 0, acc.n, o);
            std::vector<double> aos_out;
            m.to_aos(level, acc, o, aos_out);
            std::string path = out_dir + "/" + m.name + "-" + precision + "-" + LEVELS[level] + ".bin";
            FILE* f = std::fopen(path.c_str(), "wb");
            std::fwrite(aos_out.data(), sizeof(double), aos_out.size(), f);
            std::fclose(f);

            const double bytes = double(m.scalars_per_point(level) * sizeof(T));
            allocate(o, cache.n, per_coeff_a, level);
            double t_cache = time_method(m, level, cache, o, samples, threads, 2e7);
            std::printf("{\"method\": \"%s\", \"precision\": \"%s\", \"bands\": %d, \"level\": \"%s\", "
                        "\"regime\": \"cache\", \"ns_per_point\": %.6g, \"points\": %zu, \"bytes_per_point\": %.0f}\n",
                        m.name.c_str(), precision, L, LEVELS[level], t_cache, cache.n, bytes);
            std::fflush(stdout);
            if (stream_bytes > 0) {
                // outputs of about stream_bytes, at most 2^24 points (inputs stay below 400 MiB)
                const std::size_t n_stream =
                    std::min<std::size_t>(std::max<std::size_t>(std::size_t(stream_bytes / bytes), 1000), 1u << 24);
                Points<T> stream(aos, n_stream, n_acc);
                Outputs<T> os;
                allocate(os, n_stream, per_coeff_a, level);
                const double t_stream = time_method(m, level, stream, os, std::max(3, samples / 3), threads, 0.0);
                std::printf("{\"method\": \"%s\", \"precision\": \"%s\", \"bands\": %d, \"level\": \"%s\", "
                            "\"regime\": \"stream\", \"ns_per_point\": %.6g, \"points\": %zu, "
                            "\"bytes_per_point\": %.0f}\n",
                            m.name.c_str(), precision, L, LEVELS[level], t_stream, n_stream, bytes);
                std::fflush(stdout);
            }
        }
    }
}

// The Jacobian products of shh_products.hpp against the value kernel and the whole-Jacobian rows,
// on the same n_cache directions, one thread: ns per point, median of `samples`, each sample at least
// 20 ms. Cotangents and tangents are fixed and seedless. One JSON line per precision.
template <typename T>
void time_products(const char* precision, const std::vector<double>& aos, std::size_t n_acc, std::size_t n_cache,
                   int samples) {
    const Points<T> P(aos, n_cache, n_acc);
    const std::size_t n = P.n;
    Buffer<T> cot(n * N), tangent(3 * n), ylm(n * N), grad(n * N * 3), hess(n * N * 9), v(n), g(3 * n), h(3 * n),
        jvp(n * N);
    for (std::size_t q = 0; q < cot.size(); ++q) cot[q] = T(std::sin(0.5 + double(q)));
    for (std::size_t q = 0; q < tangent.size(); ++q) tangent[q] = T(std::cos(0.25 + double(q)));
    const T* xyz = P.xyz.data();
    const auto per_point = [&](auto&& body) {
        body();   // warm-up
        double t0 = now_ns();
        body();
        const int reps = std::max(1, int(2e7 / std::max(now_ns() - t0, 1.0)));
        std::vector<double> out;
        for (int s = 0; s < samples; ++s) {
            t0 = now_ns();
            for (int r = 0; r < reps; ++r) body();
            out.push_back((now_ns() - t0) / (double(reps) * double(n)));
        }
        std::sort(out.begin(), out.end());
        return out[out.size() / 2];
    };
    const double value = per_point([&] { shh::sh_normalized_batch<L, T>(xyz, n, ylm.data()); });
    const double grad_rows = per_point([&] { shh::sh_grad_normalized_batch<L, T>(xyz, n, ylm.data(), grad.data()); });
    const double hess_rows = per_point(
        [&] { shh::sh_hessian_normalized_batch<L, T>(xyz, n, ylm.data(), grad.data(), hess.data()); });
    const double vjp = per_point([&] { shh::sh_vjp<L, T>(xyz, n, cot.data(), g.data()); });
    const double vjp_value = per_point([&] { shh::sh_vjp<L, T>(xyz, n, cot.data(), g.data(), v.data()); });
    const double jv = per_point([&] { shh::sh_jvp<L, T>(xyz, n, tangent.data(), jvp.data()); });
    const double hvp = per_point([&] { shh::sh_hvp<L, T>(xyz, n, cot.data(), tangent.data(), h.data()); });
    const double hvp_vjp = per_point([&] { shh::sh_hvp<L, T>(xyz, n, cot.data(), tangent.data(), h.data(), g.data()); });
    std::printf("{\"products\": true, \"precision\": \"%s\", \"bands\": %d, \"points\": %zu, "
                "\"value_ns\": %.6g, \"grad_rows_ns\": %.6g, \"hessian_rows_ns\": %.6g, \"vjp_ns\": %.6g, "
                "\"vjp_value_ns\": %.6g, \"jvp_ns\": %.6g, \"hvp_ns\": %.6g, \"hvp_vjp_ns\": %.6g}\n",
                precision, L, n, value, grad_rows, hess_rows, vjp, vjp_value, jv, hvp, hvp_vjp);
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 9) {
        std::fprintf(stderr, "usage: %s points.bin n_accuracy out_dir n_cache stream_bytes samples threads levels\n",
                     argv[0]);
        return 2;
    }
    std::vector<double> aos;
    {
        FILE* f = std::fopen(argv[1], "rb");
        if (!f) { std::fprintf(stderr, "cannot open %s\n", argv[1]); return 2; }
        double v;
        while (std::fread(&v, sizeof v, 1, f) == 1) aos.push_back(v);
        std::fclose(f);
    }
    const std::size_t n_acc = std::strtoull(argv[2], nullptr, 10);
    const std::string out_dir = argv[3];
    const std::size_t n_cache = std::strtoull(argv[4], nullptr, 10);
    const double stream_bytes = std::atof(argv[5]);
    const int samples = std::atoi(argv[6]);
    const int threads = std::atoi(argv[7]);
    const int level_mask = std::atoi(argv[8]);
    omp_set_num_threads(threads);  // also sphericart's OpenMP pool

    std::vector<double> coeffs_d(CHANNELS * N);
    for (std::size_t q = 0; q < coeffs_d.size(); ++q) coeffs_d[q] = std::sin(1.0 + double(q));  // fixed, seedless
    std::vector<float> coeffs_f(coeffs_d.begin(), coeffs_d.end());

    sphericart::SphericalHarmonics<double> calc_d(L - 1);
    sphericart::SphericalHarmonics<float> calc_f(L - 1);
    std::vector<Method<double>> doubles = {shh_block<double, ssh_ns_entry<double>>("shh-ssh"),
                                           shh_batch<double>("shh-ssh-batch", false),
                                           shh_batch<double>("shh-ssh-batch-packed", true),
                                           shh_block<double, scd_ns_entry<double>>("shh-scd"),
#if BENCH_L <= 8
                                           shh_block<double, cf_ns_entry<double>>("shh-closed-form"),
#endif
                                           shh_contract<double>(coeffs_d), sphericart_cpp<double>(calc_d),
                                           finite_differences<double>()};
    std::vector<Method<float>> floats = {shh_block<float, ssh_ns_entry<float>>("shh-ssh"),
                                         shh_batch<float>("shh-ssh-batch", false),
                                         shh_batch<float>("shh-ssh-batch-packed", true),
                                         shh_contract<float>(coeffs_f), sphericart_cpp<float>(calc_f)};
    run_all<double>("double", doubles, aos, n_acc, out_dir, n_cache, stream_bytes, samples, threads, level_mask);
    run_all<float>("float", floats, aos, n_acc, out_dir, n_cache, stream_bytes, samples, threads, level_mask);
    if (threads == 1 && (level_mask & 4)) {   // with the Hessian level (hvp runs the Hessian kernels)
        time_products<double>("double", aos, n_acc, n_cache, samples);
        time_products<float>("float", aos, n_acc, n_cache, samples);
    }
    return 0;
}

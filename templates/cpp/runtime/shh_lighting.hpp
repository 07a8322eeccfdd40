// shh_lighting.hpp: SH lighting of spherical lights, summed over lights, with gradients and Hessians (shh::light_sum).
//
// The per-pair arithmetic is generated (shh_light_kernels.hpp, lighting/shh_lNN.hpp); this file drives it:
// shh::light_sum and shh::light_sum_rows sum the lights, with their RGB radiance, at receiver points.
//
// Per light (centre y, radius r) seen from a receiver x, u = y - x, d = |u| > r, w = u/d,
// rho = r^2/d^2, alpha = sqrt(1 - rho) (supplement Eqs. 1-3):
//
//   L_l^m(x) = c_l Ltilde_l(alpha) Y_l^m(w),  c_l = sqrt(4 pi/(2l+1)),
//   Ltilde_l = sqrt(pi/(2l+1)) (P_{l-1}(alpha) - P_{l+1}(alpha))            (P_{-1} := P_0),
//
// and by level its gradient and Hessian in x. The lighting kernels (namespace shh::lighting,
// derive.codegen.lighting: derived from derive.spherical_light and proved there) compute them per
// pair from w, 1/d, rho and alpha; this file forms those inputs without cancellation:
//   * d^2 - r^2 from the inputs without cancellation near the surface (gap_squared), so that
//     alpha^2 = (d^2 - r^2)/d^2 is accurate near tangency and the inside test exact in practice.
// Needs IEEE arithmetic: not -ffast-math (it would undo the error-free sums of gap_squared).
//
// Guard shells (optional, Shells<T>): a grid vertex may lie closer to a light than any receiver, or
// inside it. With shells, a pair closer than R = min(clearance_j, max(floor r, support_p)) takes the
// light as seen from distance R in the actual direction: f_l(R) Y_l^m(w(x)), the zonal factor frozen
// (the kernels' slope = 0), its gradient and Hessian those of that field (spherical_light.
// frozen_coefficient). clearance_j is the light's distance to the nearest receiver (no shaded point
// is closer), support_p the size of the largest grid cell the point is a corner of (no such cell
// resolves a falloff on a smaller scale); a point at the centre takes the direction +z.
//
// Entry points (L = 1 .. shh::lighting::detail::Kernels::max_bands, T = float or double):
//
//   template <int L, typename T, Level level, HessianForm form = HessianForm::full>
//   std::size_t light_sum(const T* points, std::size_t n_points, const T* centers, const T* radii,
//                         const T* radiance, std::size_t n_lights, const unsigned char* active,
//                         T* values, T* grads, T* hess, std::size_t* first_bad = nullptr,
//                         const Shells<T>* shells = nullptr);
//
// points (n_points, 3), centers (n_lights, 3), radii (n_lights), radiance (n_lights, 3) RGB.
// Sum over lights j of radiance[3*j + c] * L_l^m(points[p]), and its gradient / Hessian in the
// point. Outputs are overwritten (zeroed first), row-major: values (n_points, 3, L*L); grads
// (n_points, 3, L*L, 3) if level >= grad; hess if level == hessian: (n_points, 3, L*L, 9) full
// [3*a + b], (n_points, 3, L*L, 6) packed [xx, xy, xz, yy, yz, zz], (n_points, 3, L*L, 3)
// diagonal [xx, yy, zz]. Outputs a level does not compute may be nullptr. active: nullptr (every
// pair) or n_points * n_lights bytes, pair (p, j) included where active[p*n_lights + j] != 0.
// Returns the number of included pairs with |y - x| <= r (the point inside or on the light) and no
// shell around it: they are left out of the sums, and *first_bad (if not null) is set to
// p*n_lights + j of the first (left unchanged when there is none).
//
//   template <int L, typename T, Level level, HessianForm form, class Rows>
//   std::size_t light_sum_rows(... the same inputs ..., Rows& rows, std::size_t* first_bad, const Shells<T>*);
//
// hands each point's sums to rows(p, sums) instead, sums[(3*i + ... ) ] laid out as
// sums[(c * L*L + i) * Q + k], k = 0 value, 1 + a gradient, 4 + e Hessian entry e (packed or
// diagonal, as form), Q = Shape<L, T, level, form>::Q; rows.none(p) for a point without any
// included pair. A caller that keeps a reduction of the Hessians (a lighting grid) writes only that.
//
// Thread-safe: no global state; the working memory (per-point accumulators of 3 L^2 Q SIMD vectors,
// Q = 1 + 3 + 6 at most, and a batch's terms, 4 L^2 Q) is allocated per call, so a caller splits
// points over threads and calls it per range. #define SHH_MAX_BANDS N before including this header
// to parse fewer bands.
//
// Structure: per point, the included lights go in batches of up to 4 SIMD vectors of pairs (one
// pair per lane) into SoA scratch (geometry). Each vector runs the lighting kernel with a sink that
// stores its outputs as terms (Sink); combine() weights a batch's terms by the channels' radiance
// into per-lane accumulators, summed over lanes once per point. Only what level and form ask for is
// computed: the sink drops the rest, and the compiler the code that would feed it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>
#if defined(__GNUC__) || defined(__clang__)
#if defined(__SSE2__)
#include <immintrin.h>
#elif defined(__ARM_NEON) && defined(__aarch64__)
#include <arm_neon.h>
#endif
#endif

#include "shh_light_kernels.hpp"

namespace shh {

// The Hessian entries light_sum writes per coefficient: all nine (hess[9*i + 3*a + b]), the six
// distinct ones (hess[6*i + k], k = 0..5 for xx, xy, xz, yy, yz, zz), or the diagonal (hess[3*i + a]).
enum class HessianForm { full, packed, diagonal };

// Guard shells around the lights (see the top of this file). clearance: per light, > 0; support:
// per point, or nullptr (the clearance alone); floor: the smallest shell in light radii (> 1).
template <typename T>
struct Shells {
    const T* clearance = nullptr;
    const T* support = nullptr;
    T floor = T(1.25);
};

}  // namespace shh

namespace shh::detail::lighting {

// k of entry (a, b), a <= b, of a packed Hessian (xx xy xz yy yz zz)
constexpr int packed(int a, int b) { return a * (5 - a) / 2 + b; }

#if SHH_SIMD_BYTES
template <typename T>
using Lane = typename shh::detail::Lanes<T>::type;
#else
template <typename T>
using Lane = T;
#endif

template <class V, typename T>
SHH_ALWAYS_INLINE inline V load(const T* src) {
    V v;
    std::memcpy(&v, src, sizeof(V));
    return v;
}

// n T's of heap memory on whole cache lines: a SIMD load or store never splits a line (malloc's
// 16-byte alignment made the batch loops 1.5x slower, depending on the allocation pattern).
template <typename T>
class CacheLines {
  public:
    explicit CacheLines(std::size_t n) : p_(static_cast<T*>(::operator new[](n * sizeof(T), std::align_val_t(64)))) {}
    ~CacheLines() { ::operator delete[](p_, std::align_val_t(64)); }
    CacheLines(const CacheLines&) = delete;
    CacheLines& operator=(const CacheLines&) = delete;
    T* get() const { return p_; }

  private:
    T* p_;
};

// Calls body(integral_constant<size_t, k>) for k = 0 .. K-1.
template <class Body, std::size_t... k>
SHH_ALWAYS_INLINE inline void each_index(std::index_sequence<k...>, Body&& body) {
    (body(std::integral_constant<std::size_t, k>{}), ...);
}

// d^2 - r^2 = |y - x|^2 - r^2 without cancellation near the surface: every difference, square
// and partial sum is split into its rounded value and its exact error (TwoSum, FMA), the errors
// summed at the end (Ogita, Rump and Oishi's Sum2): as accurate as the naive sum in twice the
// precision, so alpha^2 = (d^2 - r^2)/d^2 keeps its relative accuracy down to a gap of ~eps^2.
template <typename T>
inline T gap_squared(const T* x, const T* y, T r) {
    T sum = T(0), err = T(0);
    const auto add = [&](T v) {  // TwoSum(sum, v)
        const T s = sum + v, bv = s - sum;
        err += (sum - (s - bv)) + (v - bv);
        sum = s;
    };
    for (int a = 0; a < 3; ++a) {
        const T u = y[a] - x[a], bu = u - y[a];
        const T lo = (y[a] - (u - bu)) + (-x[a] - bu);  // y - x = u + lo exactly
        const T sq = u * u;
        err += std::fma(u, u, -sq) + lo * (T(2) * u + lo);
        add(sq);
    }
    const T r2 = r * r;
    err -= std::fma(r, r, -r2);
    add(-r2);
    return sum + err;
}

// The shape of the work for L, T, level, form: Q accumulated outputs per harmonic and channel
// (value, gradient, Hessian entries), batches of G SIMD vectors of W pairs.
template <int L, typename T, Level level, HessianForm form>
struct Shape {
    static constexpr bool grad = level != Level::value, hess = level == Level::hessian;
    static constexpr std::size_t W = sizeof(Lane<T>) / sizeof(T), N = std::size_t(L) * L;
    static constexpr std::size_t E = form == HessianForm::diagonal ? 3 : 6;  // Hessian entries accumulated
    static constexpr std::size_t Q = 1 + (grad ? 3 : 0) + (hess ? E : 0);
    static constexpr std::size_t NQ = N * Q;
    // SIMD vectors per batch: combine() reads and writes the accumulators once per G vectors and
    // keeps 3 G channel weights in registers. Measured on one AVX-512 machine (L = 4, 8, 16): G = 4
    // is within 5% of the best of 1, 2, 4, 8 everywhere; 8 loses 25% on L = 16 Hessians (terms
    // beyond L2), 2 up to 15% on values.
    static constexpr std::size_t G = 4;
    static constexpr std::size_t capacity = G * W;
};

// Up to `capacity` included pairs of one point, SoA.
template <typename T, std::size_t capacity>
struct Batch {
    // from the light loop: u = y - x (the direction), s = |u|^2, and the zonal factor's distance^2
    // sz, sz - r^2 (qz), r^2 and slope (1, or 0 in a shell)
    alignas(64) T ux[capacity], uy[capacity], uz[capacity], s[capacity], sz[capacity], qz[capacity], r2[capacity],
        slope[capacity], rgb[3][capacity];
    // from geometry(): w = u/d, 1/d, rho = r^2/sz, alpha
    alignas(64) T wx[capacity], wy[capacity], wz[capacity], inv_d[capacity], rho[capacity], alpha[capacity];
};

// sqrt of every lane (all > 0 here): the target's vector instruction for V's width where it has
// one (GCC's vector types have no sqrt, and a loop of std::sqrt stays scalar unless errno is off),
// else lane by lane.
template <typename T, class V>
SHH_ALWAYS_INLINE inline V sqrt_lanes(V v) {
    constexpr bool is_double = std::is_same_v<T, double>;
    if constexpr (std::is_same_v<V, T>) {
        return std::sqrt(v);
    }
#if defined(__AVX512F__)
    else if constexpr (sizeof(V) == 64) {  // maskz: the plain form trips GCC's -Wmaybe-uninitialized
        if constexpr (is_double) return V(_mm512_maskz_sqrt_pd(__mmask8(0xFF), __m512d(v)));
        else return V(_mm512_maskz_sqrt_ps(__mmask16(0xFFFF), __m512(v)));
    }
#endif
#if defined(__AVX__)
    else if constexpr (sizeof(V) == 32) {
        if constexpr (is_double) return V(_mm256_sqrt_pd(__m256d(v)));
        else return V(_mm256_sqrt_ps(__m256(v)));
    }
#endif
#if defined(__SSE2__)
    else if constexpr (sizeof(V) == 16) {
        if constexpr (is_double) return V(_mm_sqrt_pd(__m128d(v)));
        else return V(_mm_sqrt_ps(__m128(v)));
    }
#elif defined(__ARM_NEON) && defined(__aarch64__)
    else if constexpr (sizeof(V) == 16) {
        if constexpr (is_double) return V(vsqrtq_f64(float64x2_t(v)));
        else return V(vsqrtq_f32(float32x4_t(v)));
    }
#endif
    else {
        for (std::size_t k = 0; k < sizeof(V) / sizeof(T); ++k) v[k] = std::sqrt(v[k]);
        return v;
    }
}

// The kernels' inputs of pairs [0, n), n a multiple of W, one SIMD vector at a time.
template <typename T, class V, std::size_t capacity>
inline void geometry(Batch<T, capacity>& b, std::size_t n) {
    constexpr std::size_t W = sizeof(V) / sizeof(T);
    const V one = V{} + T(1);
    for (std::size_t j = 0; j < n; j += W) {
        const V inv_d = sqrt_lanes<T>(one / load<V>(b.s + j));
        const V inv_sz = one / load<V>(b.sz + j);
        const V out[] = {load<V>(b.ux + j) * inv_d, load<V>(b.uy + j) * inv_d, load<V>(b.uz + j) * inv_d, inv_d,
                         load<V>(b.r2 + j) * inv_sz, sqrt_lanes<T>(load<V>(b.qz + j) * inv_sz)};  // Eq. (2)
        T* const to[] = {b.wx, b.wy, b.wz, b.inv_d, b.rho, b.alpha};
        for (std::size_t k = 0; k < 6; ++k) std::memcpy(to[k] + j, &out[k], sizeof(V));
    }
}

// The kernel's sink for the SIMD vector g of a batch: output q = i*Q + k of harmonic i (k = 0:
// value, 1 + a: gradient, 4 + e: Hessian entry e, packed or diagonal) of each of its pairs is
// stored at terms[(q*G + g)*W + lane]. Only stores: the channels are weighted and summed over the
// batch by combine().
template <int L, typename T, class V, Level level, HessianForm form>
struct Sink {
    using Sh = Shape<L, T, level, form>;
    T* terms;  // terms + g*W

    SHH_ALWAYS_INLINE void put(int i, int k, V term) const {
        std::memcpy(terms + (std::size_t(i) * Sh::Q + k) * Sh::G * Sh::W, &term, sizeof(V));
    }
    template <class U>
    SHH_ALWAYS_INLINE void y(int i, U v) {
        put(i, 0, V{} + v);  // v may be a constant
    }
    template <class U>
    SHH_ALWAYS_INLINE void g(int i, int a, U v) {
        if constexpr (Sh::grad) put(i, 1 + a, V{} + v);
    }
    template <class U>
    SHH_ALWAYS_INLINE void h(int i, int a, int b, U v) {
        if constexpr (Sh::hess) {
            if constexpr (form == HessianForm::diagonal) {
                if (a != b) return;  // dropped: the kernel's off-diagonal terms become dead code
                put(i, 1 + 3 + a, V{} + v);
            } else {
                put(i, 1 + 3 + packed(a, b), V{} + v);
            }
        }
    }
};

// The terms of SIMD vector g of a batch. Not inlined into the loop over vectors, where the
// compiler might hold loop-invariant memory in registers (thousands of them, spilled).
template <int L, typename T, class V, Level level, HessianForm form, std::size_t capacity>
#if defined(__GNUC__) || defined(__clang__)
__attribute__((noinline))
#endif
void run_vector(const Batch<T, capacity>& b, std::size_t g, T* terms) {
    constexpr std::size_t W = Shape<L, T, level, form>::W;
    Sink<L, T, V, level, form> s{terms + g * W};
    const std::size_t at = g * W;
    shh::lighting::detail::Kernels::run<L, T, level>(load<V>(b.wx + at), load<V>(b.wy + at), load<V>(b.wz + at),
                                                     load<V>(b.inv_d + at), load<V>(b.rho + at), load<V>(b.alpha + at),
                                                     load<V>(b.slope + at), s);
}

// acc[(3*q + c)*W + lane] += sum over the batch's vectors g of rgb_c * term q: each term is read
// once, each accumulator read and written once per batch (the three channels side by side: at
// a stride of NQ*W they would alias in the cache).
template <int L, typename T, class V, Level level, HessianForm form, std::size_t capacity>
inline void combine(const Batch<T, capacity>& b, std::size_t groups, const T* SHH_RESTRICT terms, T* SHH_RESTRICT acc) {
    using Sh = Shape<L, T, level, form>;
    constexpr std::size_t W = Sh::W, G = Sh::G, NQ = Sh::NQ;
    V rgb[3][G];  // unrolled over g below, so that these stay in registers
    for (std::size_t c = 0; c < 3; ++c)
        for (std::size_t g = 0; g < G; ++g) rgb[c][g] = g < groups ? load<V>(b.rgb[c] + g * W) : V{};
    for (std::size_t q = 0; q < NQ; ++q) {
        T* at = acc + 3 * q * W;
        V red = load<V>(at), green = load<V>(at + W), blue = load<V>(at + 2 * W);
        each_index(std::make_index_sequence<G>{}, [&](auto vector) {
            constexpr std::size_t g = decltype(vector)::value;
            if (g >= groups) return;
            const V t = load<V>(terms + (q * G + g) * W);
            red += rgb[0][g] * t, green += rgb[1][g] * t, blue += rgb[2][g] * t;
        });
        std::memcpy(at, &red, sizeof(V));
        std::memcpy(at + W, &green, sizeof(V));
        std::memcpy(at + 2 * W, &blue, sizeof(V));
    }
}

// Runs the pairs [0, n) of a batch into the accumulators; lanes past n are padding of weight 0.
template <int L, typename T, class V, Level level, HessianForm form, std::size_t capacity>
inline void run_batch(Batch<T, capacity>& b, std::size_t n, T* terms, T* acc) {
    constexpr std::size_t W = Shape<L, T, level, form>::W;
    for (std::size_t j = n; j % W; ++j) {  // a harmless pair (alpha = 1/2) that adds nothing
        b.ux[j] = b.uy[j] = T(0), b.uz[j] = T(1), b.s[j] = b.sz[j] = T(1), b.qz[j] = T(0.25), b.r2[j] = T(0.75);
        b.slope[j] = T(1), b.rgb[0][j] = b.rgb[1][j] = b.rgb[2][j] = T(0);
    }
    const std::size_t groups = (n + W - 1) / W;
    geometry<T, V>(b, groups * W);
    for (std::size_t g = 0; g < groups; ++g) run_vector<L, T, V, level, form>(b, g, terms);
    combine<L, T, V, level, form>(b, groups, terms, acc);
}

// The rows of light_sum: values, gradients and Hessians (full, packed or diagonal) per point.
template <int L, typename T, Level level, HessianForm form>
struct ArrayRows {
    using Sh = Shape<L, T, level, form>;
    static constexpr std::size_t N = Sh::N, Q = Sh::Q, HE = form == HessianForm::full ? 9 : Sh::E;
    T *values, *grads, *hess;

    void none(std::size_t) const {}  // zeroed beforehand
    void operator()(std::size_t p, const T* sums) const {
        for (std::size_t c = 0; c < 3; ++c)
            for (std::size_t i = 0; i < N; ++i) {
                const T* sum = sums + (c * N + i) * Q;
                const std::size_t row = (p * 3 + c) * N + i;
                values[row] = sum[0];
                if constexpr (Sh::grad)
                    for (std::size_t a = 0; a < 3; ++a) grads[row * 3 + a] = sum[1 + a];
                if constexpr (Sh::hess) {
                    T* out = hess + row * HE;
                    if constexpr (form == HessianForm::full) {
                        for (int a = 0; a < 3; ++a)
                            for (int e = 0; e < 3; ++e) out[3 * a + e] = sum[4 + packed(a < e ? a : e, a < e ? e : a)];
                    } else {
                        for (std::size_t e = 0; e < Sh::E; ++e) out[e] = sum[4 + e];
                    }
                }
            }
    }
};

}  // namespace shh::detail::lighting

namespace shh {

template <int L, typename T, Level level, HessianForm form, class Rows>
std::size_t light_sum_rows(const T* points, std::size_t n_points, const T* centers, const T* radii, const T* radiance,
                           std::size_t n_lights, const unsigned char* active, Rows& rows,
                           std::size_t* first_bad = nullptr, const Shells<T>* shells = nullptr) {
    static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "shh: T must be float or double");
    using namespace detail::lighting;
    using V = Lane<T>;
    using Sh = Shape<L, T, level, form>;
    constexpr std::size_t W = Sh::W, N = Sh::N, Q = Sh::Q, NQ = Sh::NQ;
    if (n_points == 0) return 0;
    const CacheLines<T> acc(3 * NQ * W), terms(NQ * Sh::G * W);
    const std::unique_ptr<Batch<T, Sh::capacity>> batch(new Batch<T, Sh::capacity>);  // over-aligned: aligned new
    Batch<T, Sh::capacity>& b = *batch;
    std::unique_ptr<T[]> sums(new T[3 * NQ]);
    const T inf = std::numeric_limits<T>::infinity();
    std::size_t bad = 0;
    for (std::size_t p = 0; p < n_points; ++p) {
        const T* x = points + 3 * p;
        const T support = shells && shells->support ? shells->support[p] : inf;
        bool started = false;
        std::size_t n = 0;
        const auto flush = [&] {
            if (!started) std::memset(acc.get(), 0, sizeof(T) * 3 * NQ * W), started = true;
            run_batch<L, T, V, level, form>(b, n, terms.get(), acc.get());
            n = 0;
        };
        for (std::size_t j = 0; j < n_lights; ++j) {
            if (active && !active[p * n_lights + j]) continue;
            const T* y = centers + 3 * j;
            const T r = radii[j];
            T ux = y[0] - x[0], uy = y[1] - x[1], uz = y[2] - x[2];
            T s = ux * ux + uy * uy + uz * uz;
            const T r2 = r * r;
            T sz = s, qz, slope = T(1);
            const T shell = shells ? std::min(shells->clearance[j], std::max(shells->floor * r, support)) : T(0);
            if (s < shell * shell) {  // in the shell: the zonal factor at distance `shell`
                sz = shell * shell, qz = sz - r2, slope = T(0);
                if (s == T(0)) ux = uy = T(0), uz = shell, s = sz;  // at the centre: the direction +z
            } else {
                qz = s - r2;
                if (qz < T(0.5) * s) qz = gap_squared(x, y, r);  // near the light: without cancellation
                if (!(qz > T(0))) {                               // inside or on the light (or NaN input)
                    if (bad++ == 0 && first_bad) *first_bad = p * n_lights + j;
                    continue;
                }
            }
            b.ux[n] = ux, b.uy[n] = uy, b.uz[n] = uz, b.s[n] = s, b.sz[n] = sz, b.qz[n] = qz, b.r2[n] = r2;
            b.slope[n] = slope;
            for (int c = 0; c < 3; ++c) b.rgb[c][n] = radiance[3 * j + c];
            if (++n == Sh::capacity) flush();
        }
        if (n) flush();
        if (!started) {
            rows.none(p);
            continue;
        }
        // sum the lanes: sums[(c * N + i) * Q + k]
        for (std::size_t c = 0; c < 3; ++c)
            for (std::size_t i = 0; i < N; ++i)
                for (std::size_t k = 0; k < Q; ++k) {
                    const T* a = acc.get() + (3 * (i * Q + k) + c) * W;
                    T sum = T(0);
                    for (std::size_t lane = 0; lane < W; ++lane) sum += a[lane];
                    sums[(c * N + i) * Q + k] = sum;
                }
        rows(p, sums.get());
    }
    return bad;
}

template <int L, typename T, Level level, HessianForm form = HessianForm::full>
std::size_t light_sum(const T* points, std::size_t n_points, const T* centers, const T* radii,
                      const T* radiance, std::size_t n_lights, const unsigned char* active,
                      T* values, T* grads, T* hess, std::size_t* first_bad = nullptr,
                      const Shells<T>* shells = nullptr) {
    using Rows = detail::lighting::ArrayRows<L, T, level, form>;
    constexpr std::size_t N = Rows::N;
    std::memset(values, 0, sizeof(T) * n_points * 3 * N);
    if constexpr (level != Level::value) std::memset(grads, 0, sizeof(T) * n_points * 3 * N * 3);
    if constexpr (level == Level::hessian) std::memset(hess, 0, sizeof(T) * n_points * 3 * N * Rows::HE);
    if (n_lights == 0) return 0;
    Rows rows{values, grads, hess};
    return light_sum_rows<L, T, level, form>(points, n_points, centers, radii, radiance, n_lights, active, rows,
                                             first_bad, shells);
}

}  // namespace shh

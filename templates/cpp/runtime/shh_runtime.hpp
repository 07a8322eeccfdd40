// shh_runtime.hpp: what every method's entry points share (SIMD lanes, block layout, sinks, normaliser, drivers).
//
// Layout per point: ylm[i], grad[3*i + a], hess[9*i + 3*a + b] (full symmetric 3x3; *_packed: hess[6*i + k],
// k = 0..5 for xx xy xz yy yz zz), a, b in {x, y, z};
// derivatives are those of Y(v/|v|). Plain kernels need unit vectors; *_normalized kernels take any.
//
// The same for every method and band count: copied as it is from templates/cpp/runtime/shh_runtime.hpp
// by derive.codegen (the rule in derive/codegen/sh_kernels.py); edit it there. The methods' headers
// (shh_entries.hpp) define the degree blocks and name their entry points. Included by every band
// file; it compiles alone, but declares no kernel.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <type_traits>
#include <utility>
#if defined(__AVX512F__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#endif

#ifndef SHH_ALWAYS_INLINE
#if defined(__GNUC__) || defined(__clang__)
#define SHH_ALWAYS_INLINE __attribute__((always_inline))
#define SHH_RESTRICT __restrict__
#else
#define SHH_ALWAYS_INLINE
#define SHH_RESTRICT
#endif
#endif
// How a kernel's degree blocks join it. By default every block is inlined: one straight-line
// kernel, the fastest. -DSHH_OUTLINE_FROM_LEVEL=2 compiles each degree block of the Hessian kernels
// as a function of its own (1: gradient kernels too, 0: every kernel). GCC's -O2/-O3 time grows
// much faster than linearly with the length of a function: the L = 16 Hessian kernels (double,
// full and packed) compile in about 40 s at -O3 when outlined and ran over 12 minutes inlined.
// Outlined blocks compute the same expressions, but where the target has FMA the compiler may fuse
// multiply-adds differently across a call, so results can move in the last bits (paper_checks/bench:
// the L = 16 Hessians' RMS error against mpmath moved by under 0.1%). It costs a call and the
// recurrence state's trip through memory per degree; the L = 16 Hessians still ran faster outlined
// (2,186 ns a point against 3,181 inlined, in consecutive bench runs).
#ifndef SHH_OUTLINE_FROM_LEVEL
#define SHH_OUTLINE_FROM_LEVEL 3
#endif
#if defined(__GNUC__) || defined(__clang__)
#define SHH_NOINLINE __attribute__((noinline))
#else
#define SHH_NOINLINE
#endif
#if SHH_OUTLINE_FROM_LEVEL <= 0
#define SHH_DEGREE_value SHH_NOINLINE
#else
#define SHH_DEGREE_value SHH_ALWAYS_INLINE
#endif
#if SHH_OUTLINE_FROM_LEVEL <= 1
#define SHH_DEGREE_grad SHH_NOINLINE
#else
#define SHH_DEGREE_grad SHH_ALWAYS_INLINE
#endif
#if SHH_OUTLINE_FROM_LEVEL <= 2
#define SHH_DEGREE_hessian SHH_NOINLINE
#else
#define SHH_DEGREE_hessian SHH_ALWAYS_INLINE
#endif
// SIMD width in bytes for the SoA loops (GCC/clang vector extensions; 0: scalar loops only).
// Override with -DSHH_SIMD_BYTES=0, 16, 32 or 64.
#ifndef SHH_SIMD_BYTES
#if !(defined(__GNUC__) || defined(__clang__))
#define SHH_SIMD_BYTES 0
#elif defined(__AVX512F__)
#define SHH_SIMD_BYTES 64
#elif defined(__AVX__)
#define SHH_SIMD_BYTES 32
#elif defined(__SSE2__) || defined(__ARM_NEON)
#define SHH_SIMD_BYTES 16
#else
#define SHH_SIMD_BYTES 0
#endif
#endif
#if defined(__clang__)
#define SHH_VECTORIZE_LOOP _Pragma("clang loop vectorize(assume_safety)")
#elif defined(__GNUC__)
#define SHH_VECTORIZE_LOOP _Pragma("GCC ivdep")
#else
#define SHH_VECTORIZE_LOOP
#endif

namespace shh {

// What an entry point computes: values (sh*), with gradients (sh_grad*), with Hessians (sh_hessian*).
enum class Level { value, grad, hessian };

// How Hessians are laid out per harmonic i: full (hess[9*i + 3*a + b], both triangles) or packed
// (the six distinct entries, hess[6*i + k], k = 0..5 for xx, xy, xz, yy, yz, zz).
enum class Hessians { full = 9, packed = 6 };

}  // namespace shh

namespace shh::detail {

// Tags that select a degree block by overload: degree l, scalar type T (the literals are typed
// for it), level.
template <int l>
struct Degree {};
template <typename T>
struct Scalar {};
template <Level>
struct At {};

template <typename T>
constexpr bool generated = false;  // a dependent false: the static_asserts fire only if instantiated

// A sink may act after each degree block (the AoS sink moves the degree's outputs into the
// rows); by default it does nothing.
template <class Out, int l>
SHH_ALWAYS_INLINE inline void degree_end(Out&, Degree<l>) {}

// Runs the blocks of degrees l = 0 .. L-1 in order on one state r (the recurrence terms that
// later degrees read). Each method's blocks are found by argument-dependent lookup through the
// type of r, which lives in the method's namespace.
template <typename T, Level level, class V, class S, class Out, int... l>
SHH_ALWAYS_INLINE inline void run_degrees(std::integer_sequence<int, l...>, V x, V y, V z, S& r, Out& out) {
    ((degree(Degree<l>{}, Scalar<T>{}, At<level>{}, x, y, z, r, out), degree_end(out, Degree<l>{})), ...);
}

// V = T (one point) or Lanes<T>::type (SHH_SIMD_BYTES / sizeof(T) consecutive points).
#if SHH_SIMD_BYTES
template <typename T>
struct Lanes;
template <>
struct Lanes<double> {
    typedef double type __attribute__((vector_size(SHH_SIMD_BYTES)));
};
template <>
struct Lanes<float> {
    typedef float type __attribute__((vector_size(SHH_SIMD_BYTES)));
};
#endif

template <class V, typename T>
SHH_ALWAYS_INLINE inline V load(const T* src) {
    V v;
    std::memcpy(&v, src, sizeof(V));
    return v;
}

// Stores v (a V, or a scalar T broadcast to every lane) at dst[0 .. lanes).
template <class V, typename T, class U>
SHH_ALWAYS_INLINE inline void put(T* dst, U v) {
    if constexpr (std::is_same_v<U, V>) {
        std::memcpy(dst, &v, sizeof(V));
    } else {
        const V b = V{} + T(v);
        std::memcpy(dst, &b, sizeof(V));
    }
}

// The blocked layout of the *_block entry points: points in blocks of block_size<T> (one cache
// line of T per output), the last block shorter if n is not a multiple; an array with Q outputs
// per point holds block k at k * B * Q and, inside a block of b points, output q of its point j
// at q * b + j. Every store is then a whole vector into consecutive memory (a stride-n SoA layout
// instead makes hundreds of streams that alias in the cache: 3x slower at L = 8 on 1,000 points).
template <typename T>
constexpr std::size_t block_size = 64 / sizeof(T);

// Calls body(p, lanes, b) for p over [0, n): lanes is a T or a SIMD vector of T (points
// p .. p + lanes - 1, all in one block of b points); whole blocks first, then the short one.
template <typename T, bool Simd, class Body>
SHH_ALWAYS_INLINE inline void by_blocks(std::size_t n, Body&& body) {
    constexpr std::size_t B = block_size<T>;
    std::size_t p = 0;
    for (; p + B <= n; p += B) {
#if SHH_SIMD_BYTES
        if constexpr (Simd) {
            constexpr std::size_t W = SHH_SIMD_BYTES / sizeof(T);
            static_assert(B % W == 0, "shh: SHH_SIMD_BYTES must divide 64");
            for (std::size_t j = 0; j < B; j += W) body(p + j, typename Lanes<T>::type{}, B);
            continue;
        }
#endif
        SHH_VECTORIZE_LOOP
        for (std::size_t j = 0; j < B; ++j) body(p + j, T{}, B);
    }
    const std::size_t short_block = n - p;
    for (std::size_t j = 0; j < short_block; ++j) body(p + j, T{}, short_block);
}

// Offset of point p's first output in a blocked array with Q outputs per point.
template <typename T>
SHH_ALWAYS_INLINE constexpr std::size_t block_offset(std::size_t p, std::size_t Q) {
    return (p / block_size<T>) * block_size<T> * Q + p % block_size<T>;
}

// k of entry (a, b), a <= b, of a packed Hessian (xx xy xz yy yz zz)
SHH_ALWAYS_INLINE constexpr int packed_index(int a, int b) { return a * (5 - a) / 2 + b; }

// Sink that stores output q of a point at base[q * stride]; the derivatives are scaled by
// 1/|v| and 1/|v|^2 for the normalising entry points (exactly 1 otherwise, which folds away).
// The kernels hand each Hessian entry over once, with a <= b.
template <typename T, class V = T, Hessians hs = Hessians::full>
struct Store {
    T* ylm;
    T* grad;
    T* hess;
    std::size_t stride;
    V grad_scale;
    V hess_scale;
    template <class U>
    SHH_ALWAYS_INLINE void y(int i, U v) const {
        put<V, T>(ylm + std::size_t(i) * stride, v);
    }
    template <class U>
    SHH_ALWAYS_INLINE void g(int i, int a, U v) const {
        put<V, T>(grad + std::size_t(3 * i + a) * stride, V(v * grad_scale));
    }
    template <class U>
    SHH_ALWAYS_INLINE void h(int i, int a, int b, U v) const {
        const V s = v * hess_scale;
        if constexpr (hs == Hessians::packed) {
            put<V, T>(hess + std::size_t(6 * i + packed_index(a, b)) * stride, s);
        } else {
            put<V, T>(hess + std::size_t(9 * i + 3 * a + b) * stride, s);
            if (a != b) put<V, T>(hess + std::size_t(9 * i + 3 * b + a) * stride, s);
        }
    }
};

// Sink that accumulates sum_i coeffs[c*N + i] * (output i) for C channels, in registers.
template <int N, int C, typename T, class V = T>
struct Contract {
    const T* coeffs;
    V sum_f[C] = {};
    V sum_g[3 * C] = {};
    V sum_h[6 * C] = {};  // xx xy xz yy yz zz
    template <class U>
    SHH_ALWAYS_INLINE void y(int i, U v) {
        for (int c = 0; c < C; ++c) sum_f[c] += coeffs[c * N + i] * v;
    }
    template <class U>
    SHH_ALWAYS_INLINE void g(int i, int a, U v) {
        for (int c = 0; c < C; ++c) sum_g[3 * c + a] += coeffs[c * N + i] * v;
    }
    template <class U>
    SHH_ALWAYS_INLINE void h(int i, int a, int b, U v) {
        const int k = packed_index(a, b);
        for (int c = 0; c < C; ++c) sum_h[6 * c + k] += coeffs[c * N + i] * v;
    }
    // f[c*stride], grad[(3c + a)*stride], hess[(W*c + e)*stride] (W = 9 full, e = 3a + b; W = 6
    // packed, e = k); null pointers are skipped
    template <Hessians hs = Hessians::full>
    SHH_ALWAYS_INLINE void write(T* fo, T* go, T* ho, std::size_t stride, V grad_scale, V hess_scale) const {
        constexpr int W = int(hs);
        constexpr int pair[9] = {0, 1, 2, 1, 3, 4, 2, 4, 5};
        for (int c = 0; c < C; ++c) {
            put<V, T>(fo + std::size_t(c) * stride, sum_f[c]);
            if (go)
                for (int a = 0; a < 3; ++a)
                    put<V, T>(go + std::size_t(3 * c + a) * stride, V(sum_g[3 * c + a] * grad_scale));
            if (ho)
                for (int e = 0; e < W; ++e)
                    put<V, T>(ho + std::size_t(W * c + e) * stride,
                              V(sum_h[6 * c + (W == 9 ? pair[e] : e)] * hess_scale));
        }
    }
};

// v / |v| and 1 / |v| for any finite non-zero v, with no division and no sqrt (both are slow
// on SIMD vectors and sqrt does not vectorise without -fno-math-errno): v is scaled by the power
// of two that brings max |v_a| into [1, 2) (exact), then 1/|w| comes from Newton's iteration
// for the inverse square root of q = |w|^2 in [1, 12). The direction is right for every finite
// non-zero v, subnormal or huge; only 1/|v| can overflow (below about 1e-308 in double).
template <class V>
struct Unit {
    V x, y, z, inv_r;
    V q;  // |w|^2 after scaling: in [1, 12) exactly when v was finite and non-zero
};

template <class V>
struct IntOf;  // the unsigned integer type (or vector) of V's size, for the exponent bits
template <>
struct IntOf<double> {
    using type = std::uint64_t;
};
template <>
struct IntOf<float> {
    using type = std::uint32_t;
};
#if SHH_SIMD_BYTES
template <>
struct IntOf<Lanes<double>::type> {
    typedef std::uint64_t type __attribute__((vector_size(SHH_SIMD_BYTES)));
};
template <>
struct IntOf<Lanes<float>::type> {
    typedef std::uint32_t type __attribute__((vector_size(SHH_SIMD_BYTES)));
};
#endif

// 2^-e for s = m 2^e, m in [1, 2), s normal and below 2^(max exponent - 1): exponent bits only.
template <typename T, class V>
SHH_ALWAYS_INLINE inline V power_of_two_reciprocal(V s) {
    using I = typename IntOf<V>::type;
    using U = std::conditional_t<sizeof(T) == 8, std::uint64_t, std::uint32_t>;
    constexpr U exponent_mask = sizeof(T) == 8 ? U(0x7FF0000000000000ull) : U(0x7F800000u);
    constexpr U twice_bias = sizeof(T) == 8 ? U(0x7FE0000000000000ull) : U(0x7F000000u);
    I bits;
    std::memcpy(&bits, &s, sizeof(V));
    bits = (I{} + twice_bias) - (bits & exponent_mask);
    V r;
    std::memcpy(&r, &bits, sizeof(V));
    return r;
}

template <typename T, class V>
SHH_ALWAYS_INLINE inline Unit<V> to_unit(V x, V y, V z) {
    const V zero{};
    const V ax = x < zero ? -x : x, ay = y < zero ? -y : y, az = z < zero ? -z : z;
    V s = ax > ay ? ax : ay;
    s = s > az ? s : az;
    // subnormal or huge maxima are first brought into the normal range (also a power of two)
    constexpr T tiny = sizeof(T) == 8 ? T(0x1p-900) : T(0x1p-100);
    constexpr T huge = sizeof(T) == 8 ? T(0x1p900) : T(0x1p100);
    constexpr T up = sizeof(T) == 8 ? T(0x1p600) : T(0x1p60);
    constexpr T down = sizeof(T) == 8 ? T(0x1p-600) : T(0x1p-60);
    const V pre = s < tiny ? zero + up : (s > huge ? zero + down : zero + T(1));
    const V p2 = power_of_two_reciprocal<T>(V(s * pre));
    const V wx = x * pre * p2, wy = y * pre * p2, wz = z * pre * p2;
    const V q = wx * wx + wy * wy + wz * wz;  // in [1, 12)
    // least-squares quadratic start for 1/sqrt(q) on [1, 12] (relative error < 0.23), then five
    // Newton steps (the error squares: 7e-2, 7e-3, 8e-5, 9e-9, rounding)
    V u;
#if SHH_SIMD_BYTES == 64 && defined(__AVX512F__)
    // AVX-512's 14-bit estimate needs two Newton steps for double, one for float
    if constexpr (std::is_same_v<V, Lanes<double>::type>) {
        u = V(_mm512_maskz_rsqrt14_pd(__mmask8(0xFF), __m512d(q)));
        for (int step = 0; step < 2; ++step) u = u * (T(1.5) - T(0.5) * q * u * u);
    } else if constexpr (std::is_same_v<V, Lanes<float>::type>) {
        u = V(_mm512_maskz_rsqrt14_ps(__mmask16(0xFFFF), __m512(q)));
        u = u * (T(1.5) - T(0.5) * q * u * u);
    } else
#endif
    {
        u = T(0.876125) + q * (T(-0.106505) + q * T(0.004961));
        for (int step = 0; step < 5; ++step) u = u * (T(1.5) - T(0.5) * q * u * u);
    }
    return {wx * u, wy * u, wz * u, u * p2 * pre, q};
}

// Whether any lane's input was zero, NaN or Inf (Unit::q outside [1, 12)), accumulated without
// leaving the vector registers; the exact rows are found by a second pass only if so.
template <typename T>
struct AnyInvalid {
    T scalar = T(0);
#if SHH_SIMD_BYTES
    typename Lanes<T>::type lanes{};
#endif
    template <class V>
    SHH_ALWAYS_INLINE void add(V q) {
        if constexpr (std::is_same_v<V, T>) {
            scalar += (q >= T(1) && q < T(12)) ? T(0) : T(1);
        }
#if SHH_SIMD_BYTES
        else {
            const V zero{};
            lanes += ((q >= T(1)) & (q < T(12))) ? zero : zero + T(1);
        }
#endif
    }
    bool any() const {
        T total = scalar;
#if SHH_SIMD_BYTES
        for (std::size_t j = 0; j < SHH_SIMD_BYTES / sizeof(T); ++j) total += lanes[j];
#endif
        return total > T(0);
    }
};

template <typename T>
SHH_ALWAYS_INLINE inline bool valid(T x, T y, T z) {
    return std::isfinite(x) && std::isfinite(y) && std::isfinite(z) && (x != T(0) || y != T(0) || z != T(0));
}

template <typename T>
inline void fill_nan(T* out, std::size_t count, std::size_t stride) {
    if (!out) return;
    for (std::size_t q = 0; q < count; ++q) out[q * stride] = std::numeric_limits<T>::quiet_NaN();
}

// Second pass of the normalising block loops, run only when the first counted invalid rows:
// those rows get NaN everywhere.
template <typename T>
inline void fill_nan_blocked(T* out, std::size_t p, std::size_t n, std::size_t Q) {
    if (!out) return;
    const std::size_t start = p - p % block_size<T>;
    const std::size_t b = start + block_size<T> <= n ? block_size<T> : n - start;
    for (std::size_t q = 0; q < Q; ++q) out[block_offset<T>(p, Q) + q * b] = std::numeric_limits<T>::quiet_NaN();
}

template <typename T>
inline std::size_t poison_invalid_blocked(const T* x, const T* y, const T* z, std::size_t n, T* a, std::size_t na,
                                          T* b, std::size_t nb, T* c, std::size_t nc) {
    std::size_t bad = 0;
    for (std::size_t p = 0; p < n; ++p) {
        if (valid(x[p], y[p], z[p])) continue;
        ++bad;
        fill_nan_blocked(a, p, n, na);
        fill_nan_blocked(b, p, n, nb);
        fill_nan_blocked(c, p, n, nc);
    }
    return bad;
}

// base + k, or nullptr for an output the level does not compute (no arithmetic on nullptr).
template <bool wanted, typename T>
SHH_ALWAYS_INLINE inline T* offset(T* base, std::size_t k) {
    if constexpr (wanted) {
        return base + k;
    } else {
        (void)base, (void)k;
        return nullptr;
    }
}

// --- the entry points, for any method: K is a method's kernels (shh_entries.hpp), which
// provide K::simd and K::run<L, T, level>(x, y, z, sink). Outputs that a level does not
// compute are nullptr. ---------------------------------------------------------------

// Outputs per point of each array: L*L values, 3*L*L gradients, 9*L*L or 6*L*L Hessian entries
// (0 for an array the level does not compute).
template <int L, Level level, Hessians hs>
struct Widths {
    static constexpr std::size_t ylm = std::size_t(L) * L;
    static constexpr std::size_t grad = level != Level::value ? 3 * ylm : 0;
    static constexpr std::size_t hess = level == Level::hessian ? std::size_t(hs) * ylm : 0;
};

template <class K, int L, typename T, Level level, Hessians hs = Hessians::full>
inline void point(T x, T y, T z, T* ylm, T* grad, T* hess) {
    Store<T, T, hs> out{ylm, grad, hess, 1, T(1), T(1)};
    K::template run<L, T, level>(x, y, z, out);
}

template <class K, int L, typename T, Level level, Hessians hs = Hessians::full>
inline bool point_normalized(T x, T y, T z, T* ylm, T* grad, T* hess) {
    using W = Widths<L, level, hs>;
    if (!valid(x, y, z)) {
        fill_nan(ylm, W::ylm, 1);
        fill_nan(grad, W::grad, 1);
        fill_nan(hess, W::hess, 1);
        return false;
    }
    const Unit<T> u = to_unit<T>(x, y, z);
    Store<T, T, hs> out{ylm, grad, hess, 1, u.inv_r, u.inv_r * u.inv_r};
    K::template run<L, T, level>(u.x, u.y, u.z, out);
    return true;
}

template <class K, int L, typename T, Level level, Hessians hs = Hessians::full>
inline void block(const T* SHH_RESTRICT x, const T* SHH_RESTRICT y, const T* SHH_RESTRICT z, std::size_t n,
                  T* SHH_RESTRICT ylm, T* SHH_RESTRICT grad, T* SHH_RESTRICT hess) {
    using W = Widths<L, level, hs>;
    constexpr bool g = W::grad != 0, h = W::hess != 0;
    by_blocks<T, K::simd>(n, [&](std::size_t p, auto lanes, std::size_t b) {
        using V = decltype(lanes);
        Store<T, V, hs> out{ylm + block_offset<T>(p, W::ylm), offset<g>(grad, block_offset<T>(p, W::grad)),
                            offset<h>(hess, block_offset<T>(p, W::hess)), b, V{} + T(1), V{} + T(1)};
        K::template run<L, T, level>(load<V>(x + p), load<V>(y + p), load<V>(z + p), out);
    });
}

template <class K, int L, typename T, Level level, Hessians hs = Hessians::full>
inline std::size_t normalized_block(const T* SHH_RESTRICT x, const T* SHH_RESTRICT y, const T* SHH_RESTRICT z,
                                    std::size_t n, T* SHH_RESTRICT ylm, T* SHH_RESTRICT grad, T* SHH_RESTRICT hess) {
    using W = Widths<L, level, hs>;
    constexpr bool g = W::grad != 0, h = W::hess != 0;
    AnyInvalid<T> invalid;
    by_blocks<T, K::simd>(n, [&](std::size_t p, auto lanes, std::size_t b) {
        using V = decltype(lanes);
        const auto u = to_unit<T>(load<V>(x + p), load<V>(y + p), load<V>(z + p));
        invalid.add(u.q);
        Store<T, V, hs> out{ylm + block_offset<T>(p, W::ylm), offset<g>(grad, block_offset<T>(p, W::grad)),
                            offset<h>(hess, block_offset<T>(p, W::hess)), b, u.inv_r, u.inv_r * u.inv_r};
        K::template run<L, T, level>(u.x, u.y, u.z, out);
    });
    return !invalid.any() ? 0 : poison_invalid_blocked(x, y, z, n, ylm, W::ylm, grad, W::grad, hess, W::hess);
}

#if defined(__has_builtin) && SHH_SIMD_BYTES >= 16
#if __has_builtin(__builtin_shufflevector)
#define SHH_HAS_SHUFFLE 1
#endif
#endif

#ifdef SHH_HAS_SHUFFLE
// Stage s of a W x W transpose in registers (s = 1, 2, 4, .. W/2): lo takes the even blocks
// of s lanes from a and the odd ones from b, hi the odd blocks from a and the even ones from b
// (for s < the 128-bit lane these are unpack/shuffle in lanes, at 128 bits a lane permute).
template <std::size_t s, class V, std::size_t... t>
SHH_ALWAYS_INLINE inline void interleave_blocks(V a, V b, V& lo, V& hi, std::index_sequence<t...>) {
    constexpr int W = int(sizeof...(t));
    lo = __builtin_shufflevector(a, b, int((t / s) % 2 == 0 ? t : W + t - s)...);
    hi = __builtin_shufflevector(a, b, int((t / s) % 2 == 0 ? t + s : W + t)...);
}

template <std::size_t s, std::size_t W, class V>
SHH_ALWAYS_INLINE inline void transpose_stages(V (&v)[W]) {
    if constexpr (s < W) {
        for (std::size_t i = 0; i < W; ++i)
            if ((i / s) % 2 == 0) interleave_blocks<s>(v[i], v[i + s], v[i], v[i + s], std::make_index_sequence<W>{});
        transpose_stages<2 * s>(v);
    }
}

// Stores v at dst (any alignment of T; may_alias: the rows are read as T).
template <typename T, class V>
SHH_ALWAYS_INLINE inline void store_unaligned(T* dst, V v) {
    typedef T unaligned __attribute__((vector_size(sizeof(V)), aligned(alignof(T)), may_alias));
    *reinterpret_cast<unaligned*>(dst) = v;
}

// A W x W tile, W = the lanes of one SIMD register: outputs q .. q + W - 1 of W points, output
// q + i of point j at s[(q + i) * S + j], into the points' rows (rows[j * Q + q + i]): W loads,
// W log2(W) shuffles and W stores of a register.
template <typename T, std::size_t S>
SHH_ALWAYS_INLINE inline void transpose_tile(const T* SHH_RESTRICT s, std::size_t Q, T* SHH_RESTRICT rows) {
    using V = typename Lanes<T>::type;
    constexpr std::size_t W = sizeof(V) / sizeof(T);
    V v[W];
    for (std::size_t i = 0; i < W; ++i) v[i] = load<V>(s + i * S);
    transpose_stages<1>(v);
    for (std::size_t j = 0; j < W; ++j) store_unaligned(rows + j * Q, v[j]);
}
#endif

#if SHH_SIMD_BYTES
// Lane j of x, y, z = src[3j], src[3j + 1], src[3j + 2] (W points of an AoS array): three vector
// loads and two shuffles per coordinate (scalar inserts would stall the store forwarding).
#ifdef SHH_HAS_SHUFFLE
template <std::size_t o, class V, std::size_t... j>
SHH_ALWAYS_INLINE inline V every_third(V a, V b, V c, std::index_sequence<j...>) {
    constexpr int W = int(sizeof...(j));
    const V ab = __builtin_shufflevector(a, b, (int(3 * j + o) < 2 * W ? int(3 * j + o) : 0)...);
    return __builtin_shufflevector(ab, c, (int(3 * j + o) < 2 * W ? int(j) : W + int(3 * j + o) - 2 * W)...);
}
#endif

template <typename T, class V>
SHH_ALWAYS_INLINE inline void deinterleave3(const T* src, V& x, V& y, V& z) {
    constexpr std::size_t W = sizeof(V) / sizeof(T);
#ifdef SHH_HAS_SHUFFLE
    const V a = load<V>(src), b = load<V>(src + W), c = load<V>(src + 2 * W);
    x = every_third<0>(a, b, c, std::make_index_sequence<W>{});
    y = every_third<1>(a, b, c, std::make_index_sequence<W>{});
    z = every_third<2>(a, b, c, std::make_index_sequence<W>{});
#else
    for (std::size_t j = 0; j < W; ++j) x[j] = src[3 * j], y[j] = src[3 * j + 1], z[j] = src[3 * j + 2];
#endif
}
#endif

#ifndef SHH_ROW_BUFFER_BYTES
#define SHH_ROW_BUFFER_BYTES 16384
#endif
#if SHH_SIMD_BYTES
// Sink of the AoS entry points on one SIMD register of W points, whose outputs are rows of Q
// values (Q = N = L*L for ylm, 3N for grad, 6N or 9N for hess). Outputs go to a buffer in L1,
// blocked by lane (harmonic i's outputs at slot i % P, lane j last), and from there into the
// rows, W x W tiles transposed in registers (outputs that do not fill a tile, one by one): the
// whole band at the end while its buffer is small (P = N), else each degree at its end (P =
// 2L - 1 slots, a ring: the 2l + 1 harmonics of degree l are consecutive). The kernels hand
// over all outputs of one harmonic together and i is a literal in them, so the slot folds.
template <typename T, Hessians hs, int L>
struct RowTiles {
    using V = typename Lanes<T>::type;
    static constexpr std::size_t W = sizeof(V) / sizeof(T);
    static constexpr std::size_t N = std::size_t(L) * L, H = std::size_t(hs);
    static constexpr bool whole_band = N * (4 + H) * W * sizeof(T) <= SHH_ROW_BUFFER_BYTES;
    static constexpr std::size_t P = whole_band ? N : 2 * std::size_t(L) - 1;
    T* ylm;  // point j's row at ylm + j * N, grad + 3 * j * N, hess + H * j * N; grad, hess may be null
    T* grad;
    T* hess;
    V grad_scale;
    V hess_scale;
    alignas(64) T by[P * W];
    alignas(64) T bg[3 * P * W];
    alignas(64) T bh[H * P * W];
    template <class U>
    SHH_ALWAYS_INLINE void y(int i, U v) {
        put<V, T>(by + std::size_t(i) % P * W, v);
    }
    template <class U>
    SHH_ALWAYS_INLINE void g(int i, int a, U v) {
        put<V, T>(bg + (3 * (std::size_t(i) % P) + a) * W, V(v * grad_scale));
    }
    template <class U>
    SHH_ALWAYS_INLINE void h(int i, int a, int b, U v) {
        const V s = v * hess_scale;
        const std::size_t k = std::size_t(i) % P;
        if constexpr (hs == Hessians::packed) {
            put<V, T>(bh + (6 * k + packed_index(a, b)) * W, s);
        } else {
            put<V, T>(bh + (9 * k + 3 * a + b) * W, s);
            if (a != b) put<V, T>(bh + (9 * k + 3 * b + a) * W, s);
        }
    }
    // count outputs from buf (blocked by lane) to each row (Q values per point), from output q0 of
    // the row on: whole tiles, then the last count % W outputs as one tile of which each row
    // takes only its first count % W (all W where the row goes on: later outputs overwrite them)
    template <std::size_t count, std::size_t Q, std::size_t q0>
    SHH_ALWAYS_INLINE static void to_rows(const T* SHH_RESTRICT buf, T* SHH_RESTRICT rows) {
#ifndef SHH_HAS_SHUFFLE
        // (a compiler without __builtin_shufflevector, GCC < 12: element by element)
        for (std::size_t k = 0; k < count; ++k)
            for (std::size_t j = 0; j < W; ++j) rows[j * Q + q0 + k] = buf[k * W + j];
#else
        constexpr std::size_t tail = count % W, c = count - tail;
        for (std::size_t k = 0; k < c; k += W) transpose_tile<T, W>(buf + k * W, Q, rows + q0 + k);
        if constexpr (tail != 0) {
            V v[W];
            for (std::size_t i = 0; i < W; ++i) v[i] = i < tail ? load<V>(buf + (c + i) * W) : V{};
            transpose_stages<1>(v);
            for (std::size_t j = 0; j < W; ++j) {
                if constexpr (q0 + c + W <= Q)
                    store_unaligned(rows + j * Q + q0 + c, v[j]);
                else
                    std::memcpy(rows + j * Q + q0 + c, &v[j], tail * sizeof(T));
            }
        }
#endif
    }
    // harmonics first .. first + count - 1 (outputs per harmonic: 1, 3, H) into the rows
    template <std::size_t first, std::size_t count>
    SHH_ALWAYS_INLINE void flush() const {
        constexpr std::size_t slot = first % P, head = slot + count <= P ? count : P - slot;
        to_rows<head, N, first>(by + slot * W, ylm);
        if (grad) to_rows<3 * head, 3 * N, 3 * first>(bg + 3 * slot * W, grad);
        if (hess) to_rows<H * head, H * N, H * first>(bh + H * slot * W, hess);
        if constexpr (head < count) {
            to_rows<count - head, N, first + head>(by, ylm);
            if (grad) to_rows<3 * (count - head), 3 * N, 3 * (first + head)>(bg, grad);
            if (hess) to_rows<H * (count - head), H * N, H * (first + head)>(bh, hess);
        }
    }
};

template <typename T, Hessians hs, int L, int l>
SHH_ALWAYS_INLINE inline void degree_end(RowTiles<T, hs, L>& out, Degree<l>) {
    if constexpr (!RowTiles<T, hs, L>::whole_band)
        out.template flush<std::size_t(l) * l, 2 * std::size_t(l) + 1>();
    else if constexpr (l == L - 1)
        out.template flush<0, RowTiles<T, hs, L>::N>();
}
#endif

// The AoS entry points (xyz = x0 y0 z0 x1 ..., point p's outputs in rows at p * Q) run the SIMD
// kernels on W points at a time (one register; three loads and shuffles for the coordinates)
// into RowTiles, which transposes the outputs into the rows in registers, a degree or the whole
// band at a time while they are in L1; the last n % W points go in one more register, padded,
// so that every point gets the same vector arithmetic (FMA contraction may round scalar code
// differently). Bit for bit the blocked entries' outputs where the compiler does not contract
// to FMA; every output byte written (up to W - 1 extra stores per tile row inside a row,
// overwritten later). Returns the number of rows that were zero, NaN or Inf (normalising
// entries; their outputs are NaN).
template <class K, int L, typename T, Level level, Hessians hs, bool normalize>
inline std::size_t rows(const T* SHH_RESTRICT xyz, std::size_t n, T* SHH_RESTRICT ylm, T* SHH_RESTRICT grad,
                        T* SHH_RESTRICT hess) {
    using W = Widths<L, level, hs>;
    constexpr bool g = W::grad != 0, h = W::hess != 0;
    std::size_t bad = 0;
    std::size_t p = 0;
#if SHH_SIMD_BYTES
    if constexpr (K::simd) {
        using V = typename Lanes<T>::type;
        constexpr std::size_t lanes = sizeof(V) / sizeof(T);
        AnyInvalid<T> invalid;
        RowTiles<T, hs, L> out;  // (its buffers are not initialised: every entry is written before it is read)
        // W points from src (x y z each) into rows at yp, gp, hp
        const auto one_register = [&](const T* src, T* yp, T* gp, T* hp) SHH_ALWAYS_INLINE {
            V x, y, z;
            deinterleave3(src, x, y, z);
            V gs = V{} + T(1), hsc = V{} + T(1);
            if constexpr (normalize) {
                const auto u = to_unit<T>(x, y, z);
                invalid.add(u.q);
                x = u.x, y = u.y, z = u.z, gs = u.inv_r, hsc = u.inv_r * u.inv_r;
            }
            out.ylm = yp;
            out.grad = gp;
            out.hess = hp;
            out.grad_scale = gs;
            out.hess_scale = hsc;
            K::template run<L, T, level>(x, y, z, out);
        };
        for (; p + lanes <= n; p += lanes)
            one_register(xyz + 3 * p, ylm + p * W::ylm, offset<g>(grad, p * W::grad), offset<h>(hess, p * W::hess));
        if (p < n) {
            // the last r < W points in one more register (the other lanes at (0, 0, 1)), its rows
            // through a scratch: every point gets the same vector arithmetic, wherever it sits
            const std::size_t r = n - p;
            T pad[3 * lanes];
            for (std::size_t j = 0; j < lanes; ++j) pad[3 * j] = pad[3 * j + 1] = T(0), pad[3 * j + 2] = T(1);
            std::memcpy(pad, xyz + 3 * p, 3 * r * sizeof(T));
            constexpr std::size_t per_point = W::ylm + W::grad + W::hess;
            const std::unique_ptr<T[]> scratch(new T[lanes * per_point]);
            T* const sy = scratch.get();
            T* const sg = sy + lanes * W::ylm;
            T* const sh = sg + lanes * W::grad;
            one_register(pad, sy, offset<g>(sg, 0), offset<h>(sh, 0));
            std::memcpy(ylm + p * W::ylm, sy, r * W::ylm * sizeof(T));
            if constexpr (g) std::memcpy(grad + p * W::grad, sg, r * W::grad * sizeof(T));
            if constexpr (h) std::memcpy(hess + p * W::hess, sh, r * W::hess * sizeof(T));
            p = n;
        }
        if (normalize && invalid.any())
            for (std::size_t q = 0; q < n; ++q) {
                const T* v = xyz + 3 * q;
                if (valid(v[0], v[1], v[2])) continue;
                ++bad;
                fill_nan(ylm + q * W::ylm, W::ylm, 1);
                fill_nan(offset<g>(grad, q * W::grad), W::grad, 1);
                fill_nan(offset<h>(hess, q * W::hess), W::hess, 1);
            }
    }
#endif
    for (; p < n; ++p) {
        T* const yp = ylm + p * W::ylm;
        T* const gp = offset<g>(grad, p * W::grad);
        T* const hp = offset<h>(hess, p * W::hess);
        const T* v = xyz + 3 * p;
        if constexpr (normalize)
            bad += !point_normalized<K, L, T, level, hs>(v[0], v[1], v[2], yp, gp, hp);
        else
            point<K, L, T, level, hs>(v[0], v[1], v[2], yp, gp, hp);
    }
    return bad;
}

template <class K, int L, typename T, Level level, Hessians hs = Hessians::full>
inline void batch(const T* xyz, std::size_t n, T* ylm, T* grad, T* hess) {
    rows<K, L, T, level, hs, false>(xyz, n, ylm, grad, hess);
}

template <class K, int L, typename T, Level level, Hessians hs = Hessians::full>
inline std::size_t normalized_batch(const T* xyz, std::size_t n, T* ylm, T* grad, T* hess) {
    return rows<K, L, T, level, hs, true>(xyz, n, ylm, grad, hess);
}

template <class K, int L, int C, typename T, Level level, Hessians hs = Hessians::full>
inline void contract(T x, T y, T z, const T* coeffs, T* f, T* grad, T* hess) {
    Contract<L * L, C, T> acc{coeffs};
    K::template run<L, T, level>(x, y, z, acc);
    acc.template write<hs>(f, grad, hess, 1, T(1), T(1));
}

template <class K, int L, int C, typename T, Level level, Hessians hs = Hessians::full>
inline std::size_t contract_normalized_block(const T* SHH_RESTRICT x, const T* SHH_RESTRICT y,
                                             const T* SHH_RESTRICT z, std::size_t n, const T* SHH_RESTRICT coeffs,
                                             T* SHH_RESTRICT f, T* SHH_RESTRICT grad, T* SHH_RESTRICT hess) {
    constexpr bool g = level != Level::value, h = level == Level::hessian;
    constexpr std::size_t QH = std::size_t(hs) * C;
    AnyInvalid<T> invalid;
    by_blocks<T, K::simd>(n, [&](std::size_t p, auto lanes, std::size_t b) {
        using V = decltype(lanes);
        const auto u = to_unit<T>(load<V>(x + p), load<V>(y + p), load<V>(z + p));
        invalid.add(u.q);
        Contract<L * L, C, T, V> acc{coeffs};
        K::template run<L, T, level>(u.x, u.y, u.z, acc);
        acc.template write<hs>(f + block_offset<T>(p, C), offset<g>(grad, block_offset<T>(p, 3 * C)),
                               offset<h>(hess, block_offset<T>(p, QH)), b, u.inv_r, u.inv_r * u.inv_r);
    });
    return !invalid.any() ? 0 : poison_invalid_blocked(x, y, z, n, f, C, grad, 3 * C, hess, QH);
}

}  // namespace shh::detail

namespace shh {

// Index of output q of point p in a blocked array of n points with Q outputs per point.
template <typename T>
constexpr std::size_t block_index(std::size_t p, std::size_t q, std::size_t Q, std::size_t n) {
    constexpr std::size_t B = detail::block_size<T>;
    const std::size_t start = p - p % B;
    return start * Q + q * (start + B <= n ? B : n - start) + p % B;
}

}  // namespace shh

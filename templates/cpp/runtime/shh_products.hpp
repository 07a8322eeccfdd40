// shh_products.hpp: derivatives at the cost of a contraction: vector-Jacobian, Jacobian-vector and Hessian-vector products of the SH kernels.
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/sh_kernels.py). Plain
// C++17: edit it here, not in generated/. It includes shh.hpp (the SSH kernels).
//
// Autograd never needs a whole Jacobian. For points x_p (any length: Y is taken at x_p / |x_p|, as the
// *_normalized entry points do) and per-point vectors, these entry points return
//
//   sh_vjp<L, T>(xyz, n, cot, vjp, value = nullptr):
//       vjp[3p + a] = sum_i cot[p N + i] dY_i/dx_a            (N = L*L; value[p] = sum_i cot[p N + i] Y_i)
//   sh_jvp<L, T>(xyz, n, tangent, jvp, ylm = nullptr):
//       jvp[p N + i] = sum_a tangent[3p + a] dY_i/dx_a        (ylm[p N + i] = Y_i, as sh_normalized_batch)
//   sh_hvp<L, T>(xyz, n, cot, tangent, hvp, vjp = nullptr):
//       hvp[3p + a] = sum_i cot[p N + i] sum_b d2Y_i/dx_a dx_b tangent[3p + b]   (vjp as sh_vjp)
//
// without writing a row of the (n, N, 3) gradients or (n, N, 3, 3) Hessians: the kernels hand each
// derivative to a sink (shh_runtime.hpp's protocol), which folds it into a few sums per point, degree
// by degree. The compiler keeps of each kernel only what the sums read (sh_vjp drops the kernel's
// Hessian code; sh_hvp keeps the Hessian's upper triangle, which the kernels give once per pair).
// Y(x/|x|) is homogeneous of degree 0, so at x = r w its gradient is the kernel's at w over r and its
// Hessian the kernel's over r^2.
//
// Rows whose point is zero, Inf or NaN get NaN in every output and are counted (the return value), as in
// the *_normalized_batch entry points; a NaN in cot or tangent stays in its own row. Thread-safe: no
// state; split the points over threads and call per range. Points go SHH_SIMD_BYTES / sizeof(T) at a
// time through the SIMD kernels (the per-point vectors transposed into lanes on the stack), the last
// few in one more padded register, so every point gets the same arithmetic wherever it sits.
#pragma once

#include <cstddef>
#include <cstring>
#include <type_traits>

#include "shh.hpp"

namespace shh::detail {

// What a products call asks for, a bit mask (at compile time, so the kernel keeps only that).
enum Wants : int { want_value = 1, want_vjp = 2, want_jvp = 4, want_hvp = 8 };

// The sink: for the W points of one register, cot (N x W, lane-major per harmonic) and tangent (3 V)
// in, the sums out. Gradients and Hessians arrive as those of Y at the unit vector; the caller scales.
template <int N, typename T, class V, int w>
struct ProductSums {
    static constexpr bool value_ = w & want_value, vjp_ = w & want_vjp, jvp_ = w & want_jvp, hvp_ = w & want_hvp;
    const T* cot;       // cot[i * W + lane]
    V tangent[3];
    V* jvp;             // N V's, zeroed, when jvp_
    V value{}, vjp[3] = {}, hvp[3] = {};

    SHH_ALWAYS_INLINE V c(int i) const { return load<V>(cot + std::size_t(i) * (sizeof(V) / sizeof(T))); }
    template <class U>
    SHH_ALWAYS_INLINE void y(int i, U v) {
        if constexpr (value_) value += c(i) * v;
    }
    template <class U>
    SHH_ALWAYS_INLINE void g(int i, int a, U v) {
        if constexpr (vjp_) vjp[a] += c(i) * v;
        if constexpr (jvp_) jvp[i] += tangent[a] * v;
    }
    template <class U>
    SHH_ALWAYS_INLINE void h(int i, int a, int b, U v) {  // a <= b, once per pair
        if constexpr (hvp_) {
            const V cv = c(i) * v;
            hvp[a] += cv * tangent[b];
            if (a != b) hvp[b] += cv * tangent[a];
        }
    }
};

// W points of AoS rows, starting at point p, into one register of each input.
template <typename T, class V>
SHH_ALWAYS_INLINE inline void lanes_of(const T* rows, std::size_t width, T* out) {
    constexpr std::size_t W = sizeof(V) / sizeof(T);
    for (std::size_t j = 0; j < W; ++j)
        for (std::size_t i = 0; i < width; ++i) out[i * W + j] = rows[j * width + i];
}

// What products() computes in one register of points: their inputs (padded by the caller where fewer
// than the register's lanes are real) in, their outputs into rows of that many points; returns |w|^2 of
// to_unit per lane (the validity test).
template <class K, int L, typename T, int w, class V>
SHH_ALWAYS_INLINE inline V register_products(const T* x3, const T* cot_rows, const T* tan_rows, T* vo, T* go, T* jo,
                                             T* ho) {
    constexpr int N = L * L;
    constexpr std::size_t lanes = sizeof(V) / sizeof(T);
    constexpr bool want_v = w & want_value, want_g = w & want_vjp, want_j = w & want_jvp, want_h = w & want_hvp;
    constexpr Level level = want_h ? Level::hessian : (want_g || want_j) ? Level::grad : Level::value;
    constexpr bool reads_cot = want_v || want_g || want_h, reads_tangent = want_j || want_h;
    constexpr std::size_t cot_size = reads_cot ? std::size_t(N) * lanes : 1, jvp_size = want_j ? std::size_t(N) : 1;
    V x, y, z;
    if constexpr (lanes == 1) {
        x = x3[0], y = x3[1], z = x3[2];
    } else {
        deinterleave3(x3, x, y, z);
    }
    const Unit<V> u = to_unit<T>(x, y, z);
    alignas(64) T cot_lanes[cot_size];
    if constexpr (reads_cot) lanes_of<T, V>(cot_rows, N, cot_lanes);
    V jvp_sums[jvp_size] = {};
    ProductSums<N, T, V, w> sums{cot_lanes, {}, jvp_sums};
    if constexpr (reads_tangent) {
        if constexpr (lanes == 1) {
            sums.tangent[0] = tan_rows[0], sums.tangent[1] = tan_rows[1], sums.tangent[2] = tan_rows[2];
        } else {
            deinterleave3(tan_rows, sums.tangent[0], sums.tangent[1], sums.tangent[2]);
        }
    }
    K::template run<L, T, level>(u.x, u.y, u.z, sums);
    const V inv_r = u.inv_r, inv_r2 = u.inv_r * u.inv_r;
    for (std::size_t j = 0; j < lanes; ++j) {
        const auto lane = [j](V v) -> T {
            if constexpr (lanes == 1) return (void)j, v;
            else return v[j];
        };
        if constexpr (want_v) vo[j] = lane(sums.value);
        if constexpr (want_g)
            for (int a = 0; a < 3; ++a) go[3 * j + std::size_t(a)] = lane(V(sums.vjp[a] * inv_r));
        if constexpr (want_h)
            for (int a = 0; a < 3; ++a) ho[3 * j + std::size_t(a)] = lane(V(sums.hvp[a] * inv_r2));
        if constexpr (want_j)
            for (int i = 0; i < N; ++i) jo[j * std::size_t(N) + std::size_t(i)] = lane(V(jvp_sums[i] * inv_r));
    }
    return u.q;
}

template <class K, int L, typename T, int w>
inline std::size_t products(const T* SHH_RESTRICT xyz, std::size_t n, const T* SHH_RESTRICT cot,
                            const T* SHH_RESTRICT tangent, T* SHH_RESTRICT value, T* SHH_RESTRICT vjp,
                            T* SHH_RESTRICT jvp, T* SHH_RESTRICT hvp) {
    constexpr std::size_t N = std::size_t(L) * L;
    constexpr bool want_v = w & want_value, want_g = w & want_vjp, want_j = w & want_jvp, want_h = w & want_hvp;
    constexpr bool reads_cot = want_v || want_g || want_h, reads_tangent = want_j || want_h;
#if SHH_SIMD_BYTES
    using V = std::conditional_t<K::simd, typename Lanes<T>::type, T>;
#else
    using V = T;
#endif
    constexpr std::size_t lanes = sizeof(V) / sizeof(T);
    const auto at = [](auto* a, std::size_t offset) { return a ? a + offset : a; };
    AnyInvalid<T> invalid;
    std::size_t p = 0;
    for (; p + lanes <= n; p += lanes)
        invalid.add(register_products<K, L, T, w, V>(xyz + 3 * p, at(cot, p * N), at(tangent, 3 * p), at(value, p),
                                                     at(vjp, 3 * p), at(jvp, p * N), at(hvp, 3 * p)));
    if (p < n) {
        // the last r < lanes points in one more register: the other lanes at (0, 0, 1) with zero
        // vectors (valid points), the outputs through a scratch
        const std::size_t r = n - p;
        T x3[3 * lanes], c[reads_cot ? N * lanes : 1] = {}, t[3 * lanes] = {};
        T vo[lanes], go[3 * lanes], jo[want_j ? N * lanes : 1], ho[3 * lanes];
        for (std::size_t j = 0; j < lanes; ++j) x3[3 * j] = x3[3 * j + 1] = T(0), x3[3 * j + 2] = T(1);
        std::memcpy(x3, xyz + 3 * p, 3 * r * sizeof(T));
        if constexpr (reads_cot) std::memcpy(c, cot + p * N, r * N * sizeof(T));
        if constexpr (reads_tangent) std::memcpy(t, tangent + 3 * p, 3 * r * sizeof(T));
        invalid.add(register_products<K, L, T, w, V>(x3, c, t, vo, go, jo, ho));
        if constexpr (want_v) std::memcpy(value + p, vo, r * sizeof(T));
        if constexpr (want_g) std::memcpy(vjp + 3 * p, go, 3 * r * sizeof(T));
        if constexpr (want_j) std::memcpy(jvp + p * N, jo, r * N * sizeof(T));
        if constexpr (want_h) std::memcpy(hvp + 3 * p, ho, 3 * r * sizeof(T));
    }
    std::size_t bad = 0;
    if (invalid.any())
        for (std::size_t q = 0; q < n; ++q) {
            const T* v = xyz + 3 * q;
            if (valid(v[0], v[1], v[2])) continue;
            ++bad;
            fill_nan(want_v ? value + q : nullptr, 1, 1);
            fill_nan(want_g ? vjp + 3 * q : nullptr, 3, 1);
            fill_nan(want_j ? jvp + q * N : nullptr, N, 1);
            fill_nan(want_h ? hvp + 3 * q : nullptr, 3, 1);
        }
    return bad;
}

}  // namespace shh::detail

namespace shh {

template <int L, typename T>
inline std::size_t sh_vjp(const T* xyz, std::size_t n, const T* cot, T* vjp, T* value = nullptr) {
    using namespace detail;
    if (value) return products<Kernels, L, T, want_value | want_vjp>(xyz, n, cot, nullptr, value, vjp, nullptr, nullptr);
    return products<Kernels, L, T, want_vjp>(xyz, n, cot, nullptr, nullptr, vjp, nullptr, nullptr);
}

template <int L, typename T>
inline std::size_t sh_jvp(const T* xyz, std::size_t n, const T* tangent, T* jvp, T* ylm = nullptr) {
    using namespace detail;
    const std::size_t bad = products<Kernels, L, T, want_jvp>(xyz, n, nullptr, tangent, nullptr, nullptr, jvp, nullptr);
    if (ylm) sh_normalized_batch<L, T>(xyz, n, ylm);   // the values too: one more value pass
    return bad;
}

template <int L, typename T>
inline std::size_t sh_hvp(const T* xyz, std::size_t n, const T* cot, const T* tangent, T* hvp, T* vjp = nullptr) {
    using namespace detail;
    if (vjp) return products<Kernels, L, T, want_vjp | want_hvp>(xyz, n, cot, tangent, nullptr, vjp, nullptr, hvp);
    return products<Kernels, L, T, want_hvp>(xyz, n, cot, tangent, nullptr, nullptr, nullptr, hvp);
}

}  // namespace shh

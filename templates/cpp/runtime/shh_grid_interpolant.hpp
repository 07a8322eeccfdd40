// shh_grid_interpolant.hpp: the interpolant of one grid cell and its derivatives (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "shh_grid_geometry.hpp"
#include "shh_grid_settings.hpp"

namespace shh::grid::detail {

// The interpolant of one cell (interpolation.JET): the jet that hanging vertices and derived vertices
// are set from, and the value the oracle metric compares with the lighting. Holds only its scratch rows.
template <int L, typename T>
class Interpolant {
  public:
    static constexpr std::size_t B = std::size_t(L) * L;


    void jet(const Grid<T>& g, const std::int32_t* k8, const T* h, const T* t, T* out, bool hermite) {
        jet(g.values.data(), g.gradients.data(), g.twists.empty() ? nullptr : g.twists.data(), k8, h, t, out,
            hermite ? 7 : 1, hermite);
    }

    // The interpolant of a cell (corners k8, size h) at local t, and its derivatives: out[d * Q + q]
    // (q = channel * B + i) for d < count of f, f_x, f_y, f_z, f_yz, f_xz, f_xy (interpolation.JET).
    // hermite: the tricubic from the corners' values, gradients and stored twists with the cell's f_xyz
    // (interpolation.triple_derivative), or without stored twists (twists null) the twists estimated
    // from the corners' gradients (interpolation.twists) and f_xyz = 0; else trilinear (the value only).
    void jet(const T* values, const T* gradients, const T* twists, const std::int32_t* k8, const T* h, const T* t,
             T* out, int count, bool hermite) {
        const std::size_t Q = 3 * B;
        if (!hermite) {
            T w[8];
            for (int k = 0; k < 8; ++k) {
                w[k] = 1;
                for (int a = 0; a < 3; ++a) w[k] *= corner_bits[k][a] ? t[a] : T(1) - t[a];
            }
            for (std::size_t q = 0; q < Q; ++q) {
                T sum = 0;
                for (int k = 0; k < 8; ++k) sum += w[k] * values[std::size_t(k8[k]) * Q + q];
                out[q] = sum;
            }
            return;
        }
        // 1-D bases per axis: [derivative order][end][kind], kind 0 value basis, 1 slope basis (times h)
        T b[3][2][2][2];
        for (int a = 0; a < 3; ++a) {
            const T s = t[a], s2 = s * s, s3 = s2 * s;
            b[a][0][0][0] = 2 * s3 - 3 * s2 + 1, b[a][0][1][0] = 3 * s2 - 2 * s3;
            b[a][0][0][1] = (s3 - 2 * s2 + s) * h[a], b[a][0][1][1] = (s3 - s2) * h[a];
            b[a][1][0][0] = (6 * s2 - 6 * s) / h[a], b[a][1][1][0] = (6 * s - 6 * s2) / h[a];
            b[a][1][0][1] = 3 * s2 - 4 * s + 1, b[a][1][1][1] = 3 * s2 - 2 * s;
        }
        // interpolation.JET / DATA: f, f_x, f_y, f_z, f_yz, f_xz, f_xy (f_xyz the cell's estimate)
        constexpr int data_bits[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 1, 1}, {1, 0, 1}, {1, 1, 0}, {1, 1, 1}};
        T w[7][8][8];
        for (int d = 0; d < count; ++d)
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 8; ++e) {
                    T p = 1;
                    for (int a = 0; a < 3; ++a) p *= b[a][data_bits[d][a]][corner_bits[k][a]][data_bits[e][a]];
                    w[d][k][e] = p;
                }
        T triple_weight[7] = {};
        for (int d = 0; d < count; ++d)
            for (int k = 0; k < 8; ++k) triple_weight[d] += w[d][k][7];
        // the corners' data de-interleaved, D[(k * 7 + e) * 3B + q] (e: f, f_x, f_y, f_z, f_yz, f_xz, f_xy;
        // q = channel * B + i), so that each sum below runs over contiguous rows and vectorises
        scratch_.resize(8 * 7 * Q + Q);
        T* D = scratch_.data();
        T* triple = D + 8 * 7 * Q;   // the cell's f_xyz per q
        for (int k = 0; k < 8; ++k) {
            const std::size_t vk = std::size_t(k8[k]);
            T* dk = D + std::size_t(k) * 7 * Q;
            std::copy_n(&values[vk * Q], Q, dk);
            for (std::size_t q = 0; q < Q; ++q)
                for (int a = 0; a < 3; ++a) {
                    dk[(1 + a) * Q + q] = gradients[(vk * Q + q) * 3 + a];
                    if (twists) dk[(4 + a) * Q + q] = twists[(vk * Q + q) * 3 + a];
                }
        }
        if (!twists) {
            // interpolation.twists: f_bc at a corner = 1/2 [(f_b across c) / h_c + (f_c across b) / h_b], the
            // differences along the corner's edges on its b-c face (the same at both ends of an edge)
            constexpr int pairs[3][2] = {{1, 2}, {0, 2}, {0, 1}};   // f_yz, f_xz, f_xy
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 3; ++e) {
                    const int b = pairs[e][0], c = pairs[e][1];
                    const T* gb_hi = D + std::size_t((k | (1 << c)) * 7 + 1 + b) * Q;
                    const T* gb_lo = D + std::size_t((k & ~(1 << c)) * 7 + 1 + b) * Q;
                    const T* gc_hi = D + std::size_t((k | (1 << b)) * 7 + 1 + c) * Q;
                    const T* gc_lo = D + std::size_t((k & ~(1 << b)) * 7 + 1 + c) * Q;
                    T* tw = D + std::size_t(k * 7 + 4 + e) * Q;
                    for (std::size_t q = 0; q < Q; ++q)
                        tw[q] = T(0.5) * ((gb_hi[q] - gb_lo[q]) / h[c] + (gc_hi[q] - gc_lo[q]) / h[b]);
                }
            std::fill_n(triple, Q, T(0));
        }
        // interpolation.triple_derivative: the mean of d/dx f_yz, d/dy f_xz, d/dz f_xy over the edges
        for (std::size_t q = 0; q < Q && twists; ++q) {
            T dx = 0, dy = 0, dz = 0;
            for (int k = 0; k < 8; ++k) {
                if (corner_bits[k][0]) dx += D[(k * 7 + 4) * Q + q] - D[((k ^ 1) * 7 + 4) * Q + q];
                if (corner_bits[k][1]) dy += D[(k * 7 + 5) * Q + q] - D[((k ^ 2) * 7 + 5) * Q + q];
                if (corner_bits[k][2]) dz += D[(k * 7 + 6) * Q + q] - D[((k ^ 4) * 7 + 6) * Q + q];
            }
            triple[q] = (dx / T(4) / h[0] + dy / T(4) / h[1] + dz / T(4) / h[2]) / T(3);
        }
        for (int d = 0; d < count; ++d) {
            T* o = out + std::size_t(d) * Q;
            std::fill_n(o, Q, T(0));
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 7; ++e) {
                    const T weight = w[d][k][e];
                    const T* row = D + std::size_t(k * 7 + e) * Q;
                    for (std::size_t q = 0; q < Q; ++q) o[q] += weight * row[q];
                }
            for (std::size_t q = 0; q < Q; ++q) o[q] += triple_weight[d] * triple[q];
        }
    }

    // The oracle's interpolant value at t: the scheme of the grid (trilinear, the Taylor blend, or the
    // tricubic with the stored twists), out[3B].
    void interpolate_value(Scheme scheme, const T* values, const T* gradients, const T* twists, const std::int32_t* k8, const T* h,
                           const T* t, T* out) {
        const std::size_t Q = 3 * B;
        if (scheme == Scheme::hermite) return jet(values, gradients, twists, k8, h, t, out, 1, true);
        if (scheme == Scheme::trilinear) return jet(values, gradients, twists, k8, h, t, out, 1, false);
        std::fill_n(out, Q, T(0));   // taylor_blend: sum_k w_k (f_k + grad f_k . (p - v_k))
        for (int k = 0; k < 8; ++k) {
            T w = 1, offset[3];
            for (int a = 0; a < 3; ++a) {
                w *= corner_bits[k][a] ? t[a] : T(1) - t[a];
                offset[a] = (t[a] - T(corner_bits[k][a])) * h[a];
            }
            const std::size_t vk = std::size_t(k8[k]);
            for (std::size_t q = 0; q < Q; ++q)
                out[q] += w * (values[vk * Q + q] + gradients[(vk * Q + q) * 3] * offset[0] +
                               gradients[(vk * Q + q) * 3 + 1] * offset[1] + gradients[(vk * Q + q) * 3 + 2] * offset[2]);
        }
    }

    std::vector<T> scratch_;   // jet's rows
};

}  // namespace shh::grid::detail

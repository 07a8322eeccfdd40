// shh_grid_geometry.hpp: the lattice keys, the occupancy tests, shaded sizes and eigenvalues of the grid builder (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// nothing generated (it is plain geometry: the other steps' headers include shh_grid_enums.hpp). Plain
// C++17: edit it here, not in generated/.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace shh::grid::detail {

constexpr int corner_bits[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
constexpr int key_bits = 21;
constexpr double pi = 3.141592653589793;   // Python's math.pi
using Key = std::uint64_t;

inline Key key_of(const std::int64_t* q) {
    return (Key(q[0]) << (2 * key_bits)) | (Key(q[1]) << key_bits) | Key(q[2]);
}

// The cell of a level (shift = max_depth - level, `limit` cells per axis) that holds the point half a
// finest lattice step from lattice point q towards octant `bit`; false where it lies outside the lattice.
inline bool octant_cell(const std::int64_t* q, const int* bit, int shift, const std::int64_t* limit, std::int64_t* ijk) {
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
        const std::int64_t num = 2 * q[a] + 2 * bit[a] - 1, den = std::int64_t(1) << (shift + 1);
        ijk[a] = num >= 0 ? num / den : -((-num + den - 1) / den);  // floor division
        inside = inside && ijk[a] >= 0 && ijk[a] < limit[a];
    }
    return inside;
}

inline double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// --- occupancy: the NumPy tests of derive/scene/geometry/occupancy.py, operation for operation ----------

// The separating-axis test of a box (centre, half extents) against a triangle whose bounding box
// it meets: the triangle's normal and the nine cross products of box axes and triangle edges
// (Akenine-Moller), each with `slack` (meshes._box_meets_triangle).
template <typename T>
bool box_meets_triangle(const T* centre, const T* half, const T* tri, T slack) {
    T v[3][3];
    for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) v[k][a] = tri[3 * k + a] - centre[a];
    const auto reach = [&](const T* axis) {
        return std::abs(axis[0]) * half[0] + std::abs(axis[1]) * half[1] + std::abs(axis[2]) * half[2] +
               slack * std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    };
    T e1[3], e2[3];
    for (int a = 0; a < 3; ++a) e1[a] = tri[3 + a] - tri[a], e2[a] = tri[6 + a] - tri[a];
    const T normal[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    if (!(std::abs(v[0][0] * normal[0] + v[0][1] * normal[1] + v[0][2] * normal[2]) <= reach(normal))) return false;
    for (int j = 0; j < 3; ++j) {
        T edge[3];
        for (int a = 0; a < 3; ++a) edge[a] = v[(j + 1) % 3][a] - v[j][a];
        for (int i = 0; i < 3; ++i) {
            T axis[3] = {0, 0, 0};  // e_i x edge
            axis[(i + 1) % 3] = -edge[(i + 2) % 3];
            axis[(i + 2) % 3] = edge[(i + 1) % 3];
            T lo = std::numeric_limits<T>::infinity(), hi = -lo;
            for (int k = 0; k < 3; ++k) {
                const T p = v[k][0] * axis[0] + v[k][1] * axis[1] + v[k][2] * axis[2];
                lo = std::min(lo, p), hi = std::max(hi, p);
            }
            const T r = reach(axis);
            if (!(lo <= r && hi >= -r)) return false;
        }
    }
    return true;
}

// Is the cell ijk of size h (lo = origin + ijk h) a candidate of the triangle: within its bounding
// box's lattice range floor((min - slack - origin) / h) .. floor((max + slack - origin) / h).
template <typename T>
bool in_triangle_range(const T* tri, const std::int64_t* ijk, const T* origin, const T* h, T slack) {
    for (int a = 0; a < 3; ++a) {
        const T mn = std::min(tri[a], std::min(tri[3 + a], tri[6 + a]));
        const T mx = std::max(tri[a], std::max(tri[3 + a], tri[6 + a]));
        const auto first = static_cast<std::int64_t>(std::floor((mn - slack - origin[a]) / h[a]));
        const auto last = static_cast<std::int64_t>(std::floor((mx + slack - origin[a]) / h[a]));
        if (ijk[a] < first || ijk[a] > last) return false;
    }
    return true;
}

// A sphere's surface meets the box: nearest point within r + slack, farthest corner beyond r - slack.
template <typename T>
bool box_meets_sphere(const T* lo, const T* hi, const T* sphere, T slack) {
    T nearest = 0, farthest = 0;
    for (int a = 0; a < 3; ++a) {
        const T c = sphere[a];
        const T n = std::min(std::max(c, lo[a]), hi[a]) - c;
        const T f = std::max(std::abs(lo[a] - c), std::abs(hi[a] - c));
        nearest += n * n, farthest += f * f;
    }
    return std::sqrt(nearest) <= sphere[3] + slack && std::sqrt(farthest) >= sphere[3] - slack;
}

// --- sizes, eigenvalues ------------------------------------------------------------------------

// sum_l W_cl sqrt((2l+1)/(4 pi)) |c_l.|_2 over coefficients c[i * stride] (i < L*L), per channel c.
template <int L, typename T>
T shaded_size(const T* scale, const T* c, std::size_t stride) {
    T total = 0;
    for (int l = 0; l < L; ++l) {
        T sum = 0;
        for (int i = l * l; i < (l + 1) * (l + 1); ++i) sum += c[i * stride] * c[i * stride];
        total += scale[l] * std::sqrt(sum);
    }
    return total;
}

// The largest |eigenvalue| of a symmetric 3x3 matrix (packed xx xy xz yy yz zz): cyclic Jacobi
// rotations to convergence (accurate to rounding of the matrix's norm, as LAPACK's eigvalsh).
template <typename T>
T largest_eigenvalue(const T* p) {
    T a[3][3] = {{p[0], p[1], p[2]}, {p[1], p[3], p[4]}, {p[2], p[4], p[5]}};
    for (int sweep = 0; sweep < 50; ++sweep) {
        const T off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        const T diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= std::numeric_limits<T>::epsilon() * std::numeric_limits<T>::epsilon() * diag * T(1e-4) ||
            off == T(0))
            break;
        for (int i = 0; i < 2; ++i)
            for (int j = i + 1; j < 3; ++j) {
                if (a[i][j] == T(0)) continue;
                const T theta = (a[j][j] - a[i][i]) / (T(2) * a[i][j]);
                const T t = (theta >= 0 ? T(1) : T(-1)) / (std::abs(theta) + std::sqrt(theta * theta + T(1)));
                const T c = T(1) / std::sqrt(t * t + T(1)), s = t * c;
                for (int k = 0; k < 3; ++k) {  // A' = J^T A J
                    const T aki = a[k][i], akj = a[k][j];
                    a[k][i] = c * aki - s * akj, a[k][j] = s * aki + c * akj;
                }
                for (int k = 0; k < 3; ++k) {
                    const T aik = a[i][k], ajk = a[j][k];
                    a[i][k] = c * aik - s * ajk, a[j][k] = s * aik + c * ajk;
                }
            }
    }
    return std::max(std::abs(a[0][0]), std::max(std::abs(a[1][1]), std::abs(a[2][2])));
}

// Omega = 2 pi (1 - cos a), sin a = r/d, without cancellation (lighting.solid_angle).
template <typename T>
T solid_angle(T radius, T distance) {
    const T rho = (radius / distance) * (radius / distance);
    return T(2) * T(pi) * rho / (T(1) + std::sqrt(T(1) - rho));
}

// Morton code of lattice coordinates (each < 2^21): bits interleaved x, y, z from the lowest, so that
// the finest cells inside a cell of level l are one contiguous range of codes.
inline std::uint64_t spread_bits(std::uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
}

inline std::uint64_t morton(const std::int64_t* q) {
    return spread_bits(std::uint64_t(q[0])) | spread_bits(std::uint64_t(q[1])) << 1 | spread_bits(std::uint64_t(q[2])) << 2;
}

}  // namespace shh::grid::detail

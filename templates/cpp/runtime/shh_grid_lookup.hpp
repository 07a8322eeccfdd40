// shh_grid_lookup.hpp: a lighting grid's lookup over its flat buffers (namespace shh::grid).
//
// Root-to-leaf traversal, interpolation and shading. Header-only, C++17, T = float or double.
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/lookup.py); it includes
// what derive.codegen generates beside it: shh_grid_enums.hpp (the scheme ids, derive.codegen.grid) and
// shh_grid_hermite.hpp (the cubic Hermite bases, derive.codegen.lookup), and the SSH kernels (shh.hpp).
// In place: add generated/cpp to the include path. Plain C++17: edit it here, not in generated/.
//
// Buffers: derive/scene/grid/packed.py (nodes, leaf_corners, values (V, 3, B), gradients and twists (V, 3, B, 3),
// B = bands^2; pixels (n, 9) and materials (M, 6 + 2 B)). Schemes: derive/scene/grid/interpolation.py.
// The flat buffers are those of derive/scene/grid/packed.py, which states the layout and the
// traversal rule; derive/scene/grid/interpolation.py states the schemes; derive/scene/render/render.py
// (Shader.shade) the shading.
//
// Entry points (L = bands of the shading, L <= the grid's bands):
//   Cell<T> locate(const GridView<T>&, const T* p);                      the leaf, its level, ijk, t and h
//   Cell<T> interpolate<L, T>(const GridView<T>&, const T* p, T* out);   out (3, L*L): Grid.interpolate's row
//   bool shade<L, T>(const GridView<T>&, const PixelsView<T>&, std::size_t n, const MaterialsView<T>&,
//                    T* rgb, unsigned threads = 1, T* coefficients = nullptr, std::int32_t* leaves = nullptr);
//   bool shade_bands<Lmax, T>(int L, ...same as shade...);               L chosen at run time
// shade splits the pixels over `threads` threads (shh_threads.hpp; link with -pthread); each pixel is
// computed alone, so the bytes do not depend on the thread count. Per coefficient and channel the
// interpolation costs 8 corners x 1 (trilinear), 4 (taylor_blend, hermite) or 7 (hermite with stored
// twists) multiply-adds; derive.codegen.lookup.operations counts a whole pixel.
// Include shh.hpp's folder; -DSHH_MAX_BANDS=N keeps the SH kernels above N bands out.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "shh.hpp"
#include "shh_grid_enums.hpp"
#include "shh_grid_hermite.hpp"
#include "shh_threads.hpp"

namespace shh::grid {

// A non-owning view of a packed grid (derive.scene.grid.packed.PackedGrid). B = bands^2 coefficients
// per channel at every vertex; indices are int32 as in the buffers.
template <typename T>
struct GridView {
    T lo[3];
    T hi[3];
    int root[3];
    int max_depth;
    int bands;
    int scheme;                          // Scheme
    bool stored_twists;
    const std::int32_t* nodes;           // the node table: roots, then 8 children per internal node
    const std::int32_t* leaf_corners;    // (leaves, 8), corner k = i + 2j + 4l
    const T* values;                     // (V, 3, B)
    const T* gradients;                  // (V, 3, B, 3); not read by trilinear (may be null)
    const T* twists;                     // (V, 3, B, 3) [f_yz, f_xz, f_xy]; read only when stored_twists
};

// The shaded pixels (derive.scene.grid.packed.PackedPixels): per pixel position, normal and reflected
// direction (9 values, unit directions) and the row of its material.
template <typename T>
struct PixelsView {
    const T* geometry;                   // (n, 9)
    const std::int32_t* material;        // (n,)
};

// Per material: albedo (3), specular (3), diffuse (B), glossy (B), zero beyond its own bands.
template <typename T>
struct MaterialsView {
    const T* table;                      // (count, 6 + 2 B)
    std::size_t count;
};

// The leaf that holds a point, at level `level` with coordinates ijk there, and the point's
// local coordinates t in [0, 1]^3 in it; leaf -1 where no kept leaf holds it.
template <typename T>
struct Cell {
    std::int32_t leaf = -1;
    int level = 0;
    int ijk[3] = {0, 0, 0};
    T t[3] = {0, 0, 0};
    T h[3] = {0, 0, 0};
};

// Root-to-leaf traversal (packed.py): q = clamp(floor((p - lo) / h_D)), root cell q >> D, then one
// bit of q per axis and level. The same operations as Grid.locate and Grid.interpolate, so the
// same leaf and the same t in double.
template <typename T>
inline Cell<T> locate(const GridView<T>& g, const T* p) {
    Cell<T> c;
    const int depth = g.max_depth;
    T base[3];
    long long q[3];
    for (int a = 0; a < 3; ++a) {
        if (!(p[a] >= g.lo[a] && p[a] <= g.hi[a])) return c;  // outside the domain (or NaN)
        base[a] = (g.hi[a] - g.lo[a]) / T(g.root[a]);
        const T finest = base[a] / T(1LL << depth);            // a power of two: exact
        const long long last = (static_cast<long long>(g.root[a]) << depth) - 1;
        q[a] = std::min(std::max(static_cast<long long>(std::floor((p[a] - g.lo[a]) / finest)), 0LL), last);
    }
    std::int32_t e = g.nodes[(q[0] >> depth) + g.root[0] * ((q[1] >> depth) + g.root[1] * (q[2] >> depth))];
    int level = 0;
    while (e >= 0 && level < depth) {
        ++level;
        const int s = depth - level;
        e = g.nodes[e + ((q[0] >> s) & 1) + 2 * ((q[1] >> s) & 1) + 4 * ((q[2] >> s) & 1)];
    }
    if (e > -2) return c;                                      // -1: no kept cell here
    c.leaf = -e - 2;
    c.level = level;
    for (int a = 0; a < 3; ++a) {
        c.ijk[a] = static_cast<int>(q[a] >> (depth - level));
        c.h[a] = base[a] / T(1LL << level);
        const T cell_lo = g.lo[a] + T(c.ijk[a]) * c.h[a];
        c.t[a] = std::min(std::max((p[a] - cell_lo) / c.h[a], T(0)), T(1));
    }
    return c;
}

// What each corner's data weigh at a point: the interpolant is, per coefficient,
//   sum_k value[k] L_k + gradient[k] . grad L_k + twist[k] . (f_yz, f_xz, f_xy)_k,
// `data` = 1 (values only), 4 (+ gradients) or 7 (+ twists) of them read.
template <typename T>
struct Weights {
    int data = 1;
    T value[8] = {};
    T gradient[8][3] = {};
    T twist[8][3] = {};
};

// Per axis a, entries [2a] and [2a + 1] are the low and the high end (the corner's bit on a).
// trilinear:    value = prod_a side, side = 1 - t or t.
// taylor_blend: the same, and gradient_a = value (p - v)_a, the first-order Taylor step.
// hermite:      tensor products of the 1-D bases, v = h00, h01 and s = h10 h, h11 h (they
//   multiply a derivative). The per-cell estimates are linear in the corners' data, so they fold
//   into the weights (interpolation.py: twists and triple_derivative), with d = +-(h10 + h11),
//   + at the high end, and sum_e s[e] = (h10 + h11) h:
//   - estimated twists, f_xy = 1/2 [(f_x(., 1, .) - f_x(., 0, .)) / h_y + (f_y(1, ., .) - f_y(0, ., .)) / h_x]
//     and so on, f_xyz = 0: gradient_x += 1/2 s_x (d_y v_z + d_z v_y), and cyclically;
//   - stored twists, f_xyz = the mean over the 3 axes of the mean over the cell's 4 edges of
//     d/dx f_yz (and so on): twist_yz += +-(h10 + h11)_x (h10 + h11)_y (h10 + h11)_z h_y h_z / 12.
template <typename T>
inline Weights<T> weights(int scheme, bool stored_twists, const T* t, const T* h) {
    Weights<T> w;
    if (scheme != static_cast<int>(Scheme::hermite)) {
        const bool taylor = scheme == static_cast<int>(Scheme::taylor_blend);
        T side[6], step[6] = {};
        for (int a = 0; a < 3; ++a) {
            side[2 * a] = T(1) - t[a];
            side[2 * a + 1] = t[a];
            if (taylor) {
                step[2 * a] = t[a] * h[a];
                step[2 * a + 1] = (t[a] - T(1)) * h[a];
            }
        }
        w.data = taylor ? 4 : 1;
        for (int k = 0; k < 8; ++k) {
            const int x = k & 1, y = 2 + ((k >> 1) & 1), z = 4 + ((k >> 2) & 1);
            w.value[k] = side[x] * side[y] * side[z];
            if (taylor) {
                w.gradient[k][0] = w.value[k] * step[x];
                w.gradient[k][1] = w.value[k] * step[y];
                w.gradient[k][2] = w.value[k] * step[z];
            }
        }
        return w;
    }
    T v[6], s[6], d[6], b[5];
    for (int a = 0; a < 3; ++a) {
        hermite_bases(t[a], b);
        v[2 * a] = b[0];
        v[2 * a + 1] = b[1];
        s[2 * a] = b[2] * h[a];
        s[2 * a + 1] = b[3] * h[a];
        d[2 * a] = -b[4];
        d[2 * a + 1] = b[4];
    }
    T triple[6] = {};
    if (stored_twists) {
        const T all = d[1] * d[3] * d[5] / T(12);
        const T axis[3] = {all * h[1] * h[2], all * h[0] * h[2], all * h[0] * h[1]};
        for (int a = 0; a < 3; ++a) {
            triple[2 * a] = -axis[a];
            triple[2 * a + 1] = axis[a];
        }
    }
    w.data = stored_twists ? 7 : 4;
    for (int k = 0; k < 8; ++k) {
        const int x = k & 1, y = 2 + ((k >> 1) & 1), z = 4 + ((k >> 2) & 1);
        w.value[k] = v[x] * v[y] * v[z];
        w.gradient[k][0] = s[x] * v[y] * v[z];
        w.gradient[k][1] = v[x] * s[y] * v[z];
        w.gradient[k][2] = v[x] * v[y] * s[z];
        if (stored_twists) {
            w.twist[k][0] = v[x] * s[y] * s[z] + triple[x];
            w.twist[k][1] = s[x] * v[y] * s[z] + triple[y];
            w.twist[k][2] = s[x] * s[y] * v[z] + triple[z];
        } else {
            w.gradient[k][0] += T(0.5) * s[x] * (d[y] * v[z] + d[z] * v[y]);
            w.gradient[k][1] += T(0.5) * s[y] * (d[x] * v[z] + d[z] * v[x]);
            w.gradient[k][2] += T(0.5) * s[z] * (d[x] * v[y] + d[y] * v[x]);
        }
    }
    return w;
}

namespace detail {

// a * b + c, fused where the target has FMA (one rounding; the loops below vectorise either way)
template <typename T>
inline T multiply_add(T a, T b, T c) {
#if defined(__FMA__)
    return std::fma(a, b, c);
#else
    return a * b + c;
#endif
}

// The interpolation's sums before the reduction over the derivative axis: per channel c the value
// part sv[c K + i] and, where the scheme reads derivatives, the weighted gradient and twist entries
// s3[c 3K + 3 i + a] (the interpolant of coefficient i is sv[i] + sum_a s3[3 i + a]). Each block of
// entries sums the 8 corners in registers and is stored once; the rows are read contiguously, so
// the loops vectorise: a corner's derivative weights repeat every 3 entries, and a 12-entry
// pattern (three 4-wide vectors) carries them. Corners are summed in order 0..7, gradients before
// twists, so the rounding does not depend on the vector width.
template <int L, int data, typename T>
inline void accumulate(const GridView<T>& g, const std::int32_t* corners, const Weights<T>& w, T* sv, T* s3) {
    constexpr int K = L * L, K3 = 3 * K, P = 12, V = 4;
    const std::size_t B = static_cast<std::size_t>(g.bands) * static_cast<std::size_t>(g.bands);
    T pg[8][P], pt[8][P];
    for (int k = 0; k < 8; ++k)
        for (int u = 0; u < P; ++u) {
            pg[k][u] = w.gradient[k][u % 3];
            pt[k][u] = w.twist[k][u % 3];
        }
    for (int c = 0; c < 3; ++c) {
        const T* value[8];
        const T* grad[8];
        const T* twist[8];
        for (int k = 0; k < 8; ++k) {
            const std::size_t row = (static_cast<std::size_t>(corners[k]) * 3 + static_cast<std::size_t>(c)) * B;
            value[k] = g.values + row;
            grad[k] = data >= 4 ? g.gradients + 3 * row : nullptr;
            twist[k] = data >= 7 ? g.twists + 3 * row : nullptr;
        }
        T* o = sv + c * K;
        int i = 0;
        for (; i + V <= K; i += V) {
            T acc[V] = {};
            for (int k = 0; k < 8; ++k)
                for (int u = 0; u < V; ++u) acc[u] = multiply_add(w.value[k], value[k][i + u], acc[u]);
            for (int u = 0; u < V; ++u) o[i + u] = acc[u];
        }
        for (; i < K; ++i) {
            T acc = T(0);
            for (int k = 0; k < 8; ++k) acc = multiply_add(w.value[k], value[k][i], acc);
            o[i] = acc;
        }
        if constexpr (data >= 4) {
            T* o3 = s3 + c * K3;
            int j = 0;
            for (; j + P <= K3; j += P) {
                T acc[P] = {};
                for (int k = 0; k < 8; ++k)
                    for (int u = 0; u < P; ++u) acc[u] = multiply_add(pg[k][u], grad[k][j + u], acc[u]);
                if constexpr (data >= 7)
                    for (int k = 0; k < 8; ++k)
                        for (int u = 0; u < P; ++u) acc[u] = multiply_add(pt[k][u], twist[k][j + u], acc[u]);
                for (int u = 0; u < P; ++u) o3[j + u] = acc[u];
            }
            for (; j < K3; ++j) {
                T acc = T(0);
                for (int k = 0; k < 8; ++k) acc = multiply_add(pg[k][j % 3], grad[k][j], acc);
                if constexpr (data >= 7)
                    for (int k = 0; k < 8; ++k) acc = multiply_add(pt[k][j % 3], twist[k][j], acc);
                o3[j] = acc;
            }
        }
    }
}

// The sums of accumulate reduced to the 3 x K coefficients.
template <int L, int data, typename T>
inline void reduce(const T* sv, const T* s3, T* out) {
    constexpr int K = L * L;
    for (int j = 0; j < 3 * K; ++j) {
        out[j] = sv[j];
        if constexpr (data >= 4) out[j] += s3[3 * j] + s3[3 * j + 1] + s3[3 * j + 2];
    }
}

template <int L, int data, typename T>
inline void interpolate_rows(const GridView<T>& g, const std::int32_t* corners, const Weights<T>& w, T* out) {
    constexpr int K = L * L;
    T sv[3 * K], s3[data >= 4 ? 9 * K : 1];
    accumulate<L, data, T>(g, corners, w, sv, s3);
    reduce<L, data, T>(sv, s3, out);
}

}  // namespace detail

// The 3 x L^2 coefficients (channel-major, as Grid.interpolate's rows) at the located cell; all
// zero where it is no leaf. L <= g.bands: the first L^2 coefficients of each vertex.
template <int L, typename T>
inline void interpolate(const GridView<T>& g, const Cell<T>& cell, T* out) {
    if (cell.leaf < 0) {
        for (int j = 0; j < 3 * L * L; ++j) out[j] = T(0);
        return;
    }
    const Weights<T> w = weights(g.scheme, g.stored_twists, cell.t, cell.h);
    const std::int32_t* corners = g.leaf_corners + 8 * static_cast<std::size_t>(cell.leaf);
    if (w.data == 1) {
        detail::interpolate_rows<L, 1>(g, corners, w, out);
    } else if (w.data == 4) {
        detail::interpolate_rows<L, 4>(g, corners, w, out);
    } else {
        detail::interpolate_rows<L, 7>(g, corners, w, out);
    }
}

// The same at a point p (3 values); returns its cell (leaf -1: not located, out is zero).
template <int L, typename T>
inline Cell<T> interpolate(const GridView<T>& g, const T* p, T* out) {
    const Cell<T> cell = locate(g, p);
    interpolate<L, T>(g, cell, out);
    return cell;
}

// Shader.shade for one pixel from its coefficients (3 x L^2): rgb_c = albedo_c sum_i diffuse_i
// L_ci Y_i(normal) + specular_c sum_i glossy_i L_ci Y_i(reflected), over every i < L^2 (the
// factors are zero beyond the material's own bands). `material` is its row, B its stride's B.
template <int L, typename T>
inline void shade_coefficients(const T* coefficients, const T* normal, const T* reflected, const T* material,
                               std::size_t B, T* rgb) {
    constexpr int K = L * L;
    T yn[K], yr[K];
    shh::sh<L, T>(normal[0], normal[1], normal[2], yn);
    shh::sh<L, T>(reflected[0], reflected[1], reflected[2], yr);
    const T* diffuse = material + 6;
    const T* glossy = material + 6 + B;
    T dsum[3] = {T(0), T(0), T(0)};
    T gsum[3] = {T(0), T(0), T(0)};
    for (int i = 0; i < K; ++i) {
        const T dy = diffuse[i] * yn[i];
        const T gy = glossy[i] * yr[i];
        for (int c = 0; c < 3; ++c) {
            dsum[c] += coefficients[c * K + i] * dy;
            gsum[c] += coefficients[c * K + i] * gy;
        }
    }
    for (int c = 0; c < 3; ++c) rgb[c] = material[c] * dsum[c] + material[3 + c] * gsum[c];
}

// Shade n pixels: rgb (n, 3), and where given their coefficients (n, 3, L^2) and leaves (n,; -1:
// not located, rgb and coefficients 0). The pixels are cut into `threads` contiguous ranges, one
// thread each (shh::parallel_for, the calling thread among them). Returns false, and writes nothing,
// when L > g.bands or a pixel's material is not a row of `materials`.
template <int L, typename T>
inline bool shade(const GridView<T>& g, const PixelsView<T>& pixels, std::size_t n, const MaterialsView<T>& materials,
                  T* rgb, unsigned threads = 1, T* coefficients = nullptr, std::int32_t* leaves = nullptr) {
    constexpr int K = L * L;
    if (L > g.bands) return false;
    for (std::size_t p = 0; p < n; ++p) {
        if (pixels.material[p] < 0 || static_cast<std::size_t>(pixels.material[p]) >= materials.count) return false;
    }
    const std::size_t B = static_cast<std::size_t>(g.bands) * static_cast<std::size_t>(g.bands);
    const std::size_t stride = 6 + 2 * B;
    auto range = [&](std::size_t begin, std::size_t end) {
        T scratch[3 * K];
        for (std::size_t p = begin; p < end; ++p) {
            const T* geometry = pixels.geometry + 9 * p;
            T* c = coefficients != nullptr ? coefficients + 3 * K * p : scratch;
            const Cell<T> cell = interpolate<L, T>(g, geometry, c);
            if (leaves != nullptr) leaves[p] = cell.leaf;
            if (cell.leaf < 0) {
                rgb[3 * p] = rgb[3 * p + 1] = rgb[3 * p + 2] = T(0);
                continue;
            }
            const T* material = materials.table + stride * static_cast<std::size_t>(pixels.material[p]);
            shade_coefficients<L, T>(c, geometry + 3, geometry + 6, material, B, rgb + 3 * p);
        }
    };
    // one contiguous range per thread (threads 0 counts as 1)
    const std::size_t parts = std::max<std::size_t>(1, std::min<std::size_t>(threads, n));
    shh::parallel_for(n, int(parts), shh::balanced_chunk(n, parts, 1), range);
    return true;
}

// shade<L, T> for L known at run time, 1 <= L <= Lmax (instantiates every L up to Lmax); false for
// any other L.
template <int Lmax, typename T>
inline bool shade_bands(int L, const GridView<T>& g, const PixelsView<T>& pixels, std::size_t n,
                        const MaterialsView<T>& materials, T* rgb, unsigned threads = 1, T* coefficients = nullptr,
                        std::int32_t* leaves = nullptr) {
    if (L == Lmax) return shade<Lmax, T>(g, pixels, n, materials, rgb, threads, coefficients, leaves);
    if constexpr (Lmax > 1) return shade_bands<Lmax - 1, T>(L, g, pixels, n, materials, rgb, threads, coefficients, leaves);
    return false;
}

}  // namespace shh::grid

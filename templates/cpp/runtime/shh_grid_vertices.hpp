// shh_grid_vertices.hpp: the grid builder's lit vertices (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

#include "shh_grid_cells.hpp"
#include "shh_lighting.hpp"
#include "shh_threads.hpp"

namespace shh::grid::detail {

template <int L, typename T>
struct VertexData {
    static constexpr std::size_t B = std::size_t(L) * L;
    std::vector<T> values, gradients, twists, factor, value_size;  // per vertex: 3B, 9B, 9B, 3F, 3
    std::vector<T> diagonal;   // per vertex 9B: the Hessian diagonal [f_xx, f_yy, f_zz] (Hermite consistency)
    // with Settings::hessian_reach, the near lights' values and gradients alone (3B, 9B): what the
    // consistency estimate compares with their Hessians
    std::vector<T> near_values, near_gradients;
};

// light_sum's rows for a grid: values and gradients into the vertex arrays, and of the Hessians
// only what the metric and the scheme keep: the metric's factor per channel (per axis for the
// diagonal metric), the twists, and the shaded value size. Nothing else of the Hessians is written.
template <int L, typename T, Level level, HessianForm form>
struct GridRows {
    using Sh = shh::detail::lighting::Shape<L, T, level, form>;
    static constexpr std::size_t N = Sh::N, Q = Sh::Q;
    VertexData<L, T>* data;
    std::size_t first;             // the vertex index of point 0
    const T* scale;                // (3, L): W_cl sqrt((2l+1)/(4 pi))
    bool diagonal_metric, twists, diagonal;
    std::size_t factor_width;

    void none(std::size_t) const {}  // zero already, or the far lights' sums (see light)
    // Adds the point's sums to its values and gradients (zero before, or the far lights' sums), and keeps
    // of its Hessians what the grid reads.
    void operator()(std::size_t p, const T* sums) const {
        const std::size_t v = first + p;
        T* values = data->values.data() + v * 3 * N;
        for (std::size_t c = 0; c < 3; ++c)
            for (std::size_t i = 0; i < N; ++i) values[c * N + i] += sums[(c * N + i) * Q];
        if constexpr (level != Level::value) {
            T* grads = data->gradients.data() + v * 9 * N;
            for (std::size_t c = 0; c < 3; ++c)
                for (std::size_t i = 0; i < N; ++i)
                    for (std::size_t a = 0; a < 3; ++a) grads[(c * N + i) * 3 + a] += sums[(c * N + i) * Q + 1 + a];
        }
        if constexpr (level == Level::hessian) {
            if (!data->near_values.empty()) {
                T* nv = data->near_values.data() + v * 3 * N;
                T* ng = data->near_gradients.data() + v * 9 * N;
                for (std::size_t q = 0; q < 3 * N; ++q) {
                    nv[q] = sums[q * Q];
                    for (std::size_t a = 0; a < 3; ++a) ng[q * 3 + a] = sums[q * Q + 1 + a];
                }
            }
        }
        for (std::size_t c = 0; c < 3; ++c) data->value_size[v * 3 + c] = shaded_size<L>(scale + c * L, values + c * N, 1);
        if constexpr (level == Level::hessian) {
            for (std::size_t c = 0; c < 3; ++c) {
                const T* sc = scale + c * L;
                const T* h = sums + c * N * Q + 4;   // entry e of coefficient i at h[i * Q + e]
                T* factor = data->factor.data() + (v * 3 + c) * factor_width;
                if (diagonal) {  // xx yy zz: packed entries 0 3 5, diagonal 0 1 2
                    constexpr int entry[3] = {form == HessianForm::packed ? 0 : 0, form == HessianForm::packed ? 3 : 1,
                                              form == HessianForm::packed ? 5 : 2};
                    T* d = data->diagonal.data() + v * 9 * N + c * N * 3;
                    for (std::size_t i = 0; i < N; ++i)
                        for (int a = 0; a < 3; ++a) d[i * 3 + a] = h[i * Q + entry[a]];
                }
                if (factor_width == 0) {
                } else if (diagonal_metric) {
                    constexpr int diag[3] = {0, 3, 5};   // xx yy zz of packed; 0 1 2 of diagonal
                    for (int a = 0; a < 3; ++a)
                        factor[a] = shaded_size<L>(sc, h + (form == HessianForm::packed ? diag[a] : a), Q);
                } else {
                    T largest[N];
                    for (std::size_t i = 0; i < N; ++i) largest[i] = largest_eigenvalue(h + i * Q);
                    factor[0] = shaded_size<L>(sc, largest, 1);
                }
                if (twists) {  // f_yz, f_xz, f_xy: packed entries 4, 2, 1
                    T* tw = data->twists.data() + v * 9 * N + c * N * 3;
                    for (std::size_t i = 0; i < N; ++i) {
                        tw[i * 3 + 0] = h[i * Q + 4], tw[i * 3 + 1] = h[i * Q + 2], tw[i * 3 + 2] = h[i * Q + 1];
                    }
                }
            }
        }
    }
};

// The lit vertices: each new corner of a batch of cells numbered in the order of its lattice key and
// lit once (culled lights skipped, guard shells, far lights without Hessians), on the settings'
// threads; each vertex is one pass over the lights in their order, so no thread count changes a byte.
template <int L, typename T>
class Vertices : public Cells<L, T> {
  public:
    using Base = Cells<L, T>;
    Vertices(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : Base(lights, occupancy, s) {
        // the far lights go without Hessians only where the estimate reads no Hessian
        // (strategies.HESSIAN_REACH)
        hessian_reach_ = metric_.factor_width == 0 && !metric_.consistency ? s.hessian_reach : T(0);
        if (s.cull_peaks && s.cull_tolerance > 0) {
            // per light, the distance from which its culling bound peak Omega(r, d) can be within the
            // tolerance: Omega = 2 pi (1 - cos a) = tolerance / peak, d = r / sin a; a relative 1e-6 inside
            // it, so that rounding never drops a light that the exact test would skip
            cull_radius_.resize(lights.count);
            for (std::size_t j = 0; j < lights.count; ++j) {
                const T omega = s.cull_tolerance / std::max(s.cull_peaks[j], std::numeric_limits<T>::min());
                const T cos_a = T(1) - omega / (T(2) * T(pi));
                cull_radius_[j] = !(cos_a > 0) ? T(0) : lights.radii[j] / std::sqrt(T(1) - cos_a * cos_a) * T(1 - 1e-6);
            }
        }
    }

    // The seconds it takes to light `n` points as the builder lights its vertices at `level` (Hessian:
    // what the metric and scheme keep), with shells of support 0 and the settings' culling: what one
    // vertex of a uniform (gradient) or an adaptive (Hessian) grid costs.
    double time_vertices(const T* points, std::size_t n, Level level) {
        keys_.clear(), index_.clear(), positions_.assign(points, points + 3 * n), supports_.assign(n, T(0));
        data_ = VertexData<L, T>{};
        resize(data_, n, true);
        const auto start = std::chrono::steady_clock::now();
        light_at(level == Level::hessian ? adaptive_level() : level, positions_.data(), supports_.data(), data_, 0, n);
        return seconds_since(start);
    }

  protected:
    // what this step reads of the steps below
    using Base::B;
    using Base::lights_;
    using Base::s_;
    using Base::metric_;
    using Base::scheme_;
    using Base::stores_twists_;
    using Base::base_;
    using Base::scale_;
    using Base::factor_width_;
    using Base::lattice_corner;
    using Base::support;

    // What an adaptive vertex is lit at: the Hessian level where the metric or the scheme reads one.
    Level adaptive_level() const {
        return metric_.hessian_entries == 0 && !stores_twists_ ? Level::grad : Level::hessian;
    }

    std::size_t n_vertices() const { return keys_.size(); }

    std::vector<Key> new_keys(const Leaves& cells) const {
        std::vector<Key> out;
        for (std::size_t c = 0; c < cells.size(); ++c)
            for (int k = 0; k < 8; ++k) {
                std::int64_t q[3];
                lattice_corner(cells.level[c], &cells.ijk[3 * c], k, q);
                const Key key = key_of(q);
                if (!index_.count(key)) out.push_back(key);
            }
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
        return out;
    }

    // The lights a vertex skips (lighting.skipped_lights): the smallest bounds peaks_j Omega(d_j -
    // support) while their running sum stays <= the tolerance (inf where that region reaches a light).
    void cull(const T* x, T reach_support, unsigned char* active, std::vector<T>& bound,
              std::vector<std::size_t>& order) const {
        const std::size_t m = lights_.count;
        std::fill(active, active + m, 1);
        if (!s_.cull_peaks || !(s_.cull_tolerance > 0)) return;
        // only a light whose bound alone is within the tolerance can be skipped, and its bound falls with
        // the distance: closer than its cull radius (cull_radius_, a hair inside the exact one) it cannot
        // be, so only the others' bounds are computed, then sorted (the skipped ones are a prefix of the
        // ascending order, which the filter keeps, ties in light order)
        std::size_t candidates = 0;
        for (std::size_t j = 0; j < m; ++j) {
            const T* c = lights_.centers + 3 * j;
            const T dx = x[0] - c[0], dy = x[1] - c[1], dz = x[2] - c[2];
            const T d2 = dx * dx + dy * dy + dz * dz, far = cull_radius_[j] + reach_support;
            if (d2 < far * far) continue;
            const T reach = std::sqrt(d2) - reach_support;
            bound[j] = reach > lights_.radii[j] ? s_.cull_peaks[j] * solid_angle(lights_.radii[j], reach)
                                                 : std::numeric_limits<T>::infinity();
            if (bound[j] <= s_.cull_tolerance) order[candidates++] = j;
        }
        std::stable_sort(order.begin(), order.begin() + std::ptrdiff_t(candidates),
                         [&](std::size_t a, std::size_t b) { return bound[a] < bound[b]; });
        T running = 0;
        for (std::size_t k = 0; k < candidates; ++k) {
            running += bound[order[k]];
            if (!(running <= s_.cull_tolerance)) break;
            active[order[k]] = 0;
        }
    }

    template <Level level, HessianForm form>
    void light(const T* positions, const T* supports, VertexData<L, T>& data, std::size_t first, std::size_t count,
               std::size_t& evaluated_pairs, std::size_t& skipped_pairs) {
        using Rows = GridRows<L, T, level, form>;
        const std::size_t m = lights_.count;
        std::atomic<std::size_t> evaluated{0}, skipped{0};
        parallel_for(count, s_.threads, 16, [&](std::size_t begin, std::size_t end) {
            const std::size_t n = end - begin;
            std::vector<unsigned char> active(n * m);
            std::vector<T> support_of(n), bound(m);
            std::vector<std::size_t> order(m);
            std::size_t on = 0;
            for (std::size_t p = 0; p < n; ++p) {
                const std::size_t v = first + begin + p;
                support_of[p] = supports[v];
                cull(&positions[3 * v], support_of[p], active.data() + p * m, bound, order);
                for (std::size_t j = 0; j < m; ++j) on += active[p * m + j];
            }
            evaluated += on, skipped += n * m - on;
            Rows rows{&data, first + begin, scale_, metric_.per_axis, stores_twists_, metric_.consistency,
                      factor_width_};
            // the shells: R = min(clearance, floor r), or with shell_support max(floor r, support)
            const std::vector<T> no_support(s_.shell_support ? 0 : n, T(0));
            const Shells<T> shells{lights_.clearance, s_.shell_support ? support_of.data() : no_support.data(),
                                   s_.shell_floor};
            if constexpr (level == Level::hessian) {
                if (hessian_reach_ > 0) {
                    // the lights beyond hessian_reach supports: their Hessians are left out (their part
                    // of the twists and of the estimate falls as (support / distance)^2), so they are
                    // lit at the gradient level first, and the near ones with their Hessians after
                    std::vector<unsigned char> far(n * m, 0);
                    for (std::size_t p = 0; p < n; ++p) {
                        const T* x = &positions[3 * (first + begin + p)];
                        const T reach = hessian_reach_ * support_of[p];
                        for (std::size_t j = 0; j < m; ++j) {
                            if (!active[p * m + j]) continue;
                            const T* c = lights_.centers + 3 * j;
                            const T dx = x[0] - c[0], dy = x[1] - c[1], dz = x[2] - c[2];
                            if (dx * dx + dy * dy + dz * dz > reach * reach) far[p * m + j] = 1, active[p * m + j] = 0;
                        }
                    }
                    using FarRows = GridRows<L, T, Level::grad, HessianForm::full>;
                    FarRows far_rows{&data, first + begin, scale_, false, false, false, 0};
                    light_sum_rows<L, T, Level::grad, HessianForm::full>(&positions[3 * (first + begin)], n, lights_.centers,
                                                                         lights_.radii, lights_.radiance, m, far.data(),
                                                                         far_rows, nullptr, &shells);
                }
            }
            light_sum_rows<L, T, level, form>(&positions[3 * (first + begin)], n, lights_.centers, lights_.radii,
                                              lights_.radiance, m, active.data(), rows, nullptr, &shells);
        });
        evaluated_pairs += evaluated, skipped_pairs += skipped;
    }

    // Lights points [first, first + count) of `positions` into `data` at `level`, in the Hessian form the
    // metric and the scheme read; returns nothing, counts the pairs into the build's figures.
    void light_at(Level level, const T* positions, const T* supports, VertexData<L, T>& data, std::size_t first,
                  std::size_t count, std::size_t* pairs = nullptr) {
        std::size_t evaluated = 0, skipped = 0;
        if (level == Level::value) {
            light<Level::value, HessianForm::full>(positions, supports, data, first, count, evaluated, skipped);
        } else if (level == Level::grad) {
            light<Level::grad, HessianForm::full>(positions, supports, data, first, count, evaluated, skipped);
        } else if (metric_.hessian_entries <= 3 && !stores_twists_) {
            light<Level::hessian, HessianForm::diagonal>(positions, supports, data, first, count, evaluated, skipped);
        } else {
            light<Level::hessian, HessianForm::packed>(positions, supports, data, first, count, evaluated, skipped);
        }
        if (pairs) {
            *pairs += evaluated;
        } else {
            stats_.evaluated_pairs += evaluated, stats_.skipped_pairs += skipped;
        }
    }

    void resize(VertexData<L, T>& data, std::size_t total, bool hessian) const {
        data.values.resize(total * 3 * B, T(0));
        data.gradients.resize(total * 9 * B, T(0));
        if (stores_twists_ && hessian) data.twists.resize(total * 9 * B, T(0));
        if (metric_.consistency) data.diagonal.resize(total * 9 * B, T(0));
        if (metric_.consistency && hessian_reach_ > 0 && hessian)
            data.near_values.resize(total * 3 * B, T(0)), data.near_gradients.resize(total * 9 * B, T(0));
        data.factor.resize(total * 3 * factor_width_, T(0));
        data.value_size.resize(total * 3, T(0));
    }

    // Lights the corners of `cells` that are new (in the order of their keys); returns (n, 8) indices.
    std::vector<std::int32_t> ensure_vertices(const Leaves& cells, Level level) {
        const std::vector<Key> keys = new_keys(cells);
        const std::size_t first = n_vertices(), count = keys.size();
        if (count) {
            // each new vertex's support: the diagonal of the coarsest of these cells it is a corner
            // of (no leaf that ever uses it is coarser: cells only split)
            std::unordered_map<Key, int> coarsest;
            for (std::size_t c = 0; c < cells.size(); ++c)
                for (int k = 0; k < 8; ++k) {
                    std::int64_t q[3];
                    lattice_corner(cells.level[c], &cells.ijk[3 * c], k, q);
                    const Key key = key_of(q);
                    if (index_.count(key)) continue;
                    const auto at = coarsest.emplace(key, cells.level[c]).first;
                    at->second = std::min(at->second, int(cells.level[c]));
                }
            const T scale = std::pow(T(2), T(s_.max_depth));
            for (std::size_t k = 0; k < count; ++k) {
                const std::int64_t q[3] = {std::int64_t(keys[k] >> (2 * key_bits)),
                                           std::int64_t((keys[k] >> key_bits) & ((Key(1) << key_bits) - 1)),
                                           std::int64_t(keys[k] & ((Key(1) << key_bits) - 1))};
                index_.emplace(keys[k], std::int32_t(first + k));
                keys_.push_back(keys[k]);
                for (int a = 0; a < 3; ++a) positions_.push_back(s_.lo[a] + T(q[a]) * (base_[a] / scale));
                supports_.push_back(support(coarsest.at(keys[k])));
            }
            resize(data_, first + count, level == Level::hessian);
            const auto start = std::chrono::steady_clock::now();
            light_at(level, positions_.data(), supports_.data(), data_, first, count);
            lighting_seconds_ += seconds_since(start);
            stats_.evaluated_vertices = first + count;
        }
        std::vector<std::int32_t> corners(cells.size() * 8);
        for (std::size_t c = 0; c < cells.size(); ++c)
            for (int k = 0; k < 8; ++k) {
                std::int64_t q[3];
                lattice_corner(cells.level[c], &cells.ijk[3 * c], k, q);
                corners[8 * c + std::size_t(k)] = index_.at(key_of(q));
            }
        return corners;
    }

    std::vector<Key> keys_;
    std::unordered_map<Key, std::int32_t> index_;
    std::vector<T> positions_, supports_;
    VertexData<L, T> data_;
    std::vector<T> cull_radius_;      // per light: closer than this it is never culled
    T hessian_reach_ = 0;             // Settings::hessian_reach where the metric allows it
    double lighting_seconds_ = 0;
    Stats stats_;
};

}  // namespace shh::grid::detail

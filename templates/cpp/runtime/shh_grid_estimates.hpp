// shh_grid_estimates.hpp: the grid builder's per-cell error estimates (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "shh_grid_interpolant.hpp"
#include "shh_grid_vertices.hpp"

namespace shh::grid::detail {

// Each cell's error estimate by the metric (strategies.Metric): Hessian factors per corner, the
// Hermite-consistency mismatch, the light-distance bound, the oracle's samples, the display slope.
template <int L, typename T>
class Estimates : public Vertices<L, T> {
  public:
    using Base = Vertices<L, T>;
    Estimates(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : Base(lights, occupancy, s) {
        if (metric_.distance) {
            // radiance_jc K_c, K_c = sum_l W_cl (2l+1)/(4 pi): a bound on light j's shaded size per solid angle
            T K[3] = {0, 0, 0};
            for (int c = 0; c < 3; ++c)
                for (int l = 0; l < L; ++l) K[c] += s.band_weights[c * L + l] * T(2 * l + 1) / (T(4) * T(pi));
            peaks_rgb_.resize(3 * lights.count);
            for (std::size_t j = 0; j < lights.count; ++j)
                for (int c = 0; c < 3; ++c) peaks_rgb_[3 * j + c] = lights.radiance[3 * j + c] * K[c];
            fourth_ = T(fourth_derivative_factor());
        }
    }

  protected:
    // what this step reads of the steps below
    using Base::B;
    using Base::lights_;
    using Base::s_;
    using Base::metric_;
    using Base::stores_twists_;
    using Base::scale_;
    using Base::factor_width_;
    using Base::cell_box;
    using Base::data_;
    using Base::stats_;
    using Base::lighting_seconds_;
    using Base::light_at;

    // C4(l) / 384 times the tensor-product factor, l = L - 1 (strategies.fourth_derivative_factor).
    static double fourth_derivative_factor() {
        const int l = L - 1;
        double total = 0;
        for (int k = 0; k <= 4; ++k) {
            double rising = 1, binom = 1, fact = 1;
            for (int i = 0; i < 4 - k; ++i) rising *= double(l + 1 + i);
            for (int i = 0; i < k; ++i) binom = binom * double(4 - i) / double(i + 1);
            for (int i = 2; i <= k + 1; ++i) fact *= double(i);
            total += binom * fact * rising;
        }
        return tensor_factor * total / 384.0;
    }

    // strategies.hermite_consistency of one cell: per channel, into est[3].
    void consistency(const std::int32_t* k8, const T* h, T* est) const {
        // the lights lit with their Hessians: all, or the near ones (hessian_reach)
        const bool near = !data_.near_values.empty();
        const T* values = near ? data_.near_values.data() : data_.values.data();
        const T* gradients = near ? data_.near_gradients.data() : data_.gradients.data();
        T m0[B], m1[B];
        for (int a = 0; a < 3; ++a) {
            T worst[3] = {0, 0, 0};
            for (int k = 0; k < 8; ++k) {
                if (corner_bits[k][a]) continue;
                const std::size_t v0 = std::size_t(k8[k]), v1 = std::size_t(k8[k | (1 << a)]);
                for (int c = 0; c < 3; ++c) {
                    for (std::size_t i = 0; i < B; ++i) {
                        const std::size_t r0 = (v0 * 3 + std::size_t(c)) * B + i, r1 = (v1 * 3 + std::size_t(c)) * B + i;
                        const T f0 = values[r0], f1 = values[r1];
                        const T g0 = gradients[3 * r0 + std::size_t(a)], g1 = gradients[3 * r1 + std::size_t(a)];
                        const T p0 = (6 * (f1 - f0) - h[a] * (4 * g0 + 2 * g1)) / (h[a] * h[a]);
                        const T p1 = (6 * (f0 - f1) + h[a] * (2 * g0 + 4 * g1)) / (h[a] * h[a]);
                        m0[i] = data_.diagonal[3 * r0 + std::size_t(a)] - p0;
                        m1[i] = data_.diagonal[3 * r1 + std::size_t(a)] - p1;
                    }
                    const T* sc = scale_ + c * L;
                    worst[c] = std::max(worst[c], std::max(shaded_size<L>(sc, m0, 1), shaded_size<L>(sc, m1, 1)));
                }
            }
            for (int c = 0; c < 3; ++c) est[c] += T(consistency_factor) * h[a] * h[a] * worst[c];
        }
    }

    // strategies.distance_bound of one cell [lo, hi]: per channel, into est[3].
    void distance(const T* lo, const T* hi, const T* h, T* est) const {
        const T diagonal = std::sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
        const T largest = std::max(h[0], std::max(h[1], h[2]));
        const T h4[3] = {h[0] * h[0] * h[0] * h[0], h[1] * h[1] * h[1] * h[1], h[2] * h[2] * h[2] * h[2]};
        for (std::size_t j = 0; j < lights_.count; ++j) {
            const T* y = lights_.centers + 3 * j;
            T d2 = 0;
            for (int a = 0; a < 3; ++a) {
                const T n = std::min(std::max(y[a], lo[a]), hi[a]) - y[a];
                d2 += n * n;
            }
            const T d = std::sqrt(d2);
            if (metric_.distance == 2 && !(d <= T(distance_reach) * diagonal)) continue;
            const T r = lights_.radii[j];
            const T d_eff = std::max(d, lights_.clearance[j]);
            const T rho = d_eff - r;
            if (metric_.distance == 2 && !(rho < largest)) continue;
            const T rho4 = rho * rho * rho * rho;
            const T ratio = h4[0] / rho4 + h4[1] / rho4 + h4[2] / rho4;
            const T term = fourth_ * solid_angle(r, d_eff) * ratio;
            for (int c = 0; c < 3; ++c) est[c] += term * peaks_rgb_[3 * j + std::size_t(c)];
        }
    }

    // The tone map's slope at the cell's darkest corner, per channel (strategies.display_slope).
    void display(const std::int32_t* k8, T* est) const {
        const T e = s_.display_exposure, gamma = s_.display_gamma;
        for (int c = 0; c < 3; ++c) {
            T darkest = std::numeric_limits<T>::infinity();
            for (int k = 0; k < 8; ++k) darkest = std::min(darkest, data_.value_size[std::size_t(k8[k]) * 3 + std::size_t(c)]);
            const T level = std::min(std::max(e * darkest, T(display_floor)), T(1));
            est[c] *= e / gamma * std::pow(level, T(1) / gamma - T(1));
        }
    }

    // The oracle: per cell and channel, the largest band-weighted error of the cell's interpolant at
    // the 27 sample points, against the lighting there (shells of support 0, the settings' culling).
    std::vector<T> oracle(const Leaves& cells, const std::vector<std::int32_t>& corners) {
        constexpr std::size_t S = 27;
        const std::size_t n = cells.size();
        std::vector<T> points(3 * n * S), supports(n * S, T(0));
        for (std::size_t c = 0; c < n; ++c) {
            T lo[3], hi[3], h[3];
            cell_box(cells.level[c], &cells.ijk[3 * c], lo, hi, h);
            for (std::size_t p = 0; p < S; ++p) {
                const T t[3] = {T(oracle_t[p % 3]), T(oracle_t[(p / 3) % 3]), T(oracle_t[p / 9])};
                for (int a = 0; a < 3; ++a) points[3 * (c * S + p) + std::size_t(a)] = lo[a] + t[a] * h[a];
            }
        }
        VertexData<L, T> exact;
        exact.values.resize(n * S * 3 * B, T(0)), exact.gradients.resize(n * S * 9 * B, T(0));
        exact.value_size.resize(n * S * 3, T(0)), exact.factor.resize(n * S * 3 * factor_width_, T(0));
        if (metric_.consistency) exact.diagonal.resize(n * S * 9 * B, T(0));
        const auto start = std::chrono::steady_clock::now();
        light_at(Level::value, points.data(), supports.data(), exact, 0, n * S, &stats_.oracle_pairs);
        lighting_seconds_ += seconds_since(start);
        std::vector<T> out(3 * n, T(0));
        std::vector<T> value(3 * B);
        for (std::size_t c = 0; c < n; ++c) {
            T lo[3], hi[3], h[3];
            cell_box(cells.level[c], &cells.ijk[3 * c], lo, hi, h);
            for (std::size_t p = 0; p < S; ++p) {
                const T t[3] = {T(oracle_t[p % 3]), T(oracle_t[(p / 3) % 3]), T(oracle_t[p / 9])};
                interpolant_.interpolate_value(s_.scheme, data_.values.data(), data_.gradients.data(),
                                  stores_twists_ ? data_.twists.data() : nullptr, &corners[8 * c], h, t, value.data());
                for (int ch = 0; ch < 3; ++ch) {
                    T err[B];
                    for (std::size_t i = 0; i < B; ++i)
                        err[i] = value[std::size_t(ch) * B + i] - exact.values[(c * S + p) * 3 * B + std::size_t(ch) * B + i];
                    out[3 * c + std::size_t(ch)] = std::max(out[3 * c + std::size_t(ch)], shaded_size<L>(scale_ + ch * L, err, 1));
                }
            }
        }
        return out;
    }

    // Each cell's error estimate by the metric (strategies.Metric).
    std::vector<T> estimates(const Leaves& cells, const std::vector<std::int32_t>& corners) {
        const auto start = std::chrono::steady_clock::now();
        if (metric_.relative && !value_floor_set_) {  // the first (root) vertices set it
            T largest = 0;
            for (T v : data_.value_size) largest = std::max(largest, v);
            value_floor_ = T(relative_floor) * std::max(largest, T(1e-300));
            value_floor_set_ = true;
        }
        const std::vector<T> sampled = metric_.oracle ? oracle(cells, corners) : std::vector<T>{};
        std::vector<T> out(cells.size());
        for (std::size_t c = 0; c < cells.size(); ++c) {
            T lo[3], hi[3], h[3];
            cell_box(cells.level[c], &cells.ijk[3 * c], lo, hi, h);
            const T h2[3] = {h[0] * h[0], h[1] * h[1], h[2] * h[2]};
            const std::int32_t* k8 = &corners[8 * c];
            if (metric_.per_axis) {  // 1/8 sum_a |H_aa| h_a^2, largest corner
                T best = -std::numeric_limits<T>::infinity();
                for (int ch = 0; ch < 3; ++ch) {
                    T worst[3] = {0, 0, 0};
                    for (int a = 0; a < 3; ++a) {
                        worst[a] = -std::numeric_limits<T>::infinity();
                        for (int k = 0; k < 8; ++k)
                            worst[a] = std::max(worst[a], data_.factor[(std::size_t(k8[k]) * 3 + ch) * 3 + a]);
                    }
                    best = std::max(best, h2[0] / 8 * worst[0] + h2[1] / 8 * worst[1] + h2[2] / 8 * worst[2]);
                }
                out[c] = best;
                continue;
            }
            if (factor_width_ == 1) {  // |lambda|_max |dx|^2 / 2
                T worst = -std::numeric_limits<T>::infinity();
                for (int k = 0; k < 8; ++k)
                    for (int ch = 0; ch < 3; ++ch) {
                        T f = data_.factor[std::size_t(k8[k]) * 3 + ch];
                        if (metric_.relative) f = f / std::max(data_.value_size[std::size_t(k8[k]) * 3 + ch], value_floor_);
                        worst = std::max(worst, f);
                    }
                out[c] = (h2[0] + h2[1] + h2[2]) / 2 * worst;
                continue;
            }
            T est[3] = {0, 0, 0};
            if (metric_.consistency) consistency(k8, h, est);
            if (metric_.distance) distance(lo, hi, h, est);
            if (metric_.oracle)
                for (int ch = 0; ch < 3; ++ch) est[ch] += sampled[3 * c + std::size_t(ch)];
            if (metric_.display && s_.display_exposure > 0) display(k8, est);
            out[c] = std::max(est[0], std::max(est[1], est[2]));
        }
        estimate_seconds_ += seconds_since(start);
        return out;
    }

    std::vector<T> peaks_rgb_;        // per light and channel: radiance K_c (the distance bound)
    T fourth_ = 0;                    // the distance bound's C4 / 384 factor
    T value_floor_ = 0;
    bool value_floor_set_ = false;
    double estimate_seconds_ = 0;
    Interpolant<L, T> interpolant_;
};

}  // namespace shh::grid::detail

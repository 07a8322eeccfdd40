// shh_grid_inputs.hpp: the grid builder's checked inputs and its lattice (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "shh_grid_geometry.hpp"
#include "shh_grid_settings.hpp"

namespace shh::grid::detail {

// The inputs of one build, checked (check: every bad input is a BuildError naming it), and what every
// step derives from them alone: the policies of the metric and the scheme, the root cell size, the
// shading scales W_cl sqrt((2l+1)/(4 pi)), and the lattice (cell boxes, corners, supports).
template <int L, typename T>
class BuildInputs {
  public:
    static constexpr std::size_t B = std::size_t(L) * L;

    BuildInputs(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : lights_(lights), occupancy_(occupancy), s_(s), metric_(metric_policy(s.metric)),
          scheme_(scheme_policy(s.scheme)),
          stores_twists_(scheme_.stores_twists && s.twist_source == TwistSource::lit) {
        check();
        for (int a = 0; a < 3; ++a) base_[a] = (s.hi[a] - s.lo[a]) / T(s.root[a]);
        for (int c = 0; c < 3; ++c)
            for (int l = 0; l < L; ++l)
                scale_[c * L + l] = s.band_weights[c * L + l] * std::sqrt(T(2 * l + 1) / (T(4) * T(pi)));
        factor_width_ = std::size_t(metric_.factor_width);
    }

  protected:
    void check() const {
        const auto finite = [](T v) { return std::isfinite(v); };
        if (lights_.count == 0) throw BuildError("no lights: a lighting grid needs at least one light");
        if (!lights_.centers || !lights_.radii || !lights_.radiance || !lights_.clearance)
            throw BuildError("lights: centres, radii, radiance and clearance are all required");
        for (std::size_t j = 0; j < lights_.count; ++j) {
            const T* c = lights_.centers + 3 * j;
            const T r = lights_.radii[j];
            if (!finite(c[0]) || !finite(c[1]) || !finite(c[2]))
                throw BuildError("light " + std::to_string(j) + ": its centre is not finite");
            if (!(r > 0) || !finite(r)) throw BuildError("light " + std::to_string(j) + ": its radius must be > 0 and finite");
            for (int k = 0; k < 3; ++k)
                if (!(lights_.radiance[3 * j + k] >= 0) || !finite(lights_.radiance[3 * j + k]))
                    throw BuildError("light " + std::to_string(j) + ": its radiance must be finite and >= 0");
            const T clear = lights_.clearance[j];
            if (!(clear > r) || !finite(clear))
                throw BuildError("light " + std::to_string(j) + " touches a receiver: its clearance " +
                                 std::to_string(clear) + " must exceed its radius " + std::to_string(r));
        }
        if (s_.points) {
            if (s_.n_points == 0) throw BuildError("no shading points: no cell would be kept");
            for (std::size_t k = 0; k < 3 * s_.n_points; ++k)
                if (!finite(s_.points[k])) throw BuildError("shading point " + std::to_string(k / 3) + " is not finite");
        } else if (!s_.dense && occupancy_.n_triangles == 0 && occupancy_.n_spheres == 0) {
            throw BuildError("empty occupancy: no receiver triangles or spheres, so no cell would be kept");
        }
        for (std::size_t k = 0; k < 9 * occupancy_.n_triangles; ++k)
            if (!finite(occupancy_.triangles[k])) throw BuildError("occupancy: a triangle vertex is not finite");
        for (std::size_t k = 0; k < occupancy_.n_spheres; ++k)
            if (!finite(occupancy_.spheres[4 * k]) || !finite(occupancy_.spheres[4 * k + 1]) ||
                !finite(occupancy_.spheres[4 * k + 2]) || !(occupancy_.spheres[4 * k + 3] > 0))
                throw BuildError("occupancy: sphere " + std::to_string(k) + " must have a finite centre and a radius > 0");
        for (int a = 0; a < 3; ++a) {
            if (!finite(s_.lo[a]) || !finite(s_.hi[a]) || !(s_.lo[a] < s_.hi[a]))
                throw BuildError("the box must be finite with lo < hi on every axis");
            if (s_.root[a] < 1) throw BuildError("the root lattice must have at least 1 cell per axis");
        }
        if (s_.max_depth < 0 || s_.max_depth > 10) throw BuildError("max_depth must be in 0..10");
        for (int a = 0; a < 3; ++a)
            if ((std::int64_t(s_.root[a]) << s_.max_depth) >= (std::int64_t(1) << key_bits))
                throw BuildError("the root lattice at max_depth exceeds the vertex lattice (2^21 per axis)");
        if (!s_.band_weights) throw BuildError("band_weights (3, L) are required");
        for (int k = 0; k < 3 * L; ++k)
            if (!(s_.band_weights[k] >= 0) || !finite(s_.band_weights[k]))
                throw BuildError("band_weights must be finite and >= 0");
        if (!(s_.tolerance >= 0) || !finite(s_.tolerance)) throw BuildError("tolerance must be finite and >= 0");
        if (!(s_.shell_floor > 1) || !finite(s_.shell_floor)) throw BuildError("shell_floor must be > 1");
        if (s_.cull_peaks && (!(s_.cull_tolerance >= 0) || !finite(s_.cull_tolerance)))
            throw BuildError("cull_tolerance must be finite and >= 0");
        if (s_.threads < 0) throw BuildError("threads must be >= 0 (0: every core)");
        if (!(s_.display_exposure >= 0) || !finite(s_.display_exposure))
            throw BuildError("display_exposure must be finite and >= 0 (0: estimates in radiance)");
        if (!(s_.display_gamma > 0) || !finite(s_.display_gamma)) throw BuildError("display_gamma must be finite and > 0");
    }

    void cell_box(int level, const std::int64_t* ijk, T* lo, T* hi, T* h) const {
        const T scale = std::pow(T(2), T(level));
        for (int a = 0; a < 3; ++a) {
            h[a] = base_[a] / scale;
            lo[a] = s_.lo[a] + T(ijk[a]) * h[a];
            hi[a] = lo[a] + h[a];
        }
    }

    void lattice_corner(int level, const std::int64_t* ijk, int k, std::int64_t* q) const {
        const int shift = s_.max_depth - level;
        for (int a = 0; a < 3; ++a) q[a] = (ijk[a] + corner_bits[k][a]) << shift;
    }

    // The diagonal of a cell at `level` (a vertex's support: grid.py ensure_vertices).
    T support(int level) const {
        const T scale = std::pow(T(2), T(level));
        T sum = 0;
        for (int a = 0; a < 3; ++a) sum += (base_[a] / scale) * (base_[a] / scale);
        return std::sqrt(sum);
    }

    const LightsView<T> lights_;
    const OccupancyView<T> occupancy_;
    const Settings<T> s_;
    const MetricPolicy metric_;
    const SchemePolicy scheme_;
    const bool stores_twists_;        // an adaptive hermite grid with lit twists (Settings::twist_source)
    T base_[3];
    T scale_[3 * L];
    std::size_t factor_width_ = 1;
};

}  // namespace shh::grid::detail

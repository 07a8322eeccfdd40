// shh_grid_finish.hpp: the grid builder's last step: the grid it returns (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "shh_grid_constraints.hpp"

namespace shh::grid::detail {

// The finished grid: the used vertices renumbered and compacted, the leaves, the constraints of the
// scheme's continuity, and the build's figures.
template <int L, typename T>
class Finishing : public Constraints<L, T> {
  public:
    using Base = Constraints<L, T>;
    Finishing(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : Base(lights, occupancy, s) {}

  protected:
    // what this step reads of the steps below
    using Base::B;
    using Base::s_;
    using Base::scheme_;
    using Base::stores_twists_;
    using Base::n_vertices;
    using Base::keys_;
    using Base::positions_;
    using Base::data_;
    using Base::stats_;
    using Base::lighting_seconds_;
    using Base::occupancy_seconds_;
    using Base::estimate_seconds_;
    using Base::coarsest_level;
    using Base::subdivision;
    using Base::vertex_twists;
    using Base::limit_slopes;
    using typename Base::VirtualLeaf;
    using Base::derive_vertices;
    using Base::constrain_hanging_vertices;

    Grid<T> finish(const Leaves& leaves, const std::vector<std::int32_t>& corners, const std::vector<T>& estimate,
                   const std::string& stopped_by, std::chrono::steady_clock::time_point start, std::size_t passes) {
        const auto finish_start = std::chrono::steady_clock::now();
        Grid<T> g;
        g.bands = L;
        // the vertices some leaf uses, in index order (np.unique)
        std::vector<std::int32_t> used(corners.begin(), corners.end());
        std::sort(used.begin(), used.end());
        used.erase(std::unique(used.begin(), used.end()), used.end());
        std::vector<std::int32_t> renumber(n_vertices(), -1);
        for (std::size_t k = 0; k < used.size(); ++k) renumber[std::size_t(used[k])] = std::int32_t(k);
        const std::size_t V = used.size();
        std::vector<std::int64_t> lattice(3 * V);   // the stored vertices on the finest lattice
        for (std::size_t k = 0; k < V; ++k) {
            const Key key = keys_[std::size_t(used[k])];
            lattice[3 * k] = std::int64_t(key >> (2 * key_bits));
            lattice[3 * k + 1] = std::int64_t((key >> key_bits) & ((Key(1) << key_bits) - 1));
            lattice[3 * k + 2] = std::int64_t(key & ((Key(1) << key_bits) - 1));
        }
        const bool twists = stores_twists_ && data_.twists.size() == n_vertices() * 9 * B;
        // the used vertices' rows moved down in place (used is ascending, so a row only moves to a
        // lower index), then the arrays handed over: the builder is done with them
        const auto compact = [&](std::vector<T>& a, std::size_t width) {
            for (std::size_t k = 0; k < V; ++k) {
                const std::size_t v = std::size_t(used[k]);
                if (v != k) std::copy_n(a.begin() + std::ptrdiff_t(v * width), width, a.begin() + std::ptrdiff_t(k * width));
            }
            a.resize(V * width);
            return std::move(a);
        };
        g.positions = compact(positions_, 3);
        g.values = compact(data_.values, 3 * B);
        if (scheme_.gradients) g.gradients = compact(data_.gradients, 9 * B);
        if (twists) g.twists = compact(data_.twists, 9 * B);
        const std::size_t n = leaves.size();
        g.leaf_level.resize(n), g.leaf_ijk.resize(3 * n), g.leaf_corners.resize(8 * n);
        for (std::size_t c = 0; c < n; ++c) {
            g.leaf_level[c] = leaves.level[c];
            for (int a = 0; a < 3; ++a) g.leaf_ijk[3 * c + a] = std::int32_t(leaves.ijk[3 * c + a]);
            for (int k = 0; k < 8; ++k) g.leaf_corners[8 * c + k] = renumber[std::size_t(corners[8 * c + k])];
        }
        g.leaf_estimate = estimate;
        g.stats.real_leaves = n;
        // an adaptive hermite grid's twists from its limited lit gradients over its real leaves
        // (TwistSource::estimated), as a uniform grid's come from its limited gradients per cell
        const bool estimated = scheme_.stores_twists && !stores_twists_ && !estimate.empty();
        const std::vector<std::int32_t> real_level = estimated ? g.leaf_level : std::vector<std::int32_t>();
        const std::vector<std::int32_t> real_ijk = estimated ? g.leaf_ijk : std::vector<std::int32_t>();
        const std::vector<std::int32_t> real_corners = estimated ? g.leaf_corners : std::vector<std::int32_t>();
        const bool limit = scheme_.slope_bound > 0 && s_.slope_limiter;
        const bool subdivide = scheme_.continuous && s_.hanging == Hanging::subdivide;
        std::vector<int> coarsest;
        std::vector<VirtualLeaf> split;
        if (subdivide) {
            // the limiter's h: the coarsest leaf whose interpolant reads the vertex, real (its jet gives
            // the derived vertices) or virtual
            coarsest = coarsest_level(g, V);
            split = subdivision(g, lattice, leaves);
            const std::vector<int> virtual_coarsest = coarsest_level(g, V);
            for (std::size_t v = 0; v < V; ++v) coarsest[v] = std::min(coarsest[v], virtual_coarsest[v]);
        } else {
            coarsest = coarsest_level(g, V);
        }
        // the gradients limiter limits the gradients first, then estimates the twists from them
        const bool after = s_.twist_limit == TwistLimit::gradients;
        if (estimated && !after) vertex_twists(g, V, real_level, real_ijk, real_corners);
        if (limit) g.stats.limited_vertices = limit_slopes(g, coarsest);
        if (estimated && after) vertex_twists(g, V, real_level, real_ijk, real_corners);
        if (subdivide) derive_vertices(g, split, lattice);
        else constrain_hanging_vertices(g);
        g.stats.evaluated_vertices = n_vertices();
        g.stats.used_vertices = V;
        g.stats.evaluated_pairs = stats_.evaluated_pairs, g.stats.skipped_pairs = stats_.skipped_pairs;
        g.stats.oracle_pairs = stats_.oracle_pairs, g.stats.passes = passes;
        g.stats.lighting_seconds = lighting_seconds_, g.stats.occupancy_seconds = occupancy_seconds_;
        g.stats.estimate_seconds = estimate_seconds_;
        g.stats.finish_seconds = seconds_since(finish_start);
        g.stats.build_seconds = seconds_since(start);
        if (!estimate.empty()) g.stats.max_estimate = double(*std::max_element(estimate.begin(), estimate.end()));
        g.stats.stopped_by = stopped_by;
        return g;
    }

};

}  // namespace shh::grid::detail

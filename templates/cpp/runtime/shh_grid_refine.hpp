// shh_grid_refine.hpp: the grid builder's refinement loop, class shh::grid::detail::Builder.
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
#include <string>
#include <unordered_map>
#include <vector>

#include "shh_grid_finish.hpp"

namespace shh::grid::detail {

// The refinement: a uniform grid (every kept cell split to a depth) or the adaptive octree (split the
// leaves of largest estimate, a pass at a time, within the vertex and time budgets).
template <int L, typename T>
class Builder : public Finishing<L, T> {
  public:
    using Base = Finishing<L, T>;
    Builder(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : Base(lights, occupancy, s) {}

    Grid<T> uniform(int depth) {
        if (depth < 0 || depth > s_.max_depth)
            throw BuildError("uniform depth must be in 0.." + std::to_string(s_.max_depth) + ", got " + std::to_string(depth));
        start_ = std::chrono::steady_clock::now();
        bin_points();
        Leaves cells = root_cells();
        for (int level = 0; level < depth; ++level) cells = children(cells);
        const Level lighting = scheme_.gradients ? Level::grad : Level::value;
        std::vector<std::int32_t> corners = ensure_vertices(cells, lighting);
        return finish(cells, corners, {}, "depth " + std::to_string(depth), start_, passes_);
    }

    // The adaptive octree: split the leaves of largest estimate, a pass at a time, until every estimate
    // is at most the tolerance, or the maximum depth, or a budget. The vertex budget counts the lit
    // vertices that some leaf uses; the time budget is kept by predicting each pass from the passes
    // before (every step of a split included) and taking at most half of what is left in one pass.
    Grid<T> adaptive() {
        if (s_.max_vertices == 0)
            throw BuildError("a zero vertex budget: an adaptive grid needs max_vertices >= 1 (the root cells' corners "
                             "are lit first)");
        if (s_.time_budget == 0)
            throw BuildError("a zero time budget: give an adaptive grid seconds > 0, or none (< 0)");
        if (!std::isfinite(s_.time_budget)) throw BuildError("the time budget must be finite");
        start_ = std::chrono::steady_clock::now();
        bin_points();
        Leaves leaves = root_cells();
        std::vector<std::int32_t> corners = ensure_vertices(leaves, adaptive_level());
        use(corners, +1);
        std::vector<T> estimate = estimates(leaves, corners);
        std::string stopped_by = "tolerance";
        std::size_t splits_done = 0;
        double split_seconds = 0;   // the loop's time per split so far
        for (;;) {
            std::vector<std::size_t> splittable;
            bool above = false;
            // the marking: within 2^order of the largest splittable estimate (strategies.Metric.order)
            T largest = -std::numeric_limits<T>::infinity();
            for (std::size_t k = 0; k < estimate.size(); ++k)
                if (estimate[k] > s_.tolerance && leaves.level[k] < s_.max_depth) largest = std::max(largest, estimate[k]);
            const T marked = std::max(s_.tolerance, largest / std::pow(T(2), T(metric_.order)));
            for (std::size_t k = 0; k < estimate.size(); ++k) {
                if (!(estimate[k] > s_.tolerance)) continue;
                above = true;
                if (leaves.level[k] < s_.max_depth && estimate[k] >= marked) splittable.push_back(k);
            }
            if (splittable.empty()) {
                stopped_by = above ? "max depth" : "tolerance";
                break;
            }
            std::stable_sort(splittable.begin(), splittable.end(),
                             [&](std::size_t a, std::size_t b) { return estimate[a] > estimate[b]; });
            std::size_t take = splittable.size();
            if (s_.time_budget >= 0) {
                const double finish = finish_per_vertex() * double(used_);
                const double left = s_.time_budget - seconds_since(start_) - finish;
                double each = split_seconds;
                if (splits_done == 0) {   // before the first pass: a split lights about 19 / 2 new vertices
                    const double per_vertex = lighting_seconds_ / double(std::max<std::size_t>(n_vertices(), 1));
                    each = (per_vertex + finish_per_vertex()) * 19 * 0.5;
                }
                each = std::max(each, 1e-9);
                const double fits = left / each;
                if (fits < 1) {
                    stopped_by = "time";
                    break;
                }
                // at most half of what is left in one pass: a misprediction costs a fraction of the rest
                const double pass = splits_done == 0 ? fits : std::max(1.0, fits / 2);
                take = std::min<std::size_t>(take, static_cast<std::size_t>(pass));
            }
            std::vector<std::size_t> chosen(splittable.begin(), splittable.begin() + std::ptrdiff_t(take));
            const auto pass_start = std::chrono::steady_clock::now();
            Leaves kids;
            for (;;) {
                kids = split(leaves, chosen);
                if (used_after(corners, chosen, kids) <= s_.max_vertices) break;
                if (chosen.size() == 1) {
                    chosen.clear();
                    break;
                }
                chosen.resize(chosen.size() / 2);
            }
            if (chosen.empty()) {
                stopped_by = "vertex budget";
                break;
            }
            const std::vector<std::int32_t> kid_corners = ensure_vertices(kids, adaptive_level());
            const std::vector<T> kid_estimate = estimates(kids, kid_corners);
            std::vector<char> split_now(leaves.size(), 0);
            for (std::size_t k : chosen) split_now[k] = 1;
            Leaves next;
            std::vector<std::int32_t> next_corners;
            std::vector<T> next_estimate;
            for (std::size_t k = 0; k < leaves.size(); ++k) {
                if (split_now[k]) {
                    use(std::vector<std::int32_t>(corners.begin() + std::ptrdiff_t(8 * k),
                                                  corners.begin() + std::ptrdiff_t(8 * k + 8)), -1);
                    continue;
                }
                next.push(leaves, k);
                next_corners.insert(next_corners.end(), corners.begin() + std::ptrdiff_t(8 * k),
                                    corners.begin() + std::ptrdiff_t(8 * k + 8));
                next_estimate.push_back(estimate[k]);
            }
            use(kid_corners, +1);
            for (std::size_t k = 0; k < kids.size(); ++k) next.push(kids, k);
            next_corners.insert(next_corners.end(), kid_corners.begin(), kid_corners.end());
            next_estimate.insert(next_estimate.end(), kid_estimate.begin(), kid_estimate.end());
            leaves = std::move(next), corners = std::move(next_corners), estimate = std::move(next_estimate);
            ++passes_;
            const double pass_seconds = seconds_since(pass_start);
            split_seconds = (split_seconds * double(splits_done) + pass_seconds) / double(splits_done + chosen.size());
            splits_done += chosen.size();
        }
        return finish(leaves, corners, estimate, stopped_by, start_, passes_);
    }

    using Base::time_vertices;

  protected:
    // what this step reads of the steps below
    using Base::s_;
    using Base::metric_;
    using Base::scheme_;
    using Base::n_vertices;
    using Base::index_;
    using Base::lighting_seconds_;
    using Base::lattice_corner;
    using Base::bin_points;
    using Base::root_cells;
    using Base::children;
    using Base::split;
    using Base::ensure_vertices;
    using Base::adaptive_level;
    using Base::estimates;
    using Base::finish;

    double finish_per_vertex() const {
        if (s_.finish_seconds_per_vertex > 0) return s_.finish_seconds_per_vertex;
        // no build before this one to measure it: a tenth of a vertex's lighting
        return 0.1 * lighting_seconds_ / double(std::max<std::size_t>(n_vertices(), 1));
    }

    // Per lit vertex, how many leaves have it as a corner; used_ counts those with one at least.
    void use(const std::vector<std::int32_t>& corners, int delta) {
        if (uses_.size() < n_vertices()) uses_.resize(n_vertices(), 0);
        for (std::int32_t v : corners) {
            int& u = uses_[std::size_t(v)];
            if (u == 0 && delta > 0) ++used_;
            u += delta;
            if (u == 0 && delta < 0) --used_;
        }
    }

    // The used vertices if `chosen` leaves were replaced by `kids`: their new corners, the old ones the
    // kids take up again, less the chosen leaves' corners that no other leaf uses.
    std::size_t used_after(const std::vector<std::int32_t>& corners,
                           const std::vector<std::size_t>& chosen, const Leaves& kids) const {
        std::unordered_map<std::int32_t, int> delta;
        for (std::size_t k : chosen)
            for (int c = 0; c < 8; ++c) delta[corners[8 * k + std::size_t(c)]] -= 1;
        std::size_t fresh = 0;
        std::vector<Key> seen;
        for (std::size_t c = 0; c < kids.size(); ++c)
            for (int k = 0; k < 8; ++k) {
                std::int64_t q[3];
                lattice_corner(kids.level[c], &kids.ijk[3 * c], k, q);
                const Key key = key_of(q);
                const auto at = index_.find(key);
                if (at == index_.end()) seen.push_back(key);
                else delta[at->second] += 1;
            }
        std::sort(seen.begin(), seen.end());
        fresh = std::size_t(std::unique(seen.begin(), seen.end()) - seen.begin());
        std::ptrdiff_t change = std::ptrdiff_t(fresh);
        for (const auto& [v, d] : delta) {
            const int before = uses_[std::size_t(v)];
            change += std::ptrdiff_t(before + d > 0) - std::ptrdiff_t(before > 0);
        }
        return std::size_t(std::ptrdiff_t(used_) + change);
    }

    std::chrono::steady_clock::time_point start_;
    std::vector<int> uses_;           // per lit vertex: the leaves that have it as a corner
    std::size_t used_ = 0;            // the lit vertices with one at least
    std::size_t passes_ = 0;
};

}  // namespace shh::grid::detail

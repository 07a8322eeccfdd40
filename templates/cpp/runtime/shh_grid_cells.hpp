// shh_grid_cells.hpp: the grid builder's kept cells and their splits (shh::grid::detail).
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
#include <vector>

#include "shh_grid_inputs.hpp"

namespace shh::grid::detail {

struct Leaves {  // cells of the octree: level, coordinates at that level, and the triangles each meets
    std::vector<int> level;
    std::vector<std::int64_t> ijk;  // 3 per cell
    std::vector<std::vector<std::int32_t>> triangles;
    std::size_t size() const { return level.size(); }
    void push(const Leaves& from, std::size_t k) {
        level.push_back(from.level[k]);
        ijk.insert(ijk.end(), from.ijk.begin() + std::ptrdiff_t(3 * k), from.ijk.begin() + std::ptrdiff_t(3 * k + 3));
        triangles.push_back(from.triangles[k]);
    }
};

// Which cells the grid keeps (occupancy: receiver triangles and spheres, shading points, or every
// cell of a dense grid) and how they split: the root cells, the kept children of chosen leaves.
template <int L, typename T>
class Cells : public BuildInputs<L, T> {
  public:
    using Base = BuildInputs<L, T>;
    Cells(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : Base(lights, occupancy, s) {}

  protected:
    // what this step reads of the steps below
    using Base::s_;
    using Base::occupancy_;
    using Base::base_;
    using Base::cell_box;

    // The shading points' finest cells as sorted Morton codes: a point within a relative 1e-9 of the
    // finest step of a cell face counts in the cells on both sides (as the triangles' slack), so that a
    // lookup that rounds it either way finds a kept leaf. Timed as occupancy.
    void bin_points() {
        if (!s_.points || s_.dense) return;
        const auto start = std::chrono::steady_clock::now();
        const T finest = std::pow(T(2), T(s_.max_depth));
        std::int64_t limit[3];
        for (int a = 0; a < 3; ++a) limit[a] = std::int64_t(s_.root[a]) << s_.max_depth;
        codes_.clear();
        codes_.reserve(s_.n_points);
        for (std::size_t p = 0; p < s_.n_points; ++p) {
            std::int64_t first[3], last[3];
            bool inside = true;
            for (int a = 0; a < 3; ++a) {
                const T u = (s_.points[3 * p + a] - s_.lo[a]) / (base_[a] / finest);
                const T slack = T(1e-9) * std::max(T(1), std::abs(u));
                if (u < -slack || u > T(limit[a]) + slack) inside = false;
                first[a] = std::max<std::int64_t>(0, std::int64_t(std::floor(u - slack)));
                last[a] = std::min<std::int64_t>(limit[a] - 1, std::int64_t(std::floor(u + slack)));
            }
            if (!inside) continue;   // outside the box: no cell holds it
            for (std::int64_t i = first[0]; i <= last[0]; ++i)
                for (std::int64_t j = first[1]; j <= last[1]; ++j)
                    for (std::int64_t k = first[2]; k <= last[2]; ++k) {
                        const std::int64_t q[3] = {i, j, k};
                        codes_.push_back(morton(q));
                    }
        }
        std::sort(codes_.begin(), codes_.end());
        codes_.erase(std::unique(codes_.begin(), codes_.end()), codes_.end());
        occupancy_seconds_ += seconds_since(start);
    }

    bool holds_point(int level, const std::int64_t* ijk) const {
        const int shift = 3 * (s_.max_depth - level);
        const std::uint64_t first = morton(ijk) << shift, end = first + (std::uint64_t(1) << shift);
        const auto at = std::lower_bound(codes_.begin(), codes_.end(), first);
        return at != codes_.end() && *at < end;
    }

    // Whether the cell is kept: it holds a shading point, or it meets the receivers; `candidates` the
    // parent's triangles (or every one), and `met` gets those the cell meets (its children need test
    // no other).
    bool kept(int level, const std::int64_t* ijk, const std::vector<std::int32_t>* candidates,
              std::vector<std::int32_t>& met) const {
        if (s_.dense) return true;  // a dense grid keeps every cell, and no cell tests its triangles
        if (s_.points) return holds_point(level, ijk);
        T lo[3], hi[3], h[3];
        cell_box(level, ijk, lo, hi, h);
        const T slack = T(1e-9) * std::sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
        T centre[3], half[3];   // as occupancy.cells_meeting: on the domain's lattice
        for (int a = 0; a < 3; ++a) centre[a] = s_.lo[a] + (T(ijk[a]) + T(0.5)) * h[a], half[a] = h[a] / T(2);
        const auto test = [&](std::int32_t t) {
            const T* tri = occupancy_.triangles + 9 * std::size_t(t);
            if (in_triangle_range(tri, ijk, s_.lo, h, slack) && box_meets_triangle(centre, half, tri, slack))
                met.push_back(t);
        };
        if (candidates)
            for (std::int32_t t : *candidates) test(t);
        else
            for (std::size_t t = 0; t < occupancy_.n_triangles; ++t) test(std::int32_t(t));
        if (!met.empty()) return true;
        T box_half[3];
        for (int a = 0; a < 3; ++a) box_half[a] = (hi[a] - lo[a]) / T(2);
        const T sphere_slack = T(1e-9) * std::sqrt(box_half[0] * box_half[0] + box_half[1] * box_half[1] +
                                                   box_half[2] * box_half[2]);
        for (std::size_t k = 0; k < occupancy_.n_spheres; ++k)
            if (box_meets_sphere(lo, hi, occupancy_.spheres + 4 * k, sphere_slack)) return true;
        return false;
    }

    Leaves root_cells() {
        const auto start = std::chrono::steady_clock::now();
        // each triangle binned into the root cells its bounding box may reach (a superset: kept
        // tests each candidate exactly), so that a root cell tests its own triangles, not all
        const std::int64_t R[3] = {s_.root[0], s_.root[1], s_.root[2]};
        std::vector<std::vector<std::int32_t>> bins(std::size_t(R[0] * R[1] * R[2]));
        const bool triangles = !s_.dense && !s_.points;
        for (std::size_t t = 0; triangles && t < occupancy_.n_triangles; ++t) {
            const T* tri = occupancy_.triangles + 9 * t;
            std::int64_t first[3], last[3];
            for (int a = 0; a < 3; ++a) {
                const T lo = std::min({tri[a], tri[3 + a], tri[6 + a]}), hi = std::max({tri[a], tri[3 + a], tri[6 + a]});
                const T margin = T(1e-6);
                first[a] = std::int64_t(std::floor(std::max(T(-1), (lo - s_.lo[a]) / base_[a] - margin)));
                last[a] = std::int64_t(std::floor(std::min(T(R[a]), (hi - s_.lo[a]) / base_[a] + margin)));
                first[a] = std::max<std::int64_t>(first[a], 0), last[a] = std::min<std::int64_t>(last[a], R[a] - 1);
            }
            for (std::int64_t i = first[0]; i <= last[0]; ++i)
                for (std::int64_t j = first[1]; j <= last[1]; ++j)
                    for (std::int64_t k = first[2]; k <= last[2]; ++k)
                        bins[std::size_t((i * R[1] + j) * R[2] + k)].push_back(std::int32_t(t));
        }
        Leaves out;
        for (std::int64_t i = 0; i < s_.root[0]; ++i)
            for (std::int64_t j = 0; j < s_.root[1]; ++j)
                for (std::int64_t k = 0; k < s_.root[2]; ++k) {
                    const std::int64_t ijk[3] = {i, j, k};
                    std::vector<std::int32_t> met;
                    if (kept(0, ijk, &bins[std::size_t((i * R[1] + j) * R[2] + k)], met)) {
                        out.level.push_back(0);
                        out.ijk.insert(out.ijk.end(), ijk, ijk + 3);
                        out.triangles.push_back(std::move(met));
                    }
                }
        occupancy_seconds_ += seconds_since(start);
        return out;
    }

    // The kept children of `parents` (all at one level or not), in parent order, corners x fastest.
    Leaves children_of(const Leaves& parents, const std::vector<std::size_t>& which) {
        const auto start = std::chrono::steady_clock::now();
        Leaves out;
        for (std::size_t k : which) {
            for (const auto& bit : corner_bits) {
                const std::int64_t ijk[3] = {2 * parents.ijk[3 * k] + bit[0], 2 * parents.ijk[3 * k + 1] + bit[1],
                                             2 * parents.ijk[3 * k + 2] + bit[2]};
                std::vector<std::int32_t> met;
                if (kept(parents.level[k] + 1, ijk, &parents.triangles[k], met)) {
                    out.level.push_back(parents.level[k] + 1);
                    out.ijk.insert(out.ijk.end(), ijk, ijk + 3);
                    out.triangles.push_back(std::move(met));
                }
            }
        }
        occupancy_seconds_ += seconds_since(start);
        return out;
    }

    Leaves children(const Leaves& cells) {
        std::vector<std::size_t> all(cells.size());
        for (std::size_t k = 0; k < all.size(); ++k) all[k] = k;
        return children_of(cells, all);
    }

    // grid.py _split: the chosen leaves' children, grouped by the parents' level (ascending), each
    // group in the order chosen.
    Leaves split(const Leaves& leaves, const std::vector<std::size_t>& chosen) {
        std::vector<int> levels;
        for (std::size_t k : chosen) levels.push_back(leaves.level[k]);
        std::sort(levels.begin(), levels.end());
        levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
        Leaves out;
        for (int lv : levels) {
            std::vector<std::size_t> group;
            for (std::size_t k : chosen)
                if (leaves.level[k] == lv) group.push_back(k);
            const Leaves kids = children_of(leaves, group);
            for (std::size_t k = 0; k < kids.size(); ++k) out.push(kids, k);
        }
        return out;
    }

    std::vector<std::uint64_t> codes_;   // the shading points' finest cells (Morton, sorted)
    double occupancy_seconds_ = 0;
};

}  // namespace shh::grid::detail

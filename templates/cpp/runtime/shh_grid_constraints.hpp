// shh_grid_constraints.hpp: the grid builder's slope limiter and hanging-vertex rules (shh::grid::detail).
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <unordered_map>
#include <vector>

#include "shh_grid_estimates.hpp"

namespace shh::grid::detail {

// What makes a finished grid continuous and stable: the slope limiter (grid.limit_slopes), twists
// estimated per vertex (grid.vertex_twists), and hanging vertices, either subdivided into virtual
// leaves with derived vertices (grid.subdivide_hanging) or constrained to the coarser leaf's
// interpolant (grid.constrain_hanging_vertices).
template <int L, typename T>
class Constraints : public Estimates<L, T> {
  public:
    using Base = Estimates<L, T>;
    Constraints(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : Base(lights, occupancy, s) {}

  protected:
    // what this step reads of the steps below
    using Base::B;
    using Base::s_;
    using Base::scheme_;
    using Base::scale_;
    using Base::base_;
    using Base::cell_box;
    using Base::kept;
    using Base::interpolant_;

    // grid.vertex_twists: per lit vertex (the first V), the mean over the coarsest real leaves (level, ijk,
    // corners) it is a corner of of each
    // leaf's estimate there (the jet's estimated twists: differences of the gradients along the leaf's
    // edges), into g.twists. Stored per vertex, so that the grid stays continuous across depths.
    void vertex_twists(Grid<T>& g, std::size_t V, const std::vector<std::int32_t>& level,
                       const std::vector<std::int32_t>& leaf_ijk, const std::vector<std::int32_t>& corners) const {
        const std::size_t Q = 3 * B, n = level.size();
        std::vector<int> coarsest(V, std::numeric_limits<int>::max());
        for (std::size_t c = 0; c < n; ++c)
            for (int k = 0; k < 8; ++k) {
                const std::size_t v = std::size_t(corners[8 * c + k]);
                coarsest[v] = std::min(coarsest[v], int(level[c]));
            }
        std::vector<T> sums(V * 3 * Q, T(0));
        std::vector<int> counts(V, 0);
        constexpr int pairs[3][2] = {{1, 2}, {0, 2}, {0, 1}};   // f_yz, f_xz, f_xy
        for (std::size_t c = 0; c < n; ++c) {
            T lo[3], hi[3], h[3];
            const std::int64_t ijk[3] = {leaf_ijk[3 * c], leaf_ijk[3 * c + 1], leaf_ijk[3 * c + 2]};
            cell_box(level[c], ijk, lo, hi, h);
            const std::int32_t* k8 = &corners[8 * c];
            for (int k = 0; k < 8; ++k) {
                const std::size_t v = std::size_t(k8[k]);
                if (coarsest[v] != level[c]) continue;
                ++counts[v];
                for (int e = 0; e < 3; ++e) {
                    const int b = pairs[e][0], a = pairs[e][1];
                    const T* gb_hi = &g.gradients[std::size_t(k8[k | (1 << a)]) * 3 * Q];
                    const T* gb_lo = &g.gradients[std::size_t(k8[k & ~(1 << a)]) * 3 * Q];
                    const T* ga_hi = &g.gradients[std::size_t(k8[k | (1 << b)]) * 3 * Q];
                    const T* ga_lo = &g.gradients[std::size_t(k8[k & ~(1 << b)]) * 3 * Q];
                    for (std::size_t q = 0; q < Q; ++q)
                        sums[(v * Q + q) * 3 + std::size_t(e)] +=
                            T(0.5) * ((gb_hi[3 * q + b] - gb_lo[3 * q + b]) / h[a] + (ga_hi[3 * q + a] - ga_lo[3 * q + a]) / h[b]);
                }
            }
        }
        for (std::size_t v = 0; v < V; ++v)
            for (std::size_t j = 0; j < 3 * Q; ++j) sums[v * 3 * Q + j] /= T(counts[v]);
        g.twists = std::move(sums);
    }

    // Per stored vertex (the first V), the level of the coarsest leaf that has it as a corner.
    std::vector<int> coarsest_level(const Grid<T>& g, std::size_t V) const {
        std::vector<int> coarsest(V, s_.max_depth + 1);
        for (std::size_t c = 0; c < g.leaf_level.size(); ++c)
            for (int k = 0; k < 8; ++k) {
                const std::size_t v = std::size_t(g.leaf_corners[8 * c + k]);
                if (v < V) coarsest[v] = std::min(coarsest[v], int(g.leaf_level[c]));
            }
        return coarsest;
    }

    // grid.limit_slopes: per vertex and channel theta = min(1, bound S / sum_a h_a G_a), h the size of the
    // coarsest leaf using the vertex, S and G_a the shaded sizes of its value and a-derivative; stored
    // twists [f_yz, f_xz, f_xy] either add their reach h_b h_c T_bc to the same denominator (joint) or add
    // twist_weight of it (separate) or nothing (gradients) and get a theta of their own, min(1, bound S /
    // sum h_b h_c T_bc). Under gradients, estimated twists come after this, from the limited gradients.
    std::size_t limit_slopes(Grid<T>& g, const std::vector<int>& coarsest) const {
        std::size_t limited = 0;
        const bool joint = s_.twist_limit == TwistLimit::joint;
        for (std::size_t v = 0; v < coarsest.size(); ++v) {
            if (coarsest[v] > s_.max_depth) continue;
            const T scale = std::pow(T(2), T(coarsest[v]));
            bool any = false;
            for (int c = 0; c < 3; ++c) {
                const T* sc = scale_ + c * L;
                const T* value = &g.values[(v * 3 + c) * B];
                T* gradient = &g.gradients[(v * 3 + c) * B * 3];
                // the value's and the three derivatives' shaded sizes in one pass over the rows
                T* twist = g.twists.empty() ? nullptr : &g.twists[(v * 3 + c) * B * 3];
                T size = 0, axis_size[3] = {0, 0, 0}, twist_size[3] = {0, 0, 0};
                for (int l = 0; l < L; ++l) {
                    T s0 = 0, s1[3] = {0, 0, 0}, s2[3] = {0, 0, 0};
                    for (int i = l * l; i < (l + 1) * (l + 1); ++i) {
                        s0 += value[i] * value[i];
                        for (int a = 0; a < 3; ++a) s1[a] += gradient[3 * i + a] * gradient[3 * i + a];
                        if (twist)
                            for (int a = 0; a < 3; ++a) s2[a] += twist[3 * i + a] * twist[3 * i + a];
                    }
                    size += sc[l] * std::sqrt(s0);
                    for (int a = 0; a < 3; ++a) axis_size[a] += sc[l] * std::sqrt(s1[a]);
                    if (twist)
                        for (int a = 0; a < 3; ++a) twist_size[a] += sc[l] * std::sqrt(s2[a]);
                }
                // the derivative data's reach across the leaf: h_a G_a, and for stored twists
                // [f_yz, f_xz, f_xy] h_b h_c T_bc
                const T h[3] = {base_[0] / scale, base_[1] / scale, base_[2] / scale};
                T reach = 0, twist_reach = 0;
                for (int a = 0; a < 3; ++a) reach += h[a] * axis_size[a];
                if (twist) twist_reach = h[1] * h[2] * twist_size[0] + h[0] * h[2] * twist_size[1] + h[0] * h[1] * twist_size[2];
                if (joint) reach += twist_reach;
                else if (s_.twist_limit == TwistLimit::separate) reach += T(twist_weight) * twist_reach;
                const T bound = T(scheme_.slope_bound) * size;
                const T theta = reach > 0 ? std::min(T(1), bound / reach) : T(1);
                const T theta_twist = joint ? theta : (twist_reach > 0 ? std::min(T(1), bound / twist_reach) : T(1));
                if (theta < T(1)) {
                    any = true;
                    for (std::size_t q = 0; q < 3 * B; ++q) gradient[q] *= theta;
                }
                if (twist && theta_twist < T(1)) {
                    any = true;
                    for (std::size_t q = 0; q < 3 * B; ++q) twist[q] *= theta_twist;
                }
            }
            limited += any;
        }
        return limited;
    }

    // --- hanging vertices, subdivided (strategies.HANGING_RULES "subdivide", grid.subdivide_hanging) ----
    //
    // A leaf on whose boundary a stored lit vertex lies without being its corner is split into 8
    // virtual children, for lookup only: their new corners are the lit vertices there (their own data)
    // or new vertices derived from the leaf's interpolant (its jet), one record per leaf and position.
    // Children that still have such a vertex on their boundary split again, coarsest level first. No
    // lit vertex then hangs, and a derived one agrees with every leaf whose face it lies on (on a face
    // the interpolant depends only on the face's corners' in-face data, which the jet reproduces).
    struct VirtualLeaf {
        int level;
        std::int64_t ijk[3];
        std::int32_t corners[8];
        std::int64_t real;                    // the real leaf it comes from
        std::vector<std::int32_t> hanging;    // lit vertices on its boundary that are not its corners
        bool split = false;
    };

    struct Derived {                          // a derived vertex: leaf `leaf`'s interpolant at t = half / 2
        std::int32_t leaf;
        int half[3];
    };

    static bool on_box_not_corner(const std::int64_t* q, const std::int64_t* first, std::int64_t size) {
        bool inside = true, corner = true;
        for (int a = 0; a < 3; ++a) {
            inside = inside && q[a] >= first[a] && q[a] <= first[a] + size;
            corner = corner && (q[a] == first[a] || q[a] == first[a] + size);
        }
        return inside && !corner;
    }

    // The virtual leaves (real leaves first, in order) with the derived vertices' recipes in derived_.
    std::vector<VirtualLeaf> subdivision(Grid<T>& g, const std::vector<std::int64_t>& lattice, const Leaves& real) {
        const int D = s_.max_depth;
        const std::size_t V = lattice.size() / 3, n = g.leaf_level.size();
        std::vector<VirtualLeaf> leaves(n);
        std::vector<int> levels;
        for (std::size_t c = 0; c < n; ++c) {
            VirtualLeaf& x = leaves[c];
            x.level = g.leaf_level[c], x.real = std::int64_t(c);
            for (int a = 0; a < 3; ++a) x.ijk[a] = g.leaf_ijk[3 * c + a];
            for (int k = 0; k < 8; ++k) x.corners[k] = g.leaf_corners[8 * c + k];
            levels.push_back(x.level);
        }
        std::sort(levels.begin(), levels.end());
        levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
        // each lit vertex, found in the leaves that hold a point half a finest step from it diagonally
        for (int level : levels) {
            std::unordered_map<Key, std::int32_t> at_level;
            for (std::size_t c = 0; c < n; ++c)
                if (leaves[c].level == level) at_level.emplace(key_of(leaves[c].ijk), std::int32_t(c));
            const int shift = D - level;
            const std::int64_t limit[3] = {std::int64_t(s_.root[0]) << level, std::int64_t(s_.root[1]) << level,
                                           std::int64_t(s_.root[2]) << level};
            for (std::size_t v = 0; v < V; ++v) {
                const std::int64_t* q = &lattice[3 * v];
                const std::int64_t mask = (std::int64_t(1) << shift) - 1;
                if (!((q[0] & mask) || (q[1] & mask) || (q[2] & mask))) continue;   // a corner at this level
                for (const auto& bit : corner_bits) {
                    std::int64_t ijk[3];
                    if (!octant_cell(q, bit, shift, limit, ijk)) continue;
                    const auto found = at_level.find(key_of(ijk));
                    if (found == at_level.end()) continue;
                    auto& list = leaves[std::size_t(found->second)].hanging;
                    if (list.empty() || list.back() != std::int32_t(v)) list.push_back(std::int32_t(v));
                }
            }
        }
        std::unordered_map<Key, std::int32_t> lit;
        for (std::size_t v = 0; v < V; ++v) lit.emplace(key_of(&lattice[3 * v]), std::int32_t(v));
        std::vector<std::vector<std::int32_t>> by_level(std::size_t(D) + 2);
        for (std::size_t c = 0; c < n; ++c)
            if (!leaves[c].hanging.empty()) by_level[std::size_t(leaves[c].level)].push_back(std::int32_t(c));
        derived_.clear();
        for (int level = 0; level < D; ++level)
            for (std::size_t at = 0; at < by_level[std::size_t(level)].size(); ++at) {
                const std::int32_t id = by_level[std::size_t(level)][at];
                const int shift = D - level - 1;
                // the children that the grid keeps (they meet a receiver or hold a shading point): no
                // other is ever looked up, so none other is made, nor the vertices only it would use
                bool keep[8];
                bool wanted[27] = {};
                for (int m = 0; m < 8; ++m) {
                    std::int64_t ijk[3];
                    for (int a = 0; a < 3; ++a) ijk[a] = 2 * leaves[std::size_t(id)].ijk[a] + corner_bits[m][a];
                    std::vector<std::int32_t> met;
                    keep[m] = kept(level + 1, ijk, &real.triangles[std::size_t(leaves[std::size_t(id)].real)], met);
                    if (keep[m])
                        for (int k = 0; k < 8; ++k)
                            wanted[(corner_bits[m][0] + corner_bits[k][0]) + 3 * (corner_bits[m][1] + corner_bits[k][1]) +
                                   9 * (corner_bits[m][2] + corner_bits[k][2])] = true;
                }
                std::int32_t local[27];
                for (int p = 0; p < 27; ++p) {
                    const int abc[3] = {p % 3, (p / 3) % 3, p / 9};
                    if (abc[0] % 2 == 0 && abc[1] % 2 == 0 && abc[2] % 2 == 0) {
                        local[p] = leaves[std::size_t(id)].corners[abc[0] / 2 + 2 * (abc[1] / 2) + 4 * (abc[2] / 2)];
                        continue;
                    }
                    local[p] = -1;
                    if (!wanted[p]) continue;
                    std::int64_t q[3];
                    for (int a = 0; a < 3; ++a) q[a] = (2 * leaves[std::size_t(id)].ijk[a] + abc[a]) << shift;
                    const auto found = lit.find(key_of(q));
                    if (found != lit.end()) {
                        local[p] = found->second;
                    } else {
                        local[p] = std::int32_t(V + derived_.size());
                        derived_.push_back(Derived{id, {abc[0], abc[1], abc[2]}});
                    }
                }
                for (int m = 0; m < 8; ++m) {
                    if (!keep[m]) continue;
                    VirtualLeaf child;
                    const VirtualLeaf& x = leaves[std::size_t(id)];
                    child.level = x.level + 1, child.real = x.real;
                    std::int64_t first[3];
                    for (int a = 0; a < 3; ++a) {
                        child.ijk[a] = 2 * x.ijk[a] + corner_bits[m][a];
                        first[a] = child.ijk[a] << shift;
                    }
                    for (int k = 0; k < 8; ++k) {
                        const int p = (corner_bits[m][0] + corner_bits[k][0]) + 3 * (corner_bits[m][1] + corner_bits[k][1]) +
                                      9 * (corner_bits[m][2] + corner_bits[k][2]);
                        child.corners[k] = local[p];
                    }
                    for (std::int32_t v : x.hanging)
                        if (on_box_not_corner(&lattice[3 * std::size_t(v)], first, std::int64_t(1) << shift))
                            child.hanging.push_back(v);
                    const bool more = !child.hanging.empty();
                    leaves.push_back(std::move(child));
                    if (more) by_level[std::size_t(level) + 1].push_back(std::int32_t(leaves.size() - 1));
                }
                leaves[std::size_t(id)].split = true;
            }
        // the leaves of the lookup: those not split, real ones first
        std::vector<std::int32_t> level_out, ijk_out, corners_out;
        std::vector<T> estimate_out;
        for (const VirtualLeaf& x : leaves) {
            if (x.split) continue;
            level_out.push_back(x.level);
            for (int a = 0; a < 3; ++a) ijk_out.push_back(std::int32_t(x.ijk[a]));
            corners_out.insert(corners_out.end(), x.corners, x.corners + 8);
            if (!g.leaf_estimate.empty()) estimate_out.push_back(g.leaf_estimate[std::size_t(x.real)]);
        }
        Grid<T>& out = g;
        out.leaf_level = std::move(level_out), out.leaf_ijk = std::move(ijk_out), out.leaf_corners = std::move(corners_out);
        if (!g.leaf_estimate.empty()) out.leaf_estimate = std::move(estimate_out);
        return leaves;
    }

    // The derived vertices' data, in the order they were made (each from a leaf whose corners are
    // lit or derived before it).
    void derive_vertices(Grid<T>& g, const std::vector<VirtualLeaf>& leaves, const std::vector<std::int64_t>& lattice) {
        const std::size_t V = lattice.size() / 3, Q = 3 * B, n = derived_.size();
        const T finest = std::pow(T(2), T(s_.max_depth));
        g.positions.resize(3 * (V + n));
        g.values.resize(Q * (V + n));
        if (!g.gradients.empty()) g.gradients.resize(3 * Q * (V + n));
        if (!g.twists.empty()) g.twists.resize(3 * Q * (V + n));
        std::vector<T> out(7 * Q);
        for (std::size_t k = 0; k < n; ++k) {
            const Derived& r = derived_[k];
            const VirtualLeaf& x = leaves[std::size_t(r.leaf)];
            T lo[3], hi[3], h[3];
            cell_box(x.level, x.ijk, lo, hi, h);
            const T t[3] = {T(r.half[0]) / 2, T(r.half[1]) / 2, T(r.half[2]) / 2};
            const int shift = s_.max_depth - x.level - 1;
            for (int a = 0; a < 3; ++a)
                g.positions[3 * (V + k) + std::size_t(a)] =
                    s_.lo[a] + T((2 * x.ijk[a] + r.half[a]) << shift) * (base_[a] / finest);
            interpolant_.jet(g, x.corners, h, t, out.data(), !g.gradients.empty());
            const std::size_t v = V + k;
            std::copy_n(out.data(), Q, &g.values[v * Q]);
            if (!g.gradients.empty())
                for (std::size_t q = 0; q < Q; ++q)
                    for (int a = 0; a < 3; ++a) {
                        g.gradients[(v * Q + q) * 3 + std::size_t(a)] = out[(1 + std::size_t(a)) * Q + q];
                        if (!g.twists.empty()) g.twists[(v * Q + q) * 3 + std::size_t(a)] = out[(4 + std::size_t(a)) * Q + q];
                    }
            g.constrained.push_back(std::int32_t(v));
        }
        g.stats.derived_vertices = n;
    }

    // --- hanging vertices, constrained (strategies.HANGING_RULES "constrain", grid.constrain_hanging_vertices) --

    void constrain_hanging_vertices(Grid<T>& g) {
        if (!scheme_.continuous) return;
        const int D = s_.max_depth;
        const std::size_t V = g.positions.size() / 3, n = g.leaf_level.size();
        const T finest = std::pow(T(2), T(D));
        std::vector<std::int64_t> lattice(3 * V);
        for (std::size_t v = 0; v < V; ++v)
            for (int a = 0; a < 3; ++a)
                lattice[3 * v + a] = std::int64_t(std::llround((g.positions[3 * v + a] - s_.lo[a]) / (base_[a] / finest)));
        std::vector<int> levels(g.leaf_level.begin(), g.leaf_level.end());
        std::sort(levels.begin(), levels.end());
        levels.erase(std::unique(levels.begin(), levels.end()), levels.end());
        std::vector<std::int32_t> best_leaf(V, -1);
        std::vector<int> best_level(V, D + 1);
        for (int level : levels) {
            std::unordered_map<Key, std::int32_t> at_level;
            for (std::size_t c = 0; c < n; ++c)
                if (g.leaf_level[c] == level) {
                    const std::int64_t ijk[3] = {g.leaf_ijk[3 * c], g.leaf_ijk[3 * c + 1], g.leaf_ijk[3 * c + 2]};
                    at_level.emplace(key_of(ijk), std::int32_t(c));
                }
            const int shift = D - level;
            const std::int64_t limit[3] = {std::int64_t(s_.root[0]) << level, std::int64_t(s_.root[1]) << level,
                                           std::int64_t(s_.root[2]) << level};
            for (std::size_t v = 0; v < V; ++v) {
                const std::int64_t* q = &lattice[3 * v];
                const bool off_corner = (q[0] % (std::int64_t(1) << shift)) || (q[1] % (std::int64_t(1) << shift)) ||
                                        (q[2] % (std::int64_t(1) << shift));
                if (!off_corner || !(level < best_level[v])) continue;
                for (const auto& bit : corner_bits) {
                    std::int64_t ijk[3];
                    if (!octant_cell(q, bit, shift, limit, ijk)) continue;
                    const auto found = at_level.find(key_of(ijk));
                    if (found != at_level.end() && level < best_level[v]) {
                        best_leaf[v] = found->second;
                        best_level[v] = level;
                    }
                }
            }
        }
        // coarsest leaves first: a hanging vertex's leaf's corners are final when it is set
        const std::size_t Q = 3 * B;
        std::vector<T> out(7 * Q);
        for (int level : levels)
            for (std::size_t v = 0; v < V; ++v) {
                if (best_leaf[v] < 0 || best_level[v] != level) continue;
                g.constrained.push_back(std::int32_t(v));
                const std::size_t c = std::size_t(best_leaf[v]);
                T lo[3], hi[3], h[3], t[3];
                const std::int64_t ijk[3] = {g.leaf_ijk[3 * c], g.leaf_ijk[3 * c + 1], g.leaf_ijk[3 * c + 2]};
                cell_box(g.leaf_level[c], ijk, lo, hi, h);
                for (int a = 0; a < 3; ++a) t[a] = std::min(std::max((g.positions[3 * v + a] - lo[a]) / h[a], T(0)), T(1));
                const bool hermite = s_.scheme != Scheme::trilinear;
                interpolant_.jet(g, &g.leaf_corners[8 * c], h, t, out.data(), hermite);
                std::copy_n(out.data(), Q, &g.values[v * Q]);
                if (hermite)
                    for (std::size_t q = 0; q < Q; ++q)
                        for (int a = 0; a < 3; ++a) {
                            g.gradients[(v * Q + q) * 3 + std::size_t(a)] = out[(1 + std::size_t(a)) * Q + q];
                            if (!g.twists.empty())
                                g.twists[(v * Q + q) * 3 + std::size_t(a)] = out[(4 + std::size_t(a)) * Q + q];
                        }
            }
        std::sort(g.constrained.begin(), g.constrained.end());
    }

    std::vector<Derived> derived_;
};

}  // namespace shh::grid::detail

// shh_grid.hpp: the lighting grid builder (namespace shh::grid): uniform and adaptive SH lighting grids of spherical lights.
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py), with the
// headers of its steps (shh_grid_*.hpp, templates/cpp/runtime/) and shh_grid_enums.hpp, the policy
// header that derive.codegen.grid generates from derive/scene/grid/strategies.py (in place: add
// generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
//
// Header-only, C++17, T = float or double, L = 1 .. the lighting kernels' bands; part of the shh::shh
// CMake target; link with -pthread. Python's derive.scene.grid.grid.GridBuilder is the same algorithm (the
// test oracle); `shh scene` runs this one.
//
//   Grid<T> build_uniform<L, T>(const LightsView<T>&, const OccupancyView<T>&, const Settings<T>&, int depth);
//   Grid<T> build_adaptive<L, T>(const LightsView<T>&, const OccupancyView<T>&, const Settings<T>&);
//
// Inputs: spherical lights (centre, radius, RGB radiance, clearance to the receivers), occupancy
// (receiver triangles and spheres: the cells kept), the box and root lattice, the metric and the
// interpolation scheme, the shading band weights, tolerance, maximum depth, budgets (vertices,
// seconds), culling and threads (shh_grid_settings.hpp). Outputs (Grid<T>): leaves, vertices with their
// RGB coefficients, gradients and twists, the hanging vertices set from coarser leaves, and the build's
// figures. The same inputs give the same bytes with any thread count (a time budget excepted: it reads
// the clock). Bad inputs throw shh::grid::BuildError naming them. shh_grid_lookup.hpp reads the grid once
// packed (derive/scene/grid/packed.py).
//
// The algorithm is derive/scene/grid/grid.py's GridBuilder (the NumPy oracle), step for step, so that the
// two give the same leaves and vertices (tests/test_grid_builder.py): the same cell order (root
// cells i, j, k with k fastest; children in corner order, x fastest), vertices numbered as they are
// created (each batch in the order of its lattice keys), the same culling, guard shells, reductions,
// split order (largest estimate first, ties in leaf order), budgets, slope limiter and hanging-vertex
// constraints. Each vertex's lighting is one pass over the lights in their order, whichever thread
// computes it, so the bytes do not depend on the thread count.
//
// The steps, one header each, each class built on the one before (shh::grid::detail):
//   shh_grid_inputs.hpp       BuildInputs   the checked inputs, the policies, the lattice
//   shh_grid_cells.hpp        Cells         the kept cells (occupancy) and their children
//   shh_grid_vertices.hpp     Vertices      lighting the new vertices (culling, shells, threads)
//   shh_grid_estimates.hpp    Estimates     each cell's error estimate by the metric
//   shh_grid_constraints.hpp  Constraints   the slope limiter, twists per vertex, hanging vertices
//   shh_grid_finish.hpp       Finishing     the returned grid and its figures
//   shh_grid_refine.hpp       Builder       the refinement: uniform depth or adaptive passes
#pragma once

#include <cstddef>

#include "shh_grid_lookup.hpp"
#include "shh_grid_refine.hpp"
#include "shh_grid_settings.hpp"
#include "shh_lighting.hpp"

namespace shh::grid {

// The grids of derive.scene.grid.grid.GridBuilder: every kept cell split to `depth` (gradient-level
// vertices, no Hessian), or the adaptive octree by the settings' metric, tolerance and budgets.
// Throws BuildError (a std::invalid_argument) naming a bad input.
template <int L, typename T>
Grid<T> build_uniform(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& settings,
                      int depth) {
    return detail::Builder<L, T>(lights, occupancy, settings).uniform(depth);
}

template <int L, typename T>
Grid<T> build_adaptive(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& settings) {
    return detail::Builder<L, T>(lights, occupancy, settings).adaptive();
}

// Seconds to light `n` points as a vertex of a grid of these settings at `level` (see Builder::time_vertices).
template <int L, typename T>
double time_vertices(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& settings,
                     const T* points, std::size_t n, Level level) {
    return detail::Builder<L, T>(lights, occupancy, settings).time_vertices(points, n, level);
}

}  // namespace shh::grid
// shh_grid_settings.hpp: what the grid builder takes and gives (shh::grid): lights, occupancy, Settings, Grid.
//
// Copied as it is into generated/cpp by derive.codegen (the rule in derive/codegen/grid.py); it includes
// shh_grid_enums.hpp, generated there by derive.codegen.grid from derive/scene/grid/strategies.py (in place:
// add generated/cpp to the include path). Plain C++17: edit it here, not in generated/.
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "shh_grid_enums.hpp"

namespace shh::grid {

// A bad input: the message names it. The builder checks everything before it starts.
struct BuildError : std::invalid_argument {
    using std::invalid_argument::invalid_argument;
};

// Spherical lights: centres (n, 3), radii (n), RGB radiance (n, 3), clearance (n): each light's
// distance to the nearest receiver (> its radius: no light touches a receiver).
template <typename T>
struct LightsView {
    const T* centers = nullptr;
    const T* radii = nullptr;
    const T* radiance = nullptr;
    const T* clearance = nullptr;
    std::size_t count = 0;
};

// Where the receivers are: triangles (n, 3 corners, 3) and sphere surfaces (n, centre + radius).
// A cell is kept when it meets one (closed sets, a relative slack of 1e-9 of its diagonal).
template <typename T>
struct OccupancyView {
    const T* triangles = nullptr;
    std::size_t n_triangles = 0;
    const T* spheres = nullptr;
    std::size_t n_spheres = 0;
};

// One build's settings: the builder reads them, and the extension's C table (shh_native_abi.h) passes
// them as they are (derive.scene.grid.native_grid fills them, through shh_native.grid_inputs, from the
// scene's [grid] settings); the enums' ids are those of shh_grid_enums.hpp. Pointers are borrowed.
template <typename T>
struct Settings {
    T lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};   // the box
    int root[3] = {1, 1, 1};                  // root cells per axis
    int max_depth = 0;
    Metric metric = Metric::diagonal;
    Scheme scheme = Scheme::taylor_blend;
    const T* band_weights = nullptr;          // (3, L): W_cl, the shading weights the estimates and the limiter use
    T tolerance = T(0);                       // adaptive: split while an estimate exceeds it
    std::size_t max_vertices = 0;             // adaptive: lit vertices at most
    double time_budget = -1;                  // adaptive: seconds (< 0: none)
    double finish_seconds_per_vertex = 0;     // adaptive with a time budget: what finishing a vertex cost before
    const T* cull_peaks = nullptr;            // per light: max_c radiance_c K_c; null: no culling
    T cull_tolerance = T(0);
    T shell_floor = T(1.25);                  // the smallest guard shell, in light radii
    bool slope_limiter = true;                // false: keep every vertex's derivative data (to measure what it does)
    bool shell_support = true;                // false: shells of min(clearance, floor r) only (to measure what it does)
    bool dense = false;                       // uniform: every cell of the box, occupied or not (the paper's dense grid)
    int threads = 1;                          // 0: every core
    // Shading points (n, 3): when given, a cell is kept where one lies in it (the camera's first hits,
    // the paper's occupancy) instead of where it meets a receiver's triangles or spheres.
    const T* points = nullptr;
    std::size_t n_points = 0;
    Hanging hanging = Hanging::subdivide;     // continuous schemes: how hanging vertices are made continuous
    TwistLimit twist_limit = TwistLimit::joint;
    TwistSource twist_source = TwistSource::estimated;   // hermite adaptive: twists lit per vertex or estimated per cell
    T hessian_reach = T(0);                   // Hessian-level vertices: lights beyond this many supports lit at
                                              // the gradient level (0: every light with its Hessian)
    T display_exposure = T(0);                // display-referred metrics: the tone map's exposure (0: radiance)
    T display_gamma = T(2.2);                 // and its gamma
};

// standard layout: the ABI between the extension and the kernel libraries holds a Settings<double>
static_assert(std::is_standard_layout_v<Settings<double>>, "Settings crosses the extension's C table");

struct Stats {
    std::size_t evaluated_vertices = 0, evaluated_pairs = 0, skipped_pairs = 0, limited_vertices = 0;
    std::size_t used_vertices = 0;      // lit vertices some leaf uses (the stored lit ones)
    std::size_t derived_vertices = 0;   // stored vertices set from a coarser leaf's interpolant (not lit)
    std::size_t real_leaves = 0;        // leaves of the refinement (the rest: virtual, split for lookup only)
    std::size_t oracle_pairs = 0;       // light-point pairs the oracle metric lit at its sample points
    std::size_t passes = 0;             // refinement passes
    double build_seconds = 0, lighting_seconds = 0, occupancy_seconds = 0, finish_seconds = 0;
    double estimate_seconds = 0;        // of build_seconds, in the cells' estimates
    double max_estimate = std::numeric_limits<double>::quiet_NaN();
    std::string stopped_by;
};

// A built grid: the arrays of derive.scene.grid.grid.Grid, row-major. B = L*L.
template <typename T>
struct Grid {
    int bands = 0;
    std::vector<T> positions;       // (V, 3)
    std::vector<T> values;          // (V, 3, B)
    std::vector<T> gradients;       // (V, 3, B, 3); empty for trilinear
    std::vector<T> twists;          // (V, 3, B, 3) [f_yz, f_xz, f_xy]: adaptive grids of a scheme that stores them
    std::vector<std::int32_t> leaf_level;     // (n,)
    std::vector<std::int32_t> leaf_ijk;       // (n, 3) at the leaf's level
    std::vector<std::int32_t> leaf_corners;   // (n, 8), corner k = i + 2j + 4l
    std::vector<T> leaf_estimate;             // (n,); empty for a uniform grid
    std::vector<std::int32_t> constrained;    // the vertices set from a coarser leaf's interpolant (hanging or derived)
    Stats stats;
};

}  // namespace shh::grid

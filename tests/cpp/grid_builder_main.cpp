// The C++ grid builder's entry points given bad inputs (tests/test_grid_builder.py): each case
// must throw shh::grid::BuildError naming what is wrong, never crash. Prints "case: message"
// per case, or "case: built" where a build succeeded.
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "shh_grid.hpp"

using T = double;
constexpr int L = 2;

namespace {

struct Case {
    std::vector<T> centers{0.2, -0.3, 0.8}, radii{0.1}, radiance{1, 0.5, 0.25}, clearance{0.8};
    std::vector<T> triangles{-2, -2, 0, 2, -2, 0, 2, 2, 0, -2, -2, 0, 2, 2, 0, -2, 2, 0};
    std::vector<T> weights{3.14, 2.09, 3.14, 2.09, 3.14, 2.09};
    std::size_t lights = 1;
    shh::grid::Settings<T> s;
    Case() {
        s.lo[0] = s.lo[1] = -1, s.lo[2] = -0.05, s.hi[0] = s.hi[1] = 1, s.hi[2] = 1;
        s.root[0] = s.root[1] = 2, s.root[2] = 1, s.max_depth = 3;
        s.tolerance = 1e-3, s.max_vertices = 500;
        s.scheme = shh::grid::Scheme::hermite;
    }
};

void run(const char* name, Case c, bool adaptive) {
    c.s.band_weights = c.weights.data();
    shh::grid::LightsView<T> lights{c.centers.data(), c.radii.data(), c.radiance.data(), c.clearance.data(), c.lights};
    shh::grid::OccupancyView<T> occupancy{c.triangles.empty() ? nullptr : c.triangles.data(), c.triangles.size() / 9,
                                          nullptr, 0};
    try {
        if (adaptive) shh::grid::build_adaptive<L, T>(lights, occupancy, c.s);
        else shh::grid::build_uniform<L, T>(lights, occupancy, c.s, 2);
        std::printf("%s: built\n", name);
    } catch (const shh::grid::BuildError& e) {
        std::printf("%s: %s\n", name, e.what());
    }
}

}  // namespace

int main() {
    const T nan = std::numeric_limits<T>::quiet_NaN();
    run("good", Case{}, true);
    { Case c; c.lights = 0; run("no_lights", c, false); }
    { Case c; c.centers[1] = nan; run("nan_centre", c, true); }
    { Case c; c.clearance[0] = 0.05; run("touching", c, false); }
    { Case c; c.triangles.clear(); run("empty_occupancy", c, false); }
    { Case c; c.s.max_vertices = 0; run("zero_vertex_budget", c, true); }
    { Case c; c.s.time_budget = 0; run("zero_time_budget", c, true); }
    { Case c; c.radii[0] = -1; run("negative_radius", c, false); }
    { Case c; c.s.hi[0] = c.s.lo[0]; run("flat_box", c, false); }
    { Case c; c.s.max_depth = 1; run("uniform_too_deep", c, false); }
    return 0;
}

// The static part of shh_grid.hpp: templates/cpp/grid.hpp.jinja copies it verbatim after what it
// prints from the strategy registries (derive/scene/grid/strategies.py: the Metric ids and the schemes'
// policies). Plain C++17: edit it here, not in generated/.
//
// The algorithm is derive/scene/grid/grid.py's GridBuilder (the NumPy oracle), step for step, so that the
// two give the same leaves and vertices (tests/test_grid_builder.py): the same cell order (root
// cells i, j, k with k fastest; children in corner order, x fastest), vertices numbered as they are
// created (each batch in the order of its lattice keys), the same culling, guard shells, reductions,
// split order (largest estimate first, ties in leaf order), budgets, slope limiter and hanging-vertex
// constraints. Each vertex's lighting is one pass over the lights in their order, whichever thread
// computes it, so the bytes do not depend on the thread count.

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

namespace detail {

constexpr int corner_bits[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1}};
constexpr int key_bits = 21;
constexpr double pi = 3.141592653589793;   // Python's math.pi
using Key = std::uint64_t;

inline Key key_of(const std::int64_t* q) {
    return (Key(q[0]) << (2 * key_bits)) | (Key(q[1]) << key_bits) | Key(q[2]);
}

// The cell of a level (shift = max_depth - level, `limit` cells per axis) that holds the point half a
// finest lattice step from lattice point q towards octant `bit`; false where it lies outside the lattice.
inline bool octant_cell(const std::int64_t* q, const int* bit, int shift, const std::int64_t* limit, std::int64_t* ijk) {
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
        const std::int64_t num = 2 * q[a] + 2 * bit[a] - 1, den = std::int64_t(1) << (shift + 1);
        ijk[a] = num >= 0 ? num / den : -((-num + den - 1) / den);  // floor division
        inside = inside && ijk[a] >= 0 && ijk[a] < limit[a];
    }
    return inside;
}

inline double seconds_since(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Calls body(begin, end) on chunks of [0, n) from `threads` threads, chunks handed out in order.
template <class Body>
void in_parallel(std::size_t n, int threads, std::size_t chunk, Body&& body) {
    std::size_t workers = threads > 0 ? std::size_t(threads) : std::max(1u, std::thread::hardware_concurrency());
    workers = std::max<std::size_t>(1, std::min(workers, (n + chunk - 1) / chunk));
    if (workers == 1) {
        for (std::size_t b = 0; b < n; b += chunk) body(b, std::min(n, b + chunk));
        return;
    }
    std::atomic<std::size_t> next{0};
    std::vector<std::thread> pool;
    std::exception_ptr failure;
    std::mutex failed;
    const auto work = [&] {
        for (std::size_t b; (b = next.fetch_add(chunk)) < n;) {
            try {
                body(b, std::min(n, b + chunk));
            } catch (...) {
                std::lock_guard<std::mutex> lock(failed);
                failure = std::current_exception();
            }
        }
    };
    for (std::size_t t = 1; t < workers; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
    if (failure) std::rethrow_exception(failure);
}

// --- occupancy: the NumPy tests of derive/scene/geometry/occupancy.py, operation for operation ----------

// The separating-axis test of a box (centre, half extents) against a triangle whose bounding box
// it meets: the triangle's normal and the nine cross products of box axes and triangle edges
// (Akenine-Moller), each with `slack` (meshes._box_meets_triangle).
template <typename T>
bool box_meets_triangle(const T* centre, const T* half, const T* tri, T slack) {
    T v[3][3];
    for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) v[k][a] = tri[3 * k + a] - centre[a];
    const auto reach = [&](const T* axis) {
        return std::abs(axis[0]) * half[0] + std::abs(axis[1]) * half[1] + std::abs(axis[2]) * half[2] +
               slack * std::sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
    };
    T e1[3], e2[3];
    for (int a = 0; a < 3; ++a) e1[a] = tri[3 + a] - tri[a], e2[a] = tri[6 + a] - tri[a];
    const T normal[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    if (!(std::abs(v[0][0] * normal[0] + v[0][1] * normal[1] + v[0][2] * normal[2]) <= reach(normal))) return false;
    for (int j = 0; j < 3; ++j) {
        T edge[3];
        for (int a = 0; a < 3; ++a) edge[a] = v[(j + 1) % 3][a] - v[j][a];
        for (int i = 0; i < 3; ++i) {
            T axis[3] = {0, 0, 0};  // e_i x edge
            axis[(i + 1) % 3] = -edge[(i + 2) % 3];
            axis[(i + 2) % 3] = edge[(i + 1) % 3];
            T lo = std::numeric_limits<T>::infinity(), hi = -lo;
            for (int k = 0; k < 3; ++k) {
                const T p = v[k][0] * axis[0] + v[k][1] * axis[1] + v[k][2] * axis[2];
                lo = std::min(lo, p), hi = std::max(hi, p);
            }
            const T r = reach(axis);
            if (!(lo <= r && hi >= -r)) return false;
        }
    }
    return true;
}

// Is the cell ijk of size h (lo = origin + ijk h) a candidate of the triangle: within its bounding
// box's lattice range floor((min - slack - origin) / h) .. floor((max + slack - origin) / h).
template <typename T>
bool in_triangle_range(const T* tri, const std::int64_t* ijk, const T* origin, const T* h, T slack) {
    for (int a = 0; a < 3; ++a) {
        const T mn = std::min(tri[a], std::min(tri[3 + a], tri[6 + a]));
        const T mx = std::max(tri[a], std::max(tri[3 + a], tri[6 + a]));
        const auto first = static_cast<std::int64_t>(std::floor((mn - slack - origin[a]) / h[a]));
        const auto last = static_cast<std::int64_t>(std::floor((mx + slack - origin[a]) / h[a]));
        if (ijk[a] < first || ijk[a] > last) return false;
    }
    return true;
}

// A sphere's surface meets the box: nearest point within r + slack, farthest corner beyond r - slack.
template <typename T>
bool box_meets_sphere(const T* lo, const T* hi, const T* sphere, T slack) {
    T nearest = 0, farthest = 0;
    for (int a = 0; a < 3; ++a) {
        const T c = sphere[a];
        const T n = std::min(std::max(c, lo[a]), hi[a]) - c;
        const T f = std::max(std::abs(lo[a] - c), std::abs(hi[a] - c));
        nearest += n * n, farthest += f * f;
    }
    return std::sqrt(nearest) <= sphere[3] + slack && std::sqrt(farthest) >= sphere[3] - slack;
}

// --- sizes, eigenvalues ------------------------------------------------------------------------

// sum_l W_cl sqrt((2l+1)/(4 pi)) |c_l.|_2 over coefficients c[i * stride] (i < L*L), per channel c.
template <int L, typename T>
T shaded_size(const T* scale, const T* c, std::size_t stride) {
    T total = 0;
    for (int l = 0; l < L; ++l) {
        T sum = 0;
        for (int i = l * l; i < (l + 1) * (l + 1); ++i) sum += c[i * stride] * c[i * stride];
        total += scale[l] * std::sqrt(sum);
    }
    return total;
}

// The largest |eigenvalue| of a symmetric 3x3 matrix (packed xx xy xz yy yz zz): cyclic Jacobi
// rotations to convergence (accurate to rounding of the matrix's norm, as LAPACK's eigvalsh).
template <typename T>
T largest_eigenvalue(const T* p) {
    T a[3][3] = {{p[0], p[1], p[2]}, {p[1], p[3], p[4]}, {p[2], p[4], p[5]}};
    for (int sweep = 0; sweep < 50; ++sweep) {
        const T off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        const T diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
        if (off <= std::numeric_limits<T>::epsilon() * std::numeric_limits<T>::epsilon() * diag * T(1e-4) ||
            off == T(0))
            break;
        for (int i = 0; i < 2; ++i)
            for (int j = i + 1; j < 3; ++j) {
                if (a[i][j] == T(0)) continue;
                const T theta = (a[j][j] - a[i][i]) / (T(2) * a[i][j]);
                const T t = (theta >= 0 ? T(1) : T(-1)) / (std::abs(theta) + std::sqrt(theta * theta + T(1)));
                const T c = T(1) / std::sqrt(t * t + T(1)), s = t * c;
                for (int k = 0; k < 3; ++k) {  // A' = J^T A J
                    const T aki = a[k][i], akj = a[k][j];
                    a[k][i] = c * aki - s * akj, a[k][j] = s * aki + c * akj;
                }
                for (int k = 0; k < 3; ++k) {
                    const T aik = a[i][k], ajk = a[j][k];
                    a[i][k] = c * aik - s * ajk, a[j][k] = s * aik + c * ajk;
                }
            }
    }
    return std::max(std::abs(a[0][0]), std::max(std::abs(a[1][1]), std::abs(a[2][2])));
}

// --- the lighting of new vertices: what the grid keeps of each -----------------------------------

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

// Omega = 2 pi (1 - cos a), sin a = r/d, without cancellation (lighting.solid_angle).
template <typename T>
T solid_angle(T radius, T distance) {
    const T rho = (radius / distance) * (radius / distance);
    return T(2) * T(pi) * rho / (T(1) + std::sqrt(T(1) - rho));
}

// Morton code of lattice coordinates (each < 2^21): bits interleaved x, y, z from the lowest, so that
// the finest cells inside a cell of level l are one contiguous range of codes.
inline std::uint64_t spread_bits(std::uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffULL;
    v = (v | v << 16) & 0x1f0000ff0000ffULL;
    v = (v | v << 8) & 0x100f00f00f00f00fULL;
    v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
    v = (v | v << 2) & 0x1249249249249249ULL;
    return v;
}

inline std::uint64_t morton(const std::int64_t* q) {
    return spread_bits(std::uint64_t(q[0])) | spread_bits(std::uint64_t(q[1])) << 1 | spread_bits(std::uint64_t(q[2])) << 2;
}

template <int L, typename T>
class Builder {
  public:
    static constexpr std::size_t B = std::size_t(L) * L;

    Builder(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : lights_(lights), occupancy_(occupancy), s_(s), metric_(metric_policy(s.metric)),
          scheme_(scheme_policy(s.scheme)),
          stores_twists_(scheme_.stores_twists && s.twist_source == TwistSource::lit) {
        check();
        for (int a = 0; a < 3; ++a) base_[a] = (s.hi[a] - s.lo[a]) / T(s.root[a]);
        for (int c = 0; c < 3; ++c)
            for (int l = 0; l < L; ++l)
                scale_[c * L + l] = s.band_weights[c * L + l] * std::sqrt(T(2 * l + 1) / (T(4) * T(pi)));
        factor_width_ = std::size_t(metric_.factor_width);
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

    Grid<T> uniform(int depth) {
        if (depth < 0 || depth > s_.max_depth)
            throw BuildError("uniform depth must be in 0.." + std::to_string(s_.max_depth) + ", got " + std::to_string(depth));
        start_ = std::chrono::steady_clock::now();
        bin_points();
        Leaves cells = root_cells();
        for (int level = 0; level < depth; ++level) cells = children(cells);
        const Level lighting = scheme_.gradients ? Level::grad : Level::value;
        std::vector<std::int32_t> corners = ensure_vertices(cells, lighting);
        return finish(cells, corners, {}, "depth " + std::to_string(depth));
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
        return finish(leaves, corners, estimate, stopped_by);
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

  private:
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

    // What an adaptive vertex is lit at: the Hessian level where the metric or the scheme reads one.
    Level adaptive_level() const {
        return metric_.hessian_entries == 0 && !stores_twists_ ? Level::grad : Level::hessian;
    }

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

    std::size_t n_vertices() const { return keys_.size(); }

    void cell_box(int level, const std::int64_t* ijk, T* lo, T* hi, T* h) const {
        const T scale = std::pow(T(2), T(level));
        for (int a = 0; a < 3; ++a) {
            h[a] = base_[a] / scale;
            lo[a] = s_.lo[a] + T(ijk[a]) * h[a];
            hi[a] = lo[a] + h[a];
        }
    }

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

    void lattice_corner(int level, const std::int64_t* ijk, int k, std::int64_t* q) const {
        const int shift = s_.max_depth - level;
        for (int a = 0; a < 3; ++a) q[a] = (ijk[a] + corner_bits[k][a]) << shift;
    }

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


    // The diagonal of a cell at `level` (a vertex's support: grid.py ensure_vertices).
    T support(int level) const {
        const T scale = std::pow(T(2), T(level));
        T sum = 0;
        for (int a = 0; a < 3; ++a) sum += (base_[a] / scale) * (base_[a] / scale);
        return std::sqrt(sum);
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
        in_parallel(count, s_.threads, 16, [&](std::size_t begin, std::size_t end) {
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

    // --- the estimates (strategies.Metric) -----------------------------------------------------------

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
                interpolate_value(data_.values.data(), data_.gradients.data(),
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

    // --- finishing: the stored vertices, the limiter, continuity across depths -------------------------

    Grid<T> finish(const Leaves& leaves, const std::vector<std::int32_t>& corners, const std::vector<T>& estimate,
                   const std::string& stopped_by) {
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
        if (scheme_.continuous && s_.hanging == Hanging::subdivide) {
            // the limiter's h: the coarsest leaf whose interpolant reads the vertex, real (its jet gives
            // the derived vertices) or virtual
            std::vector<int> coarsest = coarsest_level(g, V);
            std::vector<VirtualLeaf> split = subdivision(g, lattice, leaves);
            const std::vector<int> virtual_coarsest = coarsest_level(g, V);
            for (std::size_t v = 0; v < V; ++v) coarsest[v] = std::min(coarsest[v], virtual_coarsest[v]);
            if (estimated) vertex_twists(g, V, real_level, real_ijk, real_corners);
            if (limit) g.stats.limited_vertices = limit_slopes(g, coarsest);
            derive_vertices(g, split, lattice);
        } else {
            if (estimated) vertex_twists(g, V, real_level, real_ijk, real_corners);
            if (limit) g.stats.limited_vertices = limit_slopes(g, coarsest_level(g, V));
            constrain_hanging_vertices(g);
        }
        g.stats.evaluated_vertices = n_vertices();
        g.stats.used_vertices = V;
        g.stats.evaluated_pairs = stats_.evaluated_pairs, g.stats.skipped_pairs = stats_.skipped_pairs;
        g.stats.oracle_pairs = stats_.oracle_pairs, g.stats.passes = passes_;
        g.stats.lighting_seconds = lighting_seconds_, g.stats.occupancy_seconds = occupancy_seconds_;
        g.stats.estimate_seconds = estimate_seconds_;
        g.stats.finish_seconds = seconds_since(finish_start);
        g.stats.build_seconds = seconds_since(start_);
        if (!estimate.empty()) g.stats.max_estimate = double(*std::max_element(estimate.begin(), estimate.end()));
        g.stats.stopped_by = stopped_by;
        return g;
    }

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
    // twist_weight of it and get a theta of their own, min(1, bound S / sum h_b h_c T_bc) (separate).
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
                else reach += T(twist_weight) * twist_reach;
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

    std::vector<Derived> derived_;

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
            jet(g, x.corners, h, t, out.data(), !g.gradients.empty());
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
                jet(g, &g.leaf_corners[8 * c], h, t, out.data(), hermite);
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

    // --- the interpolant of one cell ------------------------------------------------------------------

    void jet(const Grid<T>& g, const std::int32_t* k8, const T* h, const T* t, T* out, bool hermite) {
        jet(g.values.data(), g.gradients.data(), g.twists.empty() ? nullptr : g.twists.data(), k8, h, t, out,
            hermite ? 7 : 1, hermite);
    }

    // The interpolant of a cell (corners k8, size h) at local t, and its derivatives: out[d * Q + q]
    // (q = channel * B + i) for d < count of f, f_x, f_y, f_z, f_yz, f_xz, f_xy (interpolation.JET).
    // hermite: the tricubic from the corners' values, gradients and stored twists with the cell's f_xyz
    // (interpolation.triple_derivative), or without stored twists (twists null) the twists estimated
    // from the corners' gradients (interpolation.twists) and f_xyz = 0; else trilinear (the value only).
    void jet(const T* values, const T* gradients, const T* twists, const std::int32_t* k8, const T* h, const T* t,
             T* out, int count, bool hermite) {
        const std::size_t Q = 3 * B;
        if (!hermite) {
            T w[8];
            for (int k = 0; k < 8; ++k) {
                w[k] = 1;
                for (int a = 0; a < 3; ++a) w[k] *= corner_bits[k][a] ? t[a] : T(1) - t[a];
            }
            for (std::size_t q = 0; q < Q; ++q) {
                T sum = 0;
                for (int k = 0; k < 8; ++k) sum += w[k] * values[std::size_t(k8[k]) * Q + q];
                out[q] = sum;
            }
            return;
        }
        // 1-D bases per axis: [derivative order][end][kind], kind 0 value basis, 1 slope basis (times h)
        T b[3][2][2][2];
        for (int a = 0; a < 3; ++a) {
            const T s = t[a], s2 = s * s, s3 = s2 * s;
            b[a][0][0][0] = 2 * s3 - 3 * s2 + 1, b[a][0][1][0] = 3 * s2 - 2 * s3;
            b[a][0][0][1] = (s3 - 2 * s2 + s) * h[a], b[a][0][1][1] = (s3 - s2) * h[a];
            b[a][1][0][0] = (6 * s2 - 6 * s) / h[a], b[a][1][1][0] = (6 * s - 6 * s2) / h[a];
            b[a][1][0][1] = 3 * s2 - 4 * s + 1, b[a][1][1][1] = 3 * s2 - 2 * s;
        }
        // interpolation.JET / DATA: f, f_x, f_y, f_z, f_yz, f_xz, f_xy (f_xyz the cell's estimate)
        constexpr int data_bits[8][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 1, 1}, {1, 0, 1}, {1, 1, 0}, {1, 1, 1}};
        T w[7][8][8];
        for (int d = 0; d < count; ++d)
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 8; ++e) {
                    T p = 1;
                    for (int a = 0; a < 3; ++a) p *= b[a][data_bits[d][a]][corner_bits[k][a]][data_bits[e][a]];
                    w[d][k][e] = p;
                }
        T triple_weight[7] = {};
        for (int d = 0; d < count; ++d)
            for (int k = 0; k < 8; ++k) triple_weight[d] += w[d][k][7];
        // the corners' data de-interleaved, D[(k * 7 + e) * 3B + q] (e: f, f_x, f_y, f_z, f_yz, f_xz, f_xy;
        // q = channel * B + i), so that each sum below runs over contiguous rows and vectorises
        scratch_.resize(8 * 7 * Q + Q);
        T* D = scratch_.data();
        T* triple = D + 8 * 7 * Q;   // the cell's f_xyz per q
        for (int k = 0; k < 8; ++k) {
            const std::size_t vk = std::size_t(k8[k]);
            T* dk = D + std::size_t(k) * 7 * Q;
            std::copy_n(&values[vk * Q], Q, dk);
            for (std::size_t q = 0; q < Q; ++q)
                for (int a = 0; a < 3; ++a) {
                    dk[(1 + a) * Q + q] = gradients[(vk * Q + q) * 3 + a];
                    if (twists) dk[(4 + a) * Q + q] = twists[(vk * Q + q) * 3 + a];
                }
        }
        if (!twists) {
            // interpolation.twists: f_bc at a corner = 1/2 [(f_b across c) / h_c + (f_c across b) / h_b], the
            // differences along the corner's edges on its b-c face (the same at both ends of an edge)
            constexpr int pairs[3][2] = {{1, 2}, {0, 2}, {0, 1}};   // f_yz, f_xz, f_xy
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 3; ++e) {
                    const int b = pairs[e][0], c = pairs[e][1];
                    const T* gb_hi = D + std::size_t((k | (1 << c)) * 7 + 1 + b) * Q;
                    const T* gb_lo = D + std::size_t((k & ~(1 << c)) * 7 + 1 + b) * Q;
                    const T* gc_hi = D + std::size_t((k | (1 << b)) * 7 + 1 + c) * Q;
                    const T* gc_lo = D + std::size_t((k & ~(1 << b)) * 7 + 1 + c) * Q;
                    T* tw = D + std::size_t(k * 7 + 4 + e) * Q;
                    for (std::size_t q = 0; q < Q; ++q)
                        tw[q] = T(0.5) * ((gb_hi[q] - gb_lo[q]) / h[c] + (gc_hi[q] - gc_lo[q]) / h[b]);
                }
            std::fill_n(triple, Q, T(0));
        }
        // interpolation.triple_derivative: the mean of d/dx f_yz, d/dy f_xz, d/dz f_xy over the edges
        for (std::size_t q = 0; q < Q && twists; ++q) {
            T dx = 0, dy = 0, dz = 0;
            for (int k = 0; k < 8; ++k) {
                if (corner_bits[k][0]) dx += D[(k * 7 + 4) * Q + q] - D[((k ^ 1) * 7 + 4) * Q + q];
                if (corner_bits[k][1]) dy += D[(k * 7 + 5) * Q + q] - D[((k ^ 2) * 7 + 5) * Q + q];
                if (corner_bits[k][2]) dz += D[(k * 7 + 6) * Q + q] - D[((k ^ 4) * 7 + 6) * Q + q];
            }
            triple[q] = (dx / T(4) / h[0] + dy / T(4) / h[1] + dz / T(4) / h[2]) / T(3);
        }
        for (int d = 0; d < count; ++d) {
            T* o = out + std::size_t(d) * Q;
            std::fill_n(o, Q, T(0));
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 7; ++e) {
                    const T weight = w[d][k][e];
                    const T* row = D + std::size_t(k * 7 + e) * Q;
                    for (std::size_t q = 0; q < Q; ++q) o[q] += weight * row[q];
                }
            for (std::size_t q = 0; q < Q; ++q) o[q] += triple_weight[d] * triple[q];
        }
    }

    // The oracle's interpolant value at t: the scheme of the grid (trilinear, the Taylor blend, or the
    // tricubic with the stored twists), out[3B].
    void interpolate_value(const T* values, const T* gradients, const T* twists, const std::int32_t* k8, const T* h,
                           const T* t, T* out) {
        const std::size_t Q = 3 * B;
        if (s_.scheme == Scheme::hermite) return jet(values, gradients, twists, k8, h, t, out, 1, true);
        if (s_.scheme == Scheme::trilinear) return jet(values, gradients, twists, k8, h, t, out, 1, false);
        std::fill_n(out, Q, T(0));   // taylor_blend: sum_k w_k (f_k + grad f_k . (p - v_k))
        for (int k = 0; k < 8; ++k) {
            T w = 1, offset[3];
            for (int a = 0; a < 3; ++a) {
                w *= corner_bits[k][a] ? t[a] : T(1) - t[a];
                offset[a] = (t[a] - T(corner_bits[k][a])) * h[a];
            }
            const std::size_t vk = std::size_t(k8[k]);
            for (std::size_t q = 0; q < Q; ++q)
                out[q] += w * (values[vk * Q + q] + gradients[(vk * Q + q) * 3] * offset[0] +
                               gradients[(vk * Q + q) * 3 + 1] * offset[1] + gradients[(vk * Q + q) * 3 + 2] * offset[2]);
        }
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
    std::chrono::steady_clock::time_point start_;
    std::vector<Key> keys_;
    std::unordered_map<Key, std::int32_t> index_;
    std::vector<T> positions_, supports_;
    VertexData<L, T> data_;
    std::vector<int> uses_;           // per lit vertex: the leaves that have it as a corner
    std::size_t used_ = 0;            // the lit vertices with one at least
    std::vector<std::uint64_t> codes_;   // the shading points' finest cells (Morton, sorted)
    std::vector<T> peaks_rgb_;        // per light and channel: radiance K_c (the distance bound)
    std::vector<T> cull_radius_;      // per light: closer than this it is never culled
    T hessian_reach_ = 0;             // Settings::hessian_reach where the metric allows it
    T fourth_ = 0;                    // the distance bound's C4 / 384 factor
    T value_floor_ = 0;
    bool value_floor_set_ = false;
    double lighting_seconds_ = 0, occupancy_seconds_ = 0, estimate_seconds_ = 0;
    std::size_t passes_ = 0;
    Stats stats_;
    std::vector<T> scratch_;   // jet's rows
};

}  // namespace detail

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

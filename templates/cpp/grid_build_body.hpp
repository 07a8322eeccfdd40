// The static part of shh_grid.hpp: templates/cpp/grid.hpp.jinja copies it verbatim after what it
// prints from the strategy registries (derive/scene/strategies.py: the Metric ids and the schemes'
// policies). Plain C++17: edit it here, not in generated/.
//
// The algorithm is derive/scene/grid.py's GridBuilder (the NumPy oracle), step for step, so that the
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
};

struct Stats {
    std::size_t evaluated_vertices = 0, evaluated_pairs = 0, skipped_pairs = 0, limited_vertices = 0;
    double build_seconds = 0, lighting_seconds = 0, occupancy_seconds = 0, finish_seconds = 0;
    double max_estimate = std::numeric_limits<double>::quiet_NaN();
    std::string stopped_by;
};

// A built grid: the arrays of derive.scene.grid.Grid, row-major. B = L*L.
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
    std::vector<std::int32_t> constrained;    // the hanging vertices set from a coarser leaf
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

// --- occupancy: the NumPy tests of derive/scene/occupancy.py, operation for operation ----------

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
    bool diagonal_metric, twists;
    std::size_t factor_width;

    void none(std::size_t) const {}  // zero already
    void operator()(std::size_t p, const T* sums) const {
        const std::size_t v = first + p;
        T* values = data->values.data() + v * 3 * N;
        for (std::size_t c = 0; c < 3; ++c)
            for (std::size_t i = 0; i < N; ++i) values[c * N + i] = sums[(c * N + i) * Q];
        if constexpr (level != Level::value) {
            T* grads = data->gradients.data() + v * 9 * N;
            for (std::size_t c = 0; c < 3; ++c)
                for (std::size_t i = 0; i < N; ++i)
                    for (std::size_t a = 0; a < 3; ++a) grads[(c * N + i) * 3 + a] = sums[(c * N + i) * Q + 1 + a];
        }
        if constexpr (level == Level::hessian) {
            for (std::size_t c = 0; c < 3; ++c) {
                const T* sc = scale + c * L;
                const T* h = sums + c * N * Q + 4;   // entry e of coefficient i at h[i * Q + e]
                data->value_size[v * 3 + c] = shaded_size<L>(sc, sums + c * N * Q, Q);
                T* factor = data->factor.data() + (v * 3 + c) * factor_width;
                if (diagonal_metric) {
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

template <int L, typename T>
class Builder {
  public:
    static constexpr std::size_t B = std::size_t(L) * L;

    Builder(const LightsView<T>& lights, const OccupancyView<T>& occupancy, const Settings<T>& s)
        : lights_(lights), occupancy_(occupancy), s_(s), metric_(metric_policy(s.metric)),
          scheme_(scheme_policy(s.scheme)) {
        check();
        for (int a = 0; a < 3; ++a) base_[a] = (s.hi[a] - s.lo[a]) / T(s.root[a]);
        for (int c = 0; c < 3; ++c)
            for (int l = 0; l < L; ++l)
                scale_[c * L + l] = s.band_weights[c * L + l] * std::sqrt(T(2 * l + 1) / (T(4) * T(pi)));
        factor_width_ = metric_.per_axis ? 3 : 1;
    }

    Grid<T> uniform(int depth) {
        if (depth < 0 || depth > s_.max_depth)
            throw BuildError("uniform depth must be in 0.." + std::to_string(s_.max_depth) + ", got " + std::to_string(depth));
        start_ = std::chrono::steady_clock::now();
        Leaves cells = root_cells();
        for (int level = 0; level < depth; ++level) cells = children(cells);
        const Level lighting = scheme_.gradients ? Level::grad : Level::value;
        std::vector<std::int32_t> corners = ensure_vertices(cells, lighting);
        return finish(cells, corners, {}, "depth " + std::to_string(depth));
    }

    Grid<T> adaptive() {
        if (s_.max_vertices == 0)
            throw BuildError("a zero vertex budget: an adaptive grid needs max_vertices >= 1 (the root cells' corners "
                             "are lit first)");
        if (s_.time_budget == 0)
            throw BuildError("a zero time budget: give an adaptive grid seconds > 0, or none (< 0)");
        if (!std::isfinite(s_.time_budget)) throw BuildError("the time budget must be finite");
        start_ = std::chrono::steady_clock::now();
        Leaves leaves = root_cells();
        std::vector<std::int32_t> corners = ensure_vertices(leaves, Level::hessian);
        std::vector<T> estimate = estimates(leaves, corners);
        std::string stopped_by = "tolerance";
        for (;;) {
            std::vector<std::size_t> splittable;
            bool above = false;
            for (std::size_t k = 0; k < estimate.size(); ++k) {
                if (!(estimate[k] > s_.tolerance)) continue;
                above = true;
                if (leaves.level[k] < s_.max_depth) splittable.push_back(k);
            }
            if (splittable.empty()) {
                stopped_by = above ? "max depth" : "tolerance";
                break;
            }
            std::stable_sort(splittable.begin(), splittable.end(),
                             [&](std::size_t a, std::size_t b) { return estimate[a] > estimate[b]; });
            std::size_t take = splittable.size();
            if (s_.time_budget >= 0) {
                const double per_vertex = lighting_seconds_ / double(std::max<std::size_t>(n_vertices(), 1));
                const double left = s_.time_budget - seconds_since(start_) -
                                    s_.finish_seconds_per_vertex * double(n_vertices());
                // a split adds at most 19 vertices, about half of them shared with a neighbour's split
                const double each = std::max((per_vertex + s_.finish_seconds_per_vertex) * 19 * 0.5, 1e-9);
                const double fits = left / each;
                take = std::min<std::size_t>(take, fits < 1 ? 0 : static_cast<std::size_t>(fits));
                if (take < 1) {
                    stopped_by = "time";
                    break;
                }
            }
            std::vector<std::size_t> chosen(splittable.begin(), splittable.begin() + std::ptrdiff_t(take));
            Leaves kids;
            for (;;) {
                kids = split(leaves, chosen);
                if (n_vertices() + new_vertex_count(kids) <= s_.max_vertices) break;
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
            const std::vector<std::int32_t> kid_corners = ensure_vertices(kids, Level::hessian);
            const std::vector<T> kid_estimate = estimates(kids, kid_corners);
            std::vector<char> split_now(leaves.size(), 0);
            for (std::size_t k : chosen) split_now[k] = 1;
            Leaves next;
            std::vector<std::int32_t> next_corners;
            std::vector<T> next_estimate;
            for (std::size_t k = 0; k < leaves.size(); ++k) {
                if (split_now[k]) continue;
                next.push(leaves, k);
                next_corners.insert(next_corners.end(), corners.begin() + std::ptrdiff_t(8 * k),
                                    corners.begin() + std::ptrdiff_t(8 * k + 8));
                next_estimate.push_back(estimate[k]);
            }
            for (std::size_t k = 0; k < kids.size(); ++k) next.push(kids, k);
            next_corners.insert(next_corners.end(), kid_corners.begin(), kid_corners.end());
            next_estimate.insert(next_estimate.end(), kid_estimate.begin(), kid_estimate.end());
            leaves = std::move(next), corners = std::move(next_corners), estimate = std::move(next_estimate);
        }
        return finish(leaves, corners, estimate, stopped_by);
    }

    // The seconds it takes to light `n` points as the builder lights its vertices at `level` (Hessian:
    // what the metric and scheme keep), with shells of support 0 and the settings' culling: what one
    // vertex of a uniform (gradient) or an adaptive (Hessian) grid costs.
    double time_vertices(const T* points, std::size_t n, Level level) {
        keys_.clear(), index_.clear(), positions_.assign(points, points + 3 * n), supports_.assign(n, T(0));
        data_ = VertexData<L, T>{};
        data_.values.resize(n * 3 * B), data_.gradients.resize(n * 9 * B), data_.twists.resize(n * 9 * B);
        data_.factor.resize(n * 3 * factor_width_), data_.value_size.resize(n * 3);
        const auto start = std::chrono::steady_clock::now();
        if (level == Level::value) light<Level::value, HessianForm::full>(0, n);
        else if (level == Level::grad) light<Level::grad, HessianForm::full>(0, n);
        else if (metric_.hessian_entries == 3 && !scheme_.stores_twists) light<Level::hessian, HessianForm::diagonal>(0, n);
        else light<Level::hessian, HessianForm::packed>(0, n);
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
        if (!s_.dense && occupancy_.n_triangles == 0 && occupancy_.n_spheres == 0)
            throw BuildError("empty occupancy: no receiver triangles or spheres, so no cell would be kept");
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

    // Whether the cell meets the receivers; `candidates` the parent's triangles (or every one), and
    // `met` gets those the cell meets (its children need test no other).
    bool kept(int level, const std::int64_t* ijk, const std::vector<std::int32_t>* candidates,
              std::vector<std::int32_t>& met) const {
        if (s_.dense) return true;  // a dense grid keeps every cell, and no cell tests its triangles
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
        for (std::size_t t = 0; t < occupancy_.n_triangles; ++t) {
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

    std::size_t new_vertex_count(const Leaves& cells) const { return new_keys(cells).size(); }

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
        for (std::size_t j = 0; j < m; ++j) {
            const T* c = lights_.centers + 3 * j;
            const T dx = x[0] - c[0], dy = x[1] - c[1], dz = x[2] - c[2];
            const T reach = std::sqrt(dx * dx + dy * dy + dz * dz) - reach_support;
            bound[j] = reach > lights_.radii[j] ? s_.cull_peaks[j] * solid_angle(lights_.radii[j], reach)
                                                 : std::numeric_limits<T>::infinity();
        }
        for (std::size_t j = 0; j < m; ++j) order[j] = j;
        std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return bound[a] < bound[b]; });
        T running = 0;
        for (std::size_t k = 0; k < m; ++k) {
            running += bound[order[k]];
            if (running <= s_.cull_tolerance) active[order[k]] = 0;
        }
    }

    template <Level level, HessianForm form>
    void light(std::size_t first, std::size_t count) {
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
                support_of[p] = supports_[v];
                cull(&positions_[3 * v], support_of[p], active.data() + p * m, bound, order);
                for (std::size_t j = 0; j < m; ++j) on += active[p * m + j];
            }
            evaluated += on, skipped += n * m - on;
            Rows rows{&data_, first + begin, scale_, metric_.per_axis, scheme_.stores_twists, factor_width_};
            // the shells: R = min(clearance, floor r), or with shell_support max(floor r, support)
            const std::vector<T> no_support(s_.shell_support ? 0 : n, T(0));
            const Shells<T> shells{lights_.clearance, s_.shell_support ? support_of.data() : no_support.data(),
                                   s_.shell_floor};
            light_sum_rows<L, T, level, form>(&positions_[3 * (first + begin)], n, lights_.centers, lights_.radii,
                                              lights_.radiance, m, active.data(), rows, nullptr, &shells);
        });
        stats_.evaluated_pairs += evaluated, stats_.skipped_pairs += skipped;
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
            const std::size_t total = first + count;
            data_.values.resize(total * 3 * B, T(0));
            data_.gradients.resize(total * 9 * B, T(0));
            if (scheme_.stores_twists && level == Level::hessian) data_.twists.resize(total * 9 * B, T(0));
            data_.factor.resize(total * 3 * factor_width_, T(0));
            data_.value_size.resize(total * 3, T(0));
            const auto start = std::chrono::steady_clock::now();
            if (level == Level::value) {
                light<Level::value, HessianForm::full>(first, count);
            } else if (level == Level::grad) {
                light<Level::grad, HessianForm::full>(first, count);
            } else if (metric_.hessian_entries == 3 && !scheme_.stores_twists) {
                light<Level::hessian, HessianForm::diagonal>(first, count);
            } else {
                light<Level::hessian, HessianForm::packed>(first, count);
            }
            lighting_seconds_ += seconds_since(start);
            stats_.evaluated_vertices = total;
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

    // Each cell's error estimate by the metric (strategies.Metric.estimate).
    std::vector<T> estimates(const Leaves& cells, const std::vector<std::int32_t>& corners) {
        if (metric_.relative && !value_floor_set_) {  // the first (root) vertices set it
            T largest = 0;
            for (T v : data_.value_size) largest = std::max(largest, v);
            value_floor_ = T(relative_floor) * std::max(largest, T(1e-300));
            value_floor_set_ = true;
        }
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
            } else {  // |lambda|_max |dx|^2 / 2
                T worst = -std::numeric_limits<T>::infinity();
                for (int k = 0; k < 8; ++k)
                    for (int ch = 0; ch < 3; ++ch) {
                        T f = data_.factor[std::size_t(k8[k]) * 3 + ch];
                        if (metric_.relative) f = f / std::max(data_.value_size[std::size_t(k8[k]) * 3 + ch], value_floor_);
                        worst = std::max(worst, f);
                    }
                out[c] = (h2[0] + h2[1] + h2[2]) / 2 * worst;
            }
        }
        return out;
    }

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
        const bool twists = scheme_.stores_twists && data_.twists.size() == n_vertices() * 9 * B;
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
        if (scheme_.slope_bound > 0 && s_.slope_limiter) g.stats.limited_vertices = limit_slopes(g);
        constrain_hanging_vertices(g);
        g.stats.evaluated_vertices = n_vertices();
        g.stats.evaluated_pairs = stats_.evaluated_pairs, g.stats.skipped_pairs = stats_.skipped_pairs;
        g.stats.lighting_seconds = lighting_seconds_, g.stats.occupancy_seconds = occupancy_seconds_;
        g.stats.finish_seconds = seconds_since(finish_start);
        g.stats.build_seconds = seconds_since(start_);
        if (!estimate.empty()) g.stats.max_estimate = double(*std::max_element(estimate.begin(), estimate.end()));
        g.stats.stopped_by = stopped_by;
        return g;
    }

    // grid.limit_slopes: per vertex and channel theta = min(1, bound S / sum_a h_a G_a), h the size of
    // the largest leaf using the vertex, S and G_a the shaded sizes of its value and a-derivative.
    std::size_t limit_slopes(Grid<T>& g) const {
        const std::size_t V = g.positions.size() / 3;
        std::vector<int> coarsest(V, s_.max_depth + 1);
        for (std::size_t c = 0; c < g.leaf_level.size(); ++c)
            for (int k = 0; k < 8; ++k) {
                int& lv = coarsest[std::size_t(g.leaf_corners[8 * c + k])];
                lv = std::min(lv, int(g.leaf_level[c]));
            }
        std::size_t limited = 0;
        for (std::size_t v = 0; v < V; ++v) {
            const T scale = std::pow(T(2), T(coarsest[v]));
            bool any = false;
            for (int c = 0; c < 3; ++c) {
                const T* sc = scale_ + c * L;
                const T* value = &g.values[(v * 3 + c) * B];
                T* gradient = &g.gradients[(v * 3 + c) * B * 3];
                // the value's and the three derivatives' shaded sizes in one pass over the rows
                const T* twist = g.twists.empty() ? nullptr : &g.twists[(v * 3 + c) * B * 3];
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
                T reach = 0;
                for (int a = 0; a < 3; ++a) reach += h[a] * axis_size[a];
                if (twist) reach += h[1] * h[2] * twist_size[0] + h[0] * h[2] * twist_size[1] + h[0] * h[1] * twist_size[2];
                if (!(reach > 0)) continue;
                const T theta = std::min(T(1), T(scheme_.slope_bound) * size / reach);
                if (theta < T(1)) {
                    any = true;
                    for (std::size_t q = 0; q < 3 * B; ++q) gradient[q] *= theta;
                    if (!g.twists.empty())
                        for (std::size_t q = 0; q < 3 * B; ++q) g.twists[(v * 3 + c) * B * 3 + q] *= theta;
                }
            }
            limited += any;
        }
        return limited;
    }

    // --- hanging vertices (grid.py hanging_vertices, constrain_hanging_vertices) -----------------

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
                    bool inside = true;
                    for (int a = 0; a < 3; ++a) {
                        const std::int64_t num = 2 * q[a] + 2 * bit[a] - 1, den = std::int64_t(1) << (shift + 1);
                        ijk[a] = num >= 0 ? num / den : -((-num + den - 1) / den);  // floor division
                        inside = inside && ijk[a] >= 0 && ijk[a] < limit[a];
                    }
                    if (!inside) continue;
                    const auto found = at_level.find(key_of(ijk));
                    if (found != at_level.end() && level < best_level[v]) {
                        best_leaf[v] = found->second;
                        best_level[v] = level;
                    }
                }
            }
        }
        // coarsest leaves first: a hanging vertex's leaf's corners are final when it is set
        for (int level : levels)
            for (std::size_t v = 0; v < V; ++v) {
                if (best_leaf[v] < 0 || best_level[v] != level) continue;
                g.constrained.push_back(std::int32_t(v));
                constrain(g, v, std::size_t(best_leaf[v]));
            }
        std::sort(g.constrained.begin(), g.constrained.end());
    }

    // Vertex v takes leaf c's interpolant there: trilinear its value; hermite its value, gradient
    // and twists (the jet of the tricubic with the corners' stored twists and the cell's f_xyz).
    void constrain(Grid<T>& g, std::size_t v, std::size_t c) {
        T lo[3], hi[3], h[3], t[3];
        const std::int64_t ijk[3] = {g.leaf_ijk[3 * c], g.leaf_ijk[3 * c + 1], g.leaf_ijk[3 * c + 2]};
        cell_box(g.leaf_level[c], ijk, lo, hi, h);
        for (int a = 0; a < 3; ++a) t[a] = std::min(std::max((g.positions[3 * v + a] - lo[a]) / h[a], T(0)), T(1));
        const std::int32_t* k8 = &g.leaf_corners[8 * c];
        if (s_.scheme == Scheme::trilinear) {
            T w[8];
            for (int k = 0; k < 8; ++k) {
                w[k] = 1;
                for (int a = 0; a < 3; ++a) w[k] *= corner_bits[k][a] ? t[a] : T(1) - t[a];
            }
            for (std::size_t q = 0; q < 3 * B; ++q) {
                T sum = 0;
                for (int k = 0; k < 8; ++k) sum += w[k] * g.values[std::size_t(k8[k]) * 3 * B + q];
                g.values[v * 3 * B + q] = sum;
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
        for (int d = 0; d < 7; ++d)
            for (int k = 0; k < 8; ++k)
                for (int e = 0; e < 8; ++e) {
                    T p = 1;
                    for (int a = 0; a < 3; ++a) p *= b[a][data_bits[d][a]][corner_bits[k][a]][data_bits[e][a]];
                    w[d][k][e] = p;
                }
        T triple_weight[7] = {};
        for (int d = 0; d < 7; ++d)
            for (int k = 0; k < 8; ++k) triple_weight[d] += w[d][k][7];
        // the corners' data de-interleaved, D[(k * 7 + e) * 3B + q] (e: f, f_x, f_y, f_z, f_yz, f_xz, f_xy;
        // q = channel * B + i), so that each sum below runs over contiguous rows and vectorises
        const std::size_t Q = 3 * B;
        scratch_.resize(8 * 7 * Q + 8 * Q);
        T* D = scratch_.data();
        T* out = D + 8 * 7 * Q;      // out[d * Q + q], d < 7
        T* triple = out + 7 * Q;     // the cell's f_xyz per q
        for (int k = 0; k < 8; ++k) {
            const std::size_t vk = std::size_t(k8[k]);
            T* dk = D + std::size_t(k) * 7 * Q;
            std::copy_n(&g.values[vk * Q], Q, dk);
            for (std::size_t q = 0; q < Q; ++q)
                for (int a = 0; a < 3; ++a) {
                    dk[(1 + a) * Q + q] = g.gradients[(vk * Q + q) * 3 + a];
                    dk[(4 + a) * Q + q] = g.twists[(vk * Q + q) * 3 + a];
                }
        }
        // interpolation.triple_derivative: the mean of d/dx f_yz, d/dy f_xz, d/dz f_xy over the edges
        for (std::size_t q = 0; q < Q; ++q) {
            T dx = 0, dy = 0, dz = 0;
            for (int k = 0; k < 8; ++k) {
                if (corner_bits[k][0]) dx += D[(k * 7 + 4) * Q + q] - D[((k ^ 1) * 7 + 4) * Q + q];
                if (corner_bits[k][1]) dy += D[(k * 7 + 5) * Q + q] - D[((k ^ 2) * 7 + 5) * Q + q];
                if (corner_bits[k][2]) dz += D[(k * 7 + 6) * Q + q] - D[((k ^ 4) * 7 + 6) * Q + q];
            }
            triple[q] = (dx / T(4) / h[0] + dy / T(4) / h[1] + dz / T(4) / h[2]) / T(3);
        }
        for (int d = 0; d < 7; ++d) {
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
        std::copy_n(out, Q, &g.values[v * Q]);
        for (std::size_t q = 0; q < Q; ++q)
            for (int a = 0; a < 3; ++a) {
                g.gradients[(v * Q + q) * 3 + a] = out[(1 + a) * Q + q];
                g.twists[(v * Q + q) * 3 + a] = out[(4 + a) * Q + q];
            }
    }

    const LightsView<T> lights_;
    const OccupancyView<T> occupancy_;
    const Settings<T> s_;
    const MetricPolicy metric_;
    const SchemePolicy scheme_;
    T base_[3];
    T scale_[3 * L];
    std::size_t factor_width_ = 1;
    std::chrono::steady_clock::time_point start_;
    std::vector<Key> keys_;
    std::unordered_map<Key, std::int32_t> index_;
    std::vector<T> positions_, supports_;
    VertexData<L, T> data_;
    T value_floor_ = 0;
    bool value_floor_set_ = false;
    double lighting_seconds_ = 0, occupancy_seconds_ = 0;
    Stats stats_;
    std::vector<T> scratch_;   // constrain's rows
};

}  // namespace detail

// The grids of derive.scene.grid.GridBuilder: every kept cell split to `depth` (gradient-level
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

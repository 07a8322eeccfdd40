// Built by tests/test_backend_cpp.py with -ffp-contract=off (so SIMD and scalar code round alike)
// at several SIMD widths and row-buffer sizes: the AoS batch entries (RowTiles: outputs transposed
// into the rows in registers, the whole band or one degree at a time) must give the blocked
// entries' outputs bit for bit, for every n (whole registers and the scalar tail), both Hessian
// layouts, and rows that are zero, NaN or Inf (normalising entries: NaN rows, counted).
// Prints one line per (L, T) and "violations: K" at the end; exit status 1 if K > 0.
#include <cmath>
#include <cstdio>
#include <vector>

#include "shh.hpp"

template <typename T>
bool same(T a, T b) {
    return a == b || (std::isnan(a) && std::isnan(b));
}

// blocked array (Q outputs per point) against rows
template <typename T>
int compare(const std::vector<T>& blocked, const std::vector<T>& rows, std::size_t n, std::size_t Q) {
    int bad = 0;
    for (std::size_t p = 0; p < n; ++p)
        for (std::size_t q = 0; q < Q; ++q)
            if (!same(blocked[shh::block_index<T>(p, q, Q, n)], rows[p * Q + q])) ++bad;
    return bad;
}

template <int L, typename T>
int check() {
    constexpr std::size_t N = std::size_t(L) * L;
    int bad = 0;
    for (std::size_t n : {1, 2, 3, 4, 5, 7, 8, 9, 16, 17, 37}) {
        std::vector<T> xyz(3 * n), x(n), y(n), z(n);
        for (std::size_t p = 0; p < n; ++p) {
            const double t = 0.7 + 1.3 * double(p), f = 0.3 + 2.1 * double(p);
            x[p] = xyz[3 * p] = T(2.5 * std::sin(t) * std::cos(f));
            y[p] = xyz[3 * p + 1] = T(2.5 * std::sin(t) * std::sin(f));
            z[p] = xyz[3 * p + 2] = T(2.5 * std::cos(t));
        }
        if (n > 4) x[3] = y[3] = z[3] = xyz[9] = xyz[10] = xyz[11] = T(0);
        if (n > 8) x[8] = xyz[24] = std::numeric_limits<T>::quiet_NaN();
        if (n > 16) z[16] = xyz[50] = std::numeric_limits<T>::infinity();
        std::vector<T> by(n * N), bg(3 * n * N), bh(9 * n * N), ry(n * N), rg(3 * n * N), rh(9 * n * N);
        // values, gradients, full and packed Hessians; unit inputs (rows 0 .. n as given: the
        // plain entries do not normalise, so compare them on the same raw inputs) and normalised
        shh::sh_block<L, T>(x.data(), y.data(), z.data(), n, by.data());
        shh::sh_batch<L, T>(xyz.data(), n, ry.data());
        bad += compare(by, ry, n, N);
        shh::sh_grad_block<L, T>(x.data(), y.data(), z.data(), n, by.data(), bg.data());
        shh::sh_grad_batch<L, T>(xyz.data(), n, ry.data(), rg.data());
        bad += compare(by, ry, n, N) + compare(bg, rg, n, 3 * N);
        shh::sh_hessian_block<L, T>(x.data(), y.data(), z.data(), n, by.data(), bg.data(), bh.data());
        shh::sh_hessian_batch<L, T>(xyz.data(), n, ry.data(), rg.data(), rh.data());
        bad += compare(by, ry, n, N) + compare(bg, rg, n, 3 * N) + compare(bh, rh, n, 9 * N);
        shh::sh_hessian_packed_block<L, T>(x.data(), y.data(), z.data(), n, by.data(), bg.data(), bh.data());
        shh::sh_hessian_packed_batch<L, T>(xyz.data(), n, ry.data(), rg.data(), rh.data());
        bad += compare(by, ry, n, N) + compare(bg, rg, n, 3 * N) + compare(bh, rh, n, 6 * N);
        const std::size_t b1 = shh::sh_grad_normalized_block<L, T>(x.data(), y.data(), z.data(), n, by.data(), bg.data());
        const std::size_t r1 = shh::sh_grad_normalized_batch<L, T>(xyz.data(), n, ry.data(), rg.data());
        bad += (b1 != r1) + compare(by, ry, n, N) + compare(bg, rg, n, 3 * N);
        const std::size_t b2 = shh::sh_hessian_normalized_block<L, T>(x.data(), y.data(), z.data(), n, by.data(),
                                                                      bg.data(), bh.data());
        const std::size_t r2 = shh::sh_hessian_normalized_batch<L, T>(xyz.data(), n, ry.data(), rg.data(), rh.data());
        const std::size_t invalid = (n > 4) + (n > 8) + (n > 16);
        bad += (b2 != r2) + (r2 != invalid) + compare(by, ry, n, N) + compare(bg, rg, n, 3 * N) +
               compare(bh, rh, n, 9 * N);
    }
    std::printf("L = %d, %s: %d mismatches\n", L, sizeof(T) == 8 ? "double" : "float", bad);
    return bad;
}

int main() {
    int bad = 0;
    bad += check<1, double>() + check<1, float>();
    bad += check<2, double>() + check<2, float>();
    bad += check<3, double>() + check<3, float>();
    bad += check<5, double>() + check<5, float>();
    std::printf("violations: %d\n", bad);
    return bad != 0;
}

// Built with -fsanitize=address,undefined by tests/test_backend_cpp.py: runs single-point and batch
// kernels for a few L and checks the unit-sphere invariants; exit status 1 on a violation.
#include <cmath>
#include <cstdio>
#include <vector>

#include "shh.hpp"

template <int L, typename T>
int check(T tol) {
    constexpr int N = L * L;
    const T pts[] = {T(0.36), T(0.48), T(0.8), T(0), T(0), T(1), T(-0.6), T(0), T(-0.8)};
    std::vector<T> ylm(3 * N), grad(9 * N), hess(27 * N);
    shh::sh_hessian_batch<L, T>(pts, 3, ylm.data(), grad.data(), hess.data());
    int bad = 0;
    for (int p = 0; p < 3; ++p) {
        const T* w = pts + 3 * p;
        for (int l = 0; l < L; ++l) {
            for (int i = l * l; i < (l + 1) * (l + 1); ++i) {
                const T* g = &grad[3 * (p * N + i)];
                const T* h = &hess[9 * (p * N + i)];
                T scale = (l + 1) * (l + 1) * std::sqrt(T(2 * l + 1) / T(12.566370614359172));
                T dot = g[0] * w[0] + g[1] * w[1] + g[2] * w[2];
                T trace = h[0] + h[4] + h[8] + T(l * (l + 1)) * ylm[p * N + i];
                if (std::fabs(dot) > tol * scale || std::fabs(trace) > tol * scale) ++bad;
                for (int a = 0; a < 3; ++a) {
                    T hw = h[3 * a] * w[0] + h[3 * a + 1] * w[1] + h[3 * a + 2] * w[2];
                    if (std::fabs(hw + g[a]) > tol * scale) ++bad;
                    for (int b = 0; b < 3; ++b)
                        if (h[3 * a + b] != h[3 * b + a]) ++bad;
                }
            }
        }
    }
    T one[N], onegrad[3 * N];
    shh::sh_grad<L, T>(pts[0], pts[1], pts[2], one, onegrad);
    for (int i = 0; i < N; ++i)  // the single-point grad kernel agrees with the batch Hessian kernel
        if (std::fabs(one[i] - ylm[i]) > tol) ++bad;
    std::printf("L=%d %s: %d violations\n", L, sizeof(T) == 8 ? "double" : "float", bad);
    return bad;
}

int main() {
    int bad = check<1, double>(1e-13) + check<2, double>(1e-13) + check<4, double>(1e-13) +
              check<8, double>(1e-13) + check<4, float>(1e-5f) + check<8, float>(1e-5f);
    return bad ? 1 : 0;
}

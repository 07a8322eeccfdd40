// Test harness: every generated kernel behind one C ABI, for ctypes.
// shh_eval_<T>(L, level, xyz, n, ylm, grad, hess): level 0 = value, 1 = grad, 2 = hessian.
// Returns 0, or -1 for an L that this build does not cover.
// shh_entry_<T>(L, level, entry, xyz, n, coeffs, ylm, grad, hess): the other entry points, every
// output returned in the AoS layout above (contracted: C = 3 channels, f[3p + c], grad[9p + 3c + a],
// hess[27p + 9c + 3a + b]); entry 0 = *_normalized per point, 1 = *_block, 2 = *_normalized_block,
// 3 = *_contract per point (unit input), 4 = *_contract_normalized_block. Returns the number of
// invalid rows reported (entries 0, 2, 4), or -1 for an L that this build does not cover. SHH_HEADER and SHH_NS pick the
// method: "shh.hpp" / shh (default), "shh_scd.hpp" / shh::scd, "shh_closed_form.hpp" / shh::closed_form.
#ifndef SHH_HEADER
#define SHH_HEADER "shh.hpp"
#define SHH_NS shh
#endif
#include SHH_HEADER

#include <vector>

#ifndef SHH_HARNESS_LMIN
#define SHH_HARNESS_LMIN 1
#endif
#ifndef SHH_HARNESS_LMAX
#define SHH_HARNESS_LMAX 16
#endif

namespace {

template <int L, typename T>
void run(int level, const T* xyz, std::size_t n, T* ylm, T* grad, T* hess) {
    if (level == 0)
        SHH_NS::sh_batch<L, T>(xyz, n, ylm);
    else if (level == 1)
        SHH_NS::sh_grad_batch<L, T>(xyz, n, ylm, grad);
    else
        SHH_NS::sh_hessian_batch<L, T>(xyz, n, ylm, grad, hess);
}

#ifdef SHH_HARNESS_ENTRIES
// Levels compiled for the entries (a bit mask, 1 value, 2 grad, 4 hessian): the L = 16 Hessian
// alone takes a minute to compile per entry point, so large L build the Hessian only.
#ifndef SHH_HARNESS_ENTRY_LEVELS
#define SHH_HARNESS_ENTRY_LEVELS 7
#endif
// Entries compiled (a bit mask over `which`; default all five).
#ifndef SHH_HARNESS_ENTRY_KINDS
#define SHH_HARNESS_ENTRY_KINDS 31
#endif
constexpr int CHANNELS = 3;

// Blocked arrays (Q outputs per point) back to AoS.
template <typename T>
void unblock(const std::vector<T>& blocked, std::size_t n, std::size_t Q, T* aos) {
    for (std::size_t p = 0; p < n; ++p)
        for (std::size_t q = 0; q < Q; ++q) aos[p * Q + q] = blocked[SHH_NS::block_index<T>(p, q, Q, n)];
}

template <int L, typename T, int level>
long entry_at(int which, const T* xyz, std::size_t n, const T* coeffs, T* ylm, T* grad, T* hess) {
    constexpr std::size_t N = std::size_t(L) * L;
    long bad = 0;
    if (!(SHH_HARNESS_ENTRY_KINDS & (1 << which))) return -2;
    if constexpr (bool(SHH_HARNESS_ENTRY_KINDS & 1)) {
        if (which == 0) {
        for (std::size_t p = 0; p < n; ++p) {
            const T *v = xyz + 3 * p;
            bool ok;
            if constexpr (level == 0)
                ok = SHH_NS::sh_normalized<L, T>(v[0], v[1], v[2], ylm + p * N);
            else if constexpr (level == 1)
                ok = SHH_NS::sh_grad_normalized<L, T>(v[0], v[1], v[2], ylm + p * N, grad + 3 * p * N);
            else
                ok = SHH_NS::sh_hessian_normalized<L, T>(v[0], v[1], v[2], ylm + p * N, grad + 3 * p * N,
                                                         hess + 9 * p * N);
            bad += !ok;
        }
        return bad;
    }
    }
    std::vector<T> x(n), y(n), z(n);
    for (std::size_t p = 0; p < n; ++p) x[p] = xyz[3 * p], y[p] = xyz[3 * p + 1], z[p] = xyz[3 * p + 2];
    if (which == 1 || which == 2) {
        std::vector<T> a(n * N), b(3 * n * N), c(9 * n * N);
        if constexpr (bool(SHH_HARNESS_ENTRY_KINDS & 2)) {
            if (which == 1) {
                if constexpr (level == 0) SHH_NS::sh_block<L, T>(x.data(), y.data(), z.data(), n, a.data());
                if constexpr (level == 1)
                    SHH_NS::sh_grad_block<L, T>(x.data(), y.data(), z.data(), n, a.data(), b.data());
                if constexpr (level == 2)
                    SHH_NS::sh_hessian_block<L, T>(x.data(), y.data(), z.data(), n, a.data(), b.data(), c.data());
            }
        }
        if constexpr (bool(SHH_HARNESS_ENTRY_KINDS & 4)) {
            if (which == 2) {
                if constexpr (level == 0)
                    bad = long(SHH_NS::sh_normalized_block<L, T>(x.data(), y.data(), z.data(), n, a.data()));
                if constexpr (level == 1)
                    bad = long(SHH_NS::sh_grad_normalized_block<L, T>(x.data(), y.data(), z.data(), n, a.data(),
                                                                       b.data()));
                if constexpr (level == 2)
                    bad = long(SHH_NS::sh_hessian_normalized_block<L, T>(x.data(), y.data(), z.data(), n, a.data(),
                                                                          b.data(), c.data()));
            }
        }
        unblock(a, n, N, ylm);
        if (level >= 1) unblock(b, n, 3 * N, grad);
        if (level >= 2) unblock(c, n, 9 * N, hess);
        return bad;
    }
    if constexpr (bool(SHH_HARNESS_ENTRY_KINDS & 8)) if (which == 3) {
        for (std::size_t p = 0; p < n; ++p) {
            const T* v = xyz + 3 * p;
            T* f = ylm + CHANNELS * p;
            T* g = grad + 3 * CHANNELS * p;
            T* h = hess + 9 * CHANNELS * p;
            if constexpr (level == 0) SHH_NS::sh_contract<L, CHANNELS, T>(v[0], v[1], v[2], coeffs, f);
            if constexpr (level == 1) SHH_NS::sh_grad_contract<L, CHANNELS, T>(v[0], v[1], v[2], coeffs, f, g);
            if constexpr (level == 2) SHH_NS::sh_hessian_contract<L, CHANNELS, T>(v[0], v[1], v[2], coeffs, f, g, h);
        }
        return 0;
    }
    if constexpr (!bool(SHH_HARNESS_ENTRY_KINDS & 16)) return -2;
    std::vector<T> a(n * CHANNELS), b(3 * n * CHANNELS), c(9 * n * CHANNELS);
    if constexpr (level == 0)
        bad = long(SHH_NS::sh_contract_normalized_block<L, CHANNELS, T>(x.data(), y.data(), z.data(), n, coeffs,
                                                                          a.data()));
    else if constexpr (level == 1)
        bad = long(SHH_NS::sh_grad_contract_normalized_block<L, CHANNELS, T>(x.data(), y.data(), z.data(), n, coeffs,
                                                                               a.data(), b.data()));
    else
        bad = long(SHH_NS::sh_hessian_contract_normalized_block<L, CHANNELS, T>(x.data(), y.data(), z.data(), n,
                                                                                  coeffs, a.data(), b.data(), c.data()));
    unblock(a, n, CHANNELS, ylm);
    if (level >= 1) unblock(b, n, 3 * CHANNELS, grad);
    if (level >= 2) unblock(c, n, 9 * CHANNELS, hess);
    return bad;
}

template <int L, typename T>
long entry(int level, int which, const T* xyz, std::size_t n, const T* coeffs, T* ylm, T* grad, T* hess) {
    if (!(SHH_HARNESS_ENTRY_LEVELS & (1 << level))) return -2;  // not compiled in this build
    if constexpr (bool(SHH_HARNESS_ENTRY_LEVELS & 1))
        if (level == 0) return entry_at<L, T, 0>(which, xyz, n, coeffs, ylm, grad, hess);
    if constexpr (bool(SHH_HARNESS_ENTRY_LEVELS & 2))
        if (level == 1) return entry_at<L, T, 1>(which, xyz, n, coeffs, ylm, grad, hess);
    if constexpr (bool(SHH_HARNESS_ENTRY_LEVELS & 4))
        if (level == 2) return entry_at<L, T, 2>(which, xyz, n, coeffs, ylm, grad, hess);
    return -2;
}

template <typename T, int L = SHH_HARNESS_LMIN>
long dispatch_entry(int bands, int level, int which, const T* xyz, std::size_t n, const T* coeffs, T* ylm, T* grad,
                    T* hess) {
    if constexpr (L > SHH_HARNESS_LMAX) {
        return -1;
    } else {
        if (bands == L) return entry<L, T>(level, which, xyz, n, coeffs, ylm, grad, hess);
        return dispatch_entry<T, L + 1>(bands, level, which, xyz, n, coeffs, ylm, grad, hess);
    }
}

#endif  // SHH_HARNESS_ENTRIES

template <typename T, int L = SHH_HARNESS_LMIN>
int dispatch(int bands, int level, const T* xyz, std::size_t n, T* ylm, T* grad, T* hess) {
    if constexpr (L > SHH_HARNESS_LMAX) {
        return -1;
    } else {
        if (bands == L) {
            run<L, T>(level, xyz, n, ylm, grad, hess);
            return 0;
        }
        return dispatch<T, L + 1>(bands, level, xyz, n, ylm, grad, hess);
    }
}

}  // namespace

extern "C" int shh_eval_double(int bands, int level, const double* xyz, std::size_t n, double* ylm, double* grad,
                               double* hess) {
    return dispatch<double>(bands, level, xyz, n, ylm, grad, hess);
}

extern "C" int shh_eval_float(int bands, int level, const float* xyz, std::size_t n, float* ylm, float* grad,
                              float* hess) {
    return dispatch<float>(bands, level, xyz, n, ylm, grad, hess);
}

#ifdef SHH_HARNESS_ENTRIES
extern "C" long shh_entry_double(int bands, int level, int which, const double* xyz, std::size_t n,
                                 const double* coeffs, double* ylm, double* grad, double* hess) {
    return dispatch_entry<double>(bands, level, which, xyz, n, coeffs, ylm, grad, hess);
}

extern "C" long shh_entry_float(int bands, int level, int which, const float* xyz, std::size_t n, const float* coeffs,
                                float* ylm, float* grad, float* hess) {
#ifdef SHH_HARNESS_ENTRY_DOUBLE_ONLY
    (void)bands, (void)level, (void)which, (void)xyz, (void)n, (void)coeffs, (void)ylm, (void)grad, (void)hess;
    return -2;  // not compiled in this build
#else
    return dispatch_entry<float>(bands, level, which, xyz, n, coeffs, ylm, grad, hess);
#endif
}
#endif

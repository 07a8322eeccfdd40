// Test harness: every generated kernel behind one C ABI, for ctypes.
// shh_eval_<T>(L, level, xyz, n, ylm, grad, hess): level 0 = value, 1 = grad, 2 = hessian.
// Returns 0, or -1 for an L that this build does not cover. SHH_HEADER and SHH_NS pick the
// method: "shh.hpp" / shh (default), "shh_scd.hpp" / shh::scd, "shh_closed_form.hpp" / shh::closed_form.
#ifndef SHH_HEADER
#define SHH_HEADER "shh.hpp"
#define SHH_NS shh
#endif
#include SHH_HEADER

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

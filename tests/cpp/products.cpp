// tests/test_products.py's harness: shh_products.hpp's entry points (sh_vjp, sh_jvp, sh_hvp) for
// L = SHH_HARNESS_LMIN .. SHH_HARNESS_LMAX, in double and (without SHH_HARNESS_DOUBLE_ONLY) float,
// behind one C function per precision.
#include <cstddef>
#include <utility>

#include "shh_products.hpp"

namespace {

// which: 0 vjp (a: vjp, b: the contracted value or null), 1 jvp (a: jvp, b: the values or null),
// 2 hvp (a: hvp, b: the vjp or null)
template <int L, typename T>
long run(int which, const T* xyz, std::size_t n, const T* cot, const T* tangent, T* a, T* b) {
    switch (which) {
        case 0: return long(shh::sh_vjp<L, T>(xyz, n, cot, a, b));
        case 1: return long(shh::sh_jvp<L, T>(xyz, n, tangent, a, b));
        case 2: return long(shh::sh_hvp<L, T>(xyz, n, cot, tangent, a, b));
        default: return -2;
    }
}

template <typename T, int... l>
long dispatch(std::integer_sequence<int, l...>, int bands, int which, const T* xyz, std::size_t n, const T* cot,
              const T* tangent, T* a, T* b) {
    long result = -1;   // no kernel for this L
    ((bands == SHH_HARNESS_LMIN + l ? (result = run<SHH_HARNESS_LMIN + l, T>(which, xyz, n, cot, tangent, a, b), 0)
                                    : 0), ...);
    return result;
}

using Levels = std::make_integer_sequence<int, SHH_HARNESS_LMAX - SHH_HARNESS_LMIN + 1>;

}  // namespace

extern "C" {

long shh_products_double(int bands, int which, const double* xyz, std::size_t n, const double* cot,
                         const double* tangent, double* a, double* b) {
    return dispatch<double>(Levels{}, bands, which, xyz, n, cot, tangent, a, b);
}

#ifndef SHH_HARNESS_DOUBLE_ONLY
long shh_products_float(int bands, int which, const float* xyz, std::size_t n, const float* cot,
                        const float* tangent, float* a, float* b) {
    return dispatch<float>(Levels{}, bands, which, xyz, n, cot, tangent, a, b);
}
#endif
}

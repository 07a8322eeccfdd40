// The supplement's signature, shh::shhessian<L>, on GLM types: prints ylm, glm, hlm for one direction.
#include <array>
#include <cstdio>

#include "shh_glm.hpp"

#ifndef SHH_HAVE_GLM
#error "glm/glm.hpp not found: install libglm-dev"
#endif

int main(int argc, char** argv) {
    (void)argc;
    (void)argv;
    constexpr std::size_t L = 4;
    float ylm[L * L];
    std::array<glm::vec3, L * L> g;
    std::array<glm::mat3, L * L> h;
    shh::shhessian<L>(0.36f, 0.48f, 0.8f, ylm, g, h);
    for (std::size_t i = 0; i < L * L; ++i) {
        std::printf("%.9g %.9g %.9g %.9g", ylm[i], g[i].x, g[i].y, g[i].z);
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) std::printf(" %.9g", h[i][a][b]);
        std::printf("\n");
    }
    return 0;
}

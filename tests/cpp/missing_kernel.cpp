// Must not compile: L = 17 is beyond the 16 bands generated (tests/test_backend_cpp.py).
#include "shh.hpp"

int main() {
    double ylm[17 * 17];
    shh::sh<17, double>(0.0, 0.0, 1.0, ylm);
    return 0;
}

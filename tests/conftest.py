import os

import pytest

# Kernels that shh_kernels compiles on first use (L > 8) are built at -O1 in the test session (the
# compiler's time, not the checks, dominated those tests at the users' -O3); the same generated
# code, checked against the same references. test_native's first-use test builds at the users'
# default flags. Subprocesses (the wheel, the CLI) inherit this.
os.environ.setdefault("SHH_NATIVE_LAZY_FLAGS", "-O1 -march=native")

# Bound for the exhaustive (slow) checks; CI runs them at a smaller bound.
EXHAUSTIVE_LMAX = int(os.environ.get("SHH_EXHAUSTIVE_LMAX", "6"))


@pytest.fixture(scope="session")
def exhaustive_lmax():
    return EXHAUSTIVE_LMAX

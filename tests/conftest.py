import os

import pytest

# pip install compiles every kernel library; one that a test makes shh_kernels compile on first
# use (a library missing from the install) is built at -O1 here: the same generated code, checked
# against the same references. test_native's first-use test builds at the users' default flags.
# Subprocesses (the wheel, the CLI) inherit this.
os.environ.setdefault("SHH_NATIVE_LAZY_FLAGS", "-O1 -march=native")

# Bound for the exhaustive (slow) checks; CI runs them at a smaller bound.
EXHAUSTIVE_LMAX = int(os.environ.get("SHH_EXHAUSTIVE_LMAX", "6"))


@pytest.fixture(scope="session")
def exhaustive_lmax():
    return EXHAUSTIVE_LMAX

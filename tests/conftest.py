import os

import pytest

# Bound for the exhaustive (slow) checks; CI runs them at a smaller bound.
EXHAUSTIVE_LMAX = int(os.environ.get("SHH_EXHAUSTIVE_LMAX", "6"))


@pytest.fixture(scope="session")
def exhaustive_lmax():
    return EXHAUSTIVE_LMAX

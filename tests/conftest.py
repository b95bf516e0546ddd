"""Suite-wide fixtures."""

import pytest

from policies.finger_model import CACHE_ENV


@pytest.fixture(scope="session", autouse=True)
def hermetic_profile_cache(tmp_path_factory):
    """Every test (and every experiment it starts) solves or loads model profiles in a fresh temporary
    cache, so results never depend on what an earlier run left in ~/.cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv(CACHE_ENV, str(tmp_path_factory.mktemp("tendonhand_cache")))
    yield
    mp.undo()

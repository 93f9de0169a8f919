import pytest

from tests.powersys.dyn_helpers import fault_run


@pytest.fixture(scope="session")
def two_area_fault():
    """The dissertation's disturbance on two-area, 30 s at 5 ms, no PSS."""
    return fault_run("two-area")

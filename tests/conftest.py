import pytest

import spinewalk as sw


@pytest.fixture(scope="session")
def default_run():
    """The paper's default 40 s run, with time series (shared: it is the most used fixture)."""
    return sw.simulate()

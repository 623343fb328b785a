import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("jaxik", deadline=None, max_examples=40, derandomize=True)
settings.load_profile("jaxik")


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)

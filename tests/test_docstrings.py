import doctest

import pytest

import jaxik._fk
import jaxik._ik
import jaxik._interference
import jaxik._manipulator

MODULES = [jaxik._manipulator, jaxik._ik, jaxik._fk, jaxik._interference]


@pytest.mark.slow
@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_docstring_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0

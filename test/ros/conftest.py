"""Fixtures of the tests that run nodes in this process (over DDS on loopback)."""

import itertools
import os

import pytest

from ros_harness import Harness

_names = itertools.count()


@pytest.fixture
def harness(request):
    """Make Harnesses in fresh namespaces (named after the test module); close them after."""
    made = []
    stem = request.module.__name__.rsplit('.', 1)[-1].removeprefix('test_')

    def make(overrides=(), start=True):
        h = Harness(f'/{stem}_{os.getpid()}_{next(_names)}', overrides, start)
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()

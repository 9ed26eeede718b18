"""The suite's own setup (conftest.py): what it compiles with."""

import jax
import pytest


def test_the_suite_compiles_with_most_optimizations_off():
    assert jax.config.read("jax_disable_most_optimizations") is True


@pytest.mark.optimized
def test_a_test_marked_optimized_compiles_as_training_does():
    assert jax.config.read("jax_disable_most_optimizations") is False

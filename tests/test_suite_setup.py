"""The suite's own setup (conftest.py): what it compiles with."""

import os

import jax
import pytest


def test_the_suite_compiles_with_most_optimizations_off():
    if os.environ["JAX_DISABLE_MOST_OPTIMIZATIONS"] != "1":
        pytest.skip("this run was asked to compile as training does (JAX_DISABLE_MOST_OPTIMIZATIONS)")
    assert jax.config.read("jax_disable_most_optimizations") is True


def test_the_suite_compiles_with_its_xla_flags():
    from conftest import SUITE_XLA_FLAGS

    flags = os.environ["XLA_FLAGS"].split()
    for flag in SUITE_XLA_FLAGS:
        assert flag in flags or any(f.startswith(flag.split("=")[0] + "=") for f in flags), flag


@pytest.mark.optimized
def test_a_test_marked_optimized_compiles_as_training_does():
    assert jax.config.read("jax_disable_most_optimizations") is False

"""LLVM's SLP vectorizer is on while the kernels written for it compile, for them and the
kernels they compile on the way, and as numba has it for everything else."""

import numba
import pytest
from numba.core import config, event

from sls_env.dem.slp_vectorizer import SLPWhileCompiling


def fresh_kernel(module, function=None):
    """A jitted function named ``kernel`` never compiled before, as if defined in
    ``module``; it calls ``function`` (a jitted one) when given."""
    if function is None:
        def kernel(value):
            return value + 1
    else:
        def kernel(value):
            return function(value) + 1

    kernel.__module__, kernel.__qualname__ = module, "kernel"
    return numba.njit(kernel)


class SettingAtStart(event.Listener):
    """numba's SLP setting as each compilation starts, by the compiled function's module."""

    def __init__(self):
        self.seen = []

    def on_start(self, compile_event):
        self.seen.append((compile_event.data["dispatcher"].py_func.__module__, config.SLP_VECTORIZE))

    def on_end(self, compile_event):
        pass


@pytest.fixture
def setting_at_start():
    """A recorder behind a listener of its own for the kernels named ``kernel`` in
    ``sls_env.dem.kernels`` and ``sls_env.envs.tracking`` (registered first, so that it has
    set the setting when the recorder looks), both unregistered after the test."""
    switch = SLPWhileCompiling({"sls_env.dem.kernels.kernel", "sls_env.envs.tracking.kernel"})
    recorder = SettingAtStart()
    event.register("numba:compile", switch)
    event.register("numba:compile", recorder)
    yield recorder
    event.unregister("numba:compile", recorder)
    event.unregister("numba:compile", switch)


def test_slp_is_on_while_the_kernels_written_for_it_compile_and_as_it_was_after(setting_at_start):
    before = config.SLP_VECTORIZE
    fresh_kernel("some_other_package.module")(1)
    fresh_kernel("sls_env.dem.consolidation")(1)  # a kernel of this package not written for it
    fresh_kernel("sls_env.dem.kernels")(1)
    assert config.SLP_VECTORIZE == before
    assert setting_at_start.seen == [("some_other_package.module", before), ("sls_env.dem.consolidation", before),
                                     ("sls_env.dem.kernels", 1)]


def test_kernels_compiled_on_the_way_are_vectorized_too(setting_at_start):
    before = config.SLP_VECTORIZE
    helper = fresh_kernel("some_other_package.module")
    fresh_kernel("sls_env.envs.tracking", helper)(1)
    assert config.SLP_VECTORIZE == before
    assert setting_at_start.seen == [("sls_env.envs.tracking", 1), ("some_other_package.module", 1)]


def test_a_failed_compilation_restores_the_setting(setting_at_start):
    before = config.SLP_VECTORIZE

    def broken(value):
        return undefined_name + value  # noqa: F821

    broken.__module__ = "sls_env.dem.kernels"
    broken.__qualname__ = "kernel"
    with pytest.raises(numba.core.errors.TypingError):
        numba.njit(broken)(1)
    assert config.SLP_VECTORIZE == before


def test_importing_the_engine_installs_the_switch_once_for_kernels_that_exist():
    import importlib

    from sls_env.dem.slp_vectorizer import SLP_KERNELS, vectorize_kernels

    assert vectorize_kernels() is vectorize_kernels()
    for name in SLP_KERNELS:  # a renamed kernel would silently lose its vector lanes
        module, function = name.rsplit(".", 1)
        assert hasattr(importlib.import_module(module), function), name

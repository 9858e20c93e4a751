"""Strict numerics for every test, as equinox's own suite does; two CPU devices for seed sharding."""

import os
import tempfile

# Set before JAX starts (and without importing qdframe before the jaxtyping hook does).
os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2"
# `qdframe run` keeps compiled programs; in tests, not in the user's cache.
os.environ["QDFRAME_COMPILE_CACHE"] = tempfile.mkdtemp(prefix="qdframe-compiled-")

import jax  # noqa: E402
import pytest

jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")
# No persistent compile cache inside the test process: with it on (the CLI tests turn it
# on for the rest of the session), XLA segfaulted serialising an executable late in full
# runs, three times at different tests. Tests that check the cache run it in a subprocess.
jax.config.update("jax_enable_compilation_cache", False)


@pytest.fixture
def key() -> jax.Array:
    return jax.random.key(0)

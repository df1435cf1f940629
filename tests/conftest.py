"""Fixtures shared by the unit tests."""
import pytest
import torch

from ganvo_lite.runtime import configure_torch


@pytest.fixture(autouse=True)
def _deterministic_torch():
    """Each test starts from the same RNG state, 2 CPU threads (the course machines) and subnormal floats
    flushed to zero, as the command line runs (``runtime.configure_torch``: GAN steps ~10x faster)."""
    torch.manual_seed(0)
    configure_torch(threads=2, flush_denormal=True)
    yield


@pytest.fixture(scope="session")
def mini_root():
    """Root of the miniature dataset, rendered on first use (deterministic from its seed)."""
    from ganvo_lite.mini import ensure_mini

    return ensure_mini()

"""Fixtures shared by the unit tests."""
import pytest
import torch


@pytest.fixture(autouse=True)
def _deterministic_torch():
    """Each test starts from the same RNG state and 2 CPU threads (the course machines)."""
    torch.manual_seed(0)
    torch.set_num_threads(2)
    yield


@pytest.fixture(scope="session")
def mini_root():
    """Root of the miniature dataset, rendered on first use (deterministic from its seed)."""
    from ganvo_lite.data.synthetic import ensure_mini

    return ensure_mini()

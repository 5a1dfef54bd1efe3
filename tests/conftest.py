"""Fixtures shared by several test modules."""

import os

import pytest
import torch

# No episode packages (prosky.train.episode_cache) in the suite, nor builder processes beside it: every
# compiled episode goes through torch.compile, here and in the CLI processes the tests start (they
# inherit this). tests/test_episode_cache.py turns the cache on in a folder of its own.
os.environ["PROSKY_EPISODE_CACHE"] = "0"


@pytest.fixture(scope="module")
def one_thread():
    """Small tensors: one intra-op thread is faster and immune to oversubscription (restored after)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)

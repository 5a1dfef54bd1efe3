"""The shared argument rules of prosky.errors: what counts as an integer, a count and a seed."""

from __future__ import annotations

import enum

import numpy as np
import pytest
import torch

from prosky.errors import MAX_SEED, as_integer, check_count, check_seed


class Size(enum.IntEnum):
    SMALL = 3


def test_as_integer_takes_ints_and_numpy_integers_only():
    for value, want in ((5, 5), (Size.SMALL, 3), (np.int64(7), 7), (np.uint8(255), 255), (2**70, 2**70)):
        got = as_integer(value)
        assert got == want and type(got) is int, value  # an IntEnum or a numpy integer as a plain int
    for value in (True, np.bool_(True), 5.0, np.float64(5), "5", None, np.array(5), torch.tensor(5)):
        assert as_integer(value) is None, value


def test_counts_and_seeds_are_refused_by_name_and_rule():
    check_count("pop_size", Size.SMALL, low=3)
    check_count("checkpoint_every", None, or_none=True)
    for bad in (2, 2.5, True, None, "4"):
        with pytest.raises(ValueError, match=r"^pop_size: must be an integer >= 3, got "):
            check_count("pop_size", bad, low=3)
    with pytest.raises(ValueError, match=r"^every: must be an integer >= 1 or None, got 0"):
        check_count("every", 0, or_none=True)
    for good in (None, 0, MAX_SEED, np.int64(MAX_SEED)):
        check_seed("seed", good)
    for bad in (-1, MAX_SEED + 1, 1.0, False):
        with pytest.raises(ValueError, match=r"^seed: must be None or an integer in \[0, 2\^63 - 1\], got "):
            check_seed("seed", bad)


def test_as_float_takes_real_numbers_within_float_s_range():
    from prosky.errors import as_float

    for value, want in ((2, 2.0), (np.float32(0.5), 0.5), (np.int64(3), 3.0), (float("inf"), float("inf"))):
        got = as_float(value)
        assert got == want and type(got) is float, value
    for value in (True, "1.0", None, 10**400, np.array([1.0]), torch.tensor(1.0)):
        assert as_float(value) is None, value

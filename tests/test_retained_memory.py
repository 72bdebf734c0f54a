"""``kincal.model.batch.retained_memory``: inside it, large blocks come from the heap and are reused; outside, from mmap as glibc does."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from kincal.model.batch import RETAINED_BYTES, _glibc, retained_memory

BLOCK = 64 * 1024 * 1024  # past glibc's largest dynamic mmap threshold (32 MB)
IS_MMAPPED = 0x2  # the flag in a glibc chunk's size word, just before the block


def _mmapped(array: np.ndarray) -> bool:
    """Whether glibc served the block of ``array`` by mmap (its chunk header says so)."""
    return bool(ctypes.c_size_t.from_address(array.ctypes.data - ctypes.sizeof(ctypes.c_size_t)).value & IS_MMAPPED)


@pytest.mark.skipif(_glibc() is None, reason="glibc's allocator only")
def test_large_blocks_come_from_the_heap_inside_and_from_mmap_outside():
    assert BLOCK < RETAINED_BYTES
    before = np.empty(BLOCK // 8)
    assert _mmapped(before)
    del before
    with retained_memory():
        with retained_memory():  # nested: the outer one restores
            first = np.empty(BLOCK // 8)
            assert not _mmapped(first)
            address = first.ctypes.data
            del first
            second = np.empty(BLOCK // 8)
            assert not _mmapped(second) and second.ctypes.data == address  # the freed block, reused
            del second
        assert not _mmapped(np.empty(BLOCK // 8))
    after = np.empty(BLOCK // 8)
    assert _mmapped(after)


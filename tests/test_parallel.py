"""Tests of forcepos.parallel: chunks in order on any executor, retried once, never dropped."""

import concurrent.futures
import os

import pytest

from forcepos.parallel import ChunkFailure, chunk_ranges, map_chunks, resolve_executor


def square_sum(start, stop):
    return sum(i * i for i in range(start, stop))


def fails_once(start, stop, marker_dir):
    """Fails the first time chunk ``start`` is run (a file marks the attempt), then works."""
    marker = os.path.join(marker_dir, f"chunk{start}")
    if not os.path.exists(marker):
        open(marker, "w").close()
        raise RuntimeError(f"worker lost on chunk {start}")
    return square_sum(start, stop)


def always_fails_on_3(start, stop):
    if start == 3:
        raise ValueError("bad chunk")
    return square_sum(start, stop)


def test_chunk_ranges_cover_everything_in_whole_blocks():
    assert chunk_ranges(10, 4) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_ranges(10, 3, block=2) == [(0, 4), (4, 8), (8, 10)]
    assert chunk_ranges(0, 5) == []
    with pytest.raises(ValueError, match="chunk_size must be an integer >= 1; got 0"):
        chunk_ranges(10, 0)


@pytest.mark.parametrize("executor", [None, "thread pool", "processes"])
def test_results_come_back_in_order_whatever_the_executor(executor):
    chunks = chunk_ranges(1000, 37)
    expected = [square_sum(a, b) for a, b in chunks]
    if executor == "thread pool":
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            assert map_chunks(square_sum, chunks, executor=pool, progress=False) == expected
    else:
        assert map_chunks(square_sum, chunks, executor=executor, progress=False) == expected


def test_a_failed_chunk_is_retried_once(tmp_path):
    chunks = [(a, b, str(tmp_path)) for a, b in chunk_ranges(20, 5)]
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        out = map_chunks(fails_once, chunks, executor=pool, progress=False)
    assert out == [square_sum(a, b) for a, b, _ in chunks]
    assert len(os.listdir(tmp_path)) == len(chunks)  # every chunk failed once


def test_a_chunk_that_fails_twice_is_reported_by_index_and_nothing_is_lost():
    chunks = [(i, i + 1) for i in range(6)]
    with pytest.raises(
        ChunkFailure, match=r"1 of 6 chunks failed after a retry \(chunks \[3\]\)"
    ) as err:
        map_chunks(always_fails_on_3, chunks, progress=False)
    assert list(err.value.failed) == [3] and isinstance(err.value.failed[3], ValueError)
    assert err.value.results == [0, 1, 4, None, 16, 25]
    with pytest.raises(ChunkFailure):
        map_chunks(always_fails_on_3, chunks, progress=False, retries=0)


def test_bad_executors_are_refused():
    with pytest.raises(ValueError, match="executor must be None, 'processes' or a concurrent"):
        resolve_executor("threads")
    with pytest.raises(ValueError, match="something with submit"):
        resolve_executor(42)


def test_a_submission_that_raises_is_a_failed_chunk():
    # a pool that refuses the second chunk's submission twice (first try and retry)
    class Refusing(concurrent.futures.ThreadPoolExecutor):
        def submit(self, fn, *args):
            if args[0] == 1:
                raise RuntimeError("scheduler gone")
            return super().submit(fn, *args)

    with Refusing(2) as pool, pytest.raises(ChunkFailure, match=r"chunks \[1\]\)") as info:
        map_chunks(square_sum, [(0, 1), (1, 2), (2, 3)], executor=pool, progress=False)
    assert info.value.results == [0, None, 4]
    assert isinstance(info.value.failed[1], RuntimeError)

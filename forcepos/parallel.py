"""Chunked work on any ``concurrent.futures`` executor: in order, retried once, with a progress bar.

The executor is ``None`` (this process), ``"processes"`` (a process pool of this machine's
cores, shut down after) or any ``concurrent.futures.Executor`` you manage, e.g.
``ProcessPoolExecutor(4)`` or a Dask cluster's ``client.get_executor()``.

Dask clusters
-------------
Connect over TLS with a certificate signed by the cluster's CA, never to an open ``tcp://``
port (the scheduler runs what any client sends it)::

    from distributed import Client
    from distributed.security import Security

    from forcepos.montecarlo import monte_carlo
    from forcepos.study import paper

    security = Security(
        tls_ca_file="ca.pem",  # the cluster's CA
        tls_client_cert="client.pem",  # this client's certificate and key, signed by it
        tls_client_key="client-key.pem",
        require_encryption=True,  # refuse any unencrypted connection
    )
    with Client("tls://scheduler.example.org:8786", security=security) as client:
        mc = monte_carlo(paper.controller(2), paper.FIG9, n=100_000, seed=8, k_E=(1e4, 1e7),
                         executor=client.get_executor(), chunk_size=500)

The scheduler and workers are started with the same CA and their own certificates
(``dask scheduler --protocol tls --tls-ca-file ca.pem --tls-cert scheduler.pem --tls-key
scheduler-key.pem``, ``dask worker tls://scheduler.example.org:8786 --nthreads 1
--tls-ca-file ca.pem --tls-cert worker.pem --tls-key worker-key.pem``), and need forcepos
installed at the client's version.
"""

from __future__ import annotations

import concurrent.futures
import math
import os
from dataclasses import dataclass

from ._checks import ArgumentTypeError, check_integer

__all__ = ["ChunkFailure", "map_chunks", "chunk_ranges", "resolve_executor"]


class ChunkFailure(RuntimeError):
    """Some chunks failed twice (once, then on their retry); the finished ones are kept.

    Attributes
    ----------
    failed : dict
        ``chunk index -> exception`` of the last attempt.
    results : list
        One entry per chunk, in order; ``None`` where the chunk failed.
    """

    def __init__(self, failed: dict, results: list):
        self.failed = failed
        self.results = results
        first = next(iter(failed.items()))
        super().__init__(
            f"{len(failed)} of {len(results)} chunks failed after a retry (chunks "
            f"{sorted(failed)}); the first: chunk {first[0]}: {type(first[1]).__name__}: "
            f"{first[1]}. The {len(results) - len(failed)} finished chunks are in .results"
        )


@dataclass(frozen=True)
class _Local:
    """The executor of ``executor=None``: runs each chunk here, when its result is asked for."""

    def submit(self, fn, *args):
        return _Deferred(fn, args)


@dataclass(frozen=True, eq=False)
class _Deferred:
    fn: object
    args: tuple

    def result(self):
        return self.fn(*self.args)


def resolve_executor(executor):
    """``(executor, owned)``: ``None`` runs here; ``"processes"`` a process pool of this machine's
    cores (owned: shut down after use); any ``concurrent.futures.Executor`` (a
    ``ProcessPoolExecutor``, a Dask cluster's ``distributed.Client(...).get_executor()``) as is.

    Parameters
    ----------
    executor : None, "processes" or concurrent.futures.Executor
        Where to run: here, a process pool of this machine's cores, or the executor given.
    """
    if executor is None:
        return _Local(), False
    if isinstance(executor, str):
        if executor != "processes":
            raise ValueError(
                "executor must be None, 'processes' or a concurrent.futures.Executor; got "
                f"{executor!r}"
            )
        return concurrent.futures.ProcessPoolExecutor(max_workers=os.cpu_count() or 1), True
    if not callable(getattr(executor, "submit", None)):
        raise ValueError(
            "executor must be None, 'processes' or a concurrent.futures.Executor (something "
            f"with submit); got {type(executor).__name__}"
        )
    return executor, False


def chunk_ranges(n: int, chunk_size: int, block: int = 1) -> list:
    """``[(start, stop), ...]`` covering ``range(n)`` in chunks of ``chunk_size`` items.

    ``chunk_size`` is rounded up to a multiple of ``block``, so that chunks are made of whole
    blocks: work done per block then never depends on how the items were chunked.

    Parameters
    ----------
    n : int
        Items, >= 0.
    chunk_size : int
        Items per chunk, >= 1 (rounded up to a multiple of ``block``).
    block : int
        Items per block, >= 1.
    """
    n = check_integer("n", n, minimum=0)
    chunk_size = check_integer("chunk_size", chunk_size, minimum=1)
    block = check_integer("block", block, minimum=1)
    size = math.ceil(chunk_size / block) * block
    return [(start, min(start + size, n)) for start in range(0, n, size)]


def map_chunks(fn, chunks, *, executor=None, progress=True, desc="", sizes=None, retries=1):
    """``[fn(*chunk) for chunk in chunks]``, on ``executor``, in order.

    A chunk that raises, or whose submission raises, is submitted again (``retries`` times); one
    that still fails is reported by index in a :class:`ChunkFailure` raised after the others
    finished, which keeps their results. Nothing is dropped silently.

    Parameters
    ----------
    fn : callable
        Module-level (picklable) for a process pool or a cluster.
    chunks : sequence of tuple
        The arguments of each call.
    executor : None, "processes" or concurrent.futures.Executor
        See :func:`resolve_executor`.
    progress : bool or callable
        A progress bar (tqdm: a widget in JupyterLab, text in a terminal) counting ``sizes``;
        a callable instead is called as ``progress(done, total)`` (items) after each chunk
        (e.g. an explorer's own progress bar).
    desc : str
        The bar's label.
    sizes : sequence of int, optional
        Items per chunk, for the bar (default 1 each).
    retries : int
        Further attempts of a failed chunk, >= 0.

    Returns
    -------
    list
        One result per chunk, in the order of ``chunks``.
    """
    from tqdm.auto import tqdm

    chunks = list(chunks)
    retries = check_integer("retries", retries, minimum=0)
    sizes = [1] * len(chunks) if sizes is None else list(sizes)
    pool, owned = resolve_executor(executor)
    results: list = [None] * len(chunks)
    failed: dict = {}
    report = progress if callable(progress) else None
    bar = tqdm(total=sum(sizes), desc=desc or None, disable=report or not progress, leave=False)
    done_items = 0

    def submit(i):
        """The chunk's future; a submission that raises (a shut-down pool, a lost scheduler)
        is a failed attempt of that chunk, like a chunk that raises."""
        try:
            future = pool.submit(fn, *chunks[i])
        except Exception as err:  # noqa: BLE001 - retried, then reported by index
            failed_submission = concurrent.futures.Future()
            failed_submission.set_exception(err)
            return failed_submission
        if not isinstance(pool, _Local) and not isinstance(future, concurrent.futures.Future):
            raise ArgumentTypeError(
                f"executor must be a concurrent.futures.Executor: its submit must return a "
                f"concurrent.futures.Future; {type(pool).__name__}.submit returned "
                f"{type(future).__name__}"
            )
        return future

    try:
        attempts = dict.fromkeys(range(len(chunks)), 0)
        pending = {submit(i): i for i in range(len(chunks))}
        while pending:
            if owned or not isinstance(pool, _Local):
                done, _ = concurrent.futures.wait(
                    pending, return_when=concurrent.futures.FIRST_COMPLETED
                )
            else:  # here: one chunk after the other, in order
                done = [next(iter(pending))]
            for future in done:
                i = pending.pop(future)
                try:
                    results[i] = future.result()
                except Exception as err:  # noqa: BLE001 - retried, then reported by index
                    if attempts[i] < retries:
                        attempts[i] += 1
                        pending[submit(i)] = i
                    else:
                        failed[i] = err
                    continue
                bar.update(sizes[i])
                if report is not None:
                    done_items += sizes[i]
                    report(done_items, sum(sizes))
    finally:
        bar.close()
        if owned:
            pool.shutdown()
    if failed:
        raise ChunkFailure(dict(sorted(failed.items())), results)
    return results

"""The CI gate on a Dask cluster: one task per part, results in the baseline's order.

``fixverify check BASELINE --scheduler ADDRESS`` sends every part to the scheduler at
ADDRESS (``tcp://host:8786``, or a scheduler file's path); ``--scheduler local`` starts a
LocalCluster of ``-j`` single-threaded worker processes on this machine. Install with
``pip install 'fixverify[cluster]'``; the workers need fixverify installed too (the same
version: a task is ``fixverify.gate.check.check_part`` and its baseline entry).

Faults:

* a part whose task raises is that part's error (``check_part`` turns any exception into
  an errored CheckResult, a JUnit ``<error>``); the other parts go on;
* a worker that dies mid-task (killed, out of memory) loses no part: the part is submitted
  once more and runs on another worker; dying again makes it an error. On a LocalCluster
  the scheduler is told to give up on a task after its first dead worker
  (``distributed.scheduler.allowed-failures = 0``) so that exactly one retry is ours; a
  scheduler of your own applies its own setting (Dask's default retries 3 times) before
  ours. Parts are long tasks: the gate keeps one part in flight per worker thread, so
  none waits behind another on a busy worker while one is idle, and a dead worker takes
  only the part it was running with it.

The decomposition cache: each worker reads and writes ``FIXVERIFY_CACHE`` (default
``~/.cache/fixverify``) as it sees it. :func:`cache_sharing` asks every worker to find a
marker another wrote, so the gate can say whether the cache is shared.
"""

from __future__ import annotations

import logging
import os
import socket
import uuid
from typing import Callable

from ..errors import OptionError
from .check import BaselinePart, CheckResult, check_part, errored

__all__ = ["cache_sharing", "close", "connect", "run_on_cluster"]


#: LocalCluster settings: give up on a task after its first dead worker (the gate's own
#: retry is the one), and no statistical profiler or GIL monitor in the workers (they
#: sample the running task every few ms; the gate reads neither; measured: no change in
#: wall time on 8 parts, so this is only to keep the workers quiet).
LOCAL_CONFIG = {"distributed.scheduler.allowed-failures": 0,
                "distributed.worker.profile.enabled": False,
                "distributed.admin.system-monitor.gil.enabled": False}


def _distributed():
    try:
        import distributed
    except ModuleNotFoundError:
        raise OptionError("--scheduler needs Dask distributed: pip install 'fixverify[cluster]'") from None
    return distributed


def connect(scheduler: str, jobs: int):
    """A Client: to a new LocalCluster of ``jobs`` workers (``"local"``), or to the
    scheduler at an address or in a scheduler file."""
    distributed = _distributed()
    import dask

    if scheduler == "local":
        with dask.config.set(LOCAL_CONFIG):
            cluster = distributed.LocalCluster(
                n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.CRITICAL)
        return distributed.Client(cluster)
    try:
        if os.path.isfile(scheduler):
            return distributed.Client(scheduler_file=scheduler, timeout="20s")
        return distributed.Client(scheduler, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise OptionError(f"--scheduler {scheduler}: cannot connect ({exc.__class__.__name__}: "
                          f"{str(exc).splitlines()[0] if str(exc) else 'no answer'}); start one "
                          "with `dask scheduler`, or give --scheduler local") from None


def close(client) -> None:
    """Close a client from :func:`connect`, and the LocalCluster it started, if any."""
    cluster = client.cluster
    client.close()
    if cluster is not None:
        cluster.close()


def run_on_cluster(parts: list[BaselinePart], scheduler: str, jobs: int = 2,
                   progress: Callable[[int, int], None] | None = None,
                   client=None, retried_out: list | None = None) -> list[CheckResult]:
    """Check every part as one task; results in the order of ``parts`` (module doc).

    ``client``: an open Client to use instead of connecting to ``scheduler``;
    ``retried_out``: a list that receives the names of parts resubmitted after their
    worker died."""
    distributed = _distributed()
    own = client is None
    client = connect(scheduler, jobs) if own else client
    try:
        run = uuid.uuid4().hex[:8]
        results: list[CheckResult | None] = [None] * len(parts)
        retried: set[int] = set()
        futures: dict = {}
        queue = distributed.as_completed()
        waiting = list(range(len(parts)))

        def submit(i: int, suffix: str = "") -> None:
            fut = client.submit(check_part, parts[i], key=f"fixverify-check-{run}-{i}{suffix}",
                                pure=False)
            futures[fut] = i
            queue.add(fut)

        def fill() -> None:
            """One part in flight per worker thread: none waits behind another on a busy
            worker, and a dead worker takes only the part it was running."""
            slots = max(1, _threads(client))
            while waiting and len(futures) < slots:
                submit(waiting.pop(0))

        fill()
        done = 0
        for fut in queue:
            i = futures.pop(fut)
            try:
                results[i] = fut.result()
            except distributed.KilledWorker:
                if i in retried:
                    results[i] = errored(parts[i], "the worker running it died twice")
                else:
                    retried.add(i)
                    if retried_out is not None:
                        retried_out.append(parts[i].name)
                    submit(i, "-retry")
                    continue
            except Exception as exc:  # noqa: BLE001 - the cluster itself failed this part
                results[i] = errored(parts[i], f"{exc.__class__.__name__}: {exc}")
            done += 1
            if progress is not None:
                progress(done, len(parts))
            fill()
        return results  # type: ignore[return-value]
    finally:
        if own:
            close(client)


def _threads(client) -> int:
    return sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values())


def _mark(path: str, token: str) -> tuple[str, str]:
    os.makedirs(path, exist_ok=True)
    with open(os.path.join(path, f".fixverify-share-{token}"), "w") as fh:
        fh.write(socket.gethostname())
    return socket.gethostname(), os.path.abspath(path)


def _sees(path: str, token: str) -> bool:
    return os.path.exists(os.path.join(path, f".fixverify-share-{token}"))


def _unmark(path: str, token: str) -> None:
    try:
        os.remove(os.path.join(path, f".fixverify-share-{token}"))
    except OSError:
        pass


def cache_sharing(client) -> dict:
    """Whether the workers share one decomposition cache: one worker writes a marker in its
    cache folder, every worker looks for it in its own."""
    from ..geometry.decompose import cache_dir

    workers = sorted(client.scheduler_info()["workers"])
    if not workers:
        return {"workers": 0, "shared": False, "paths": {}}
    token = uuid.uuid4().hex
    paths = client.run(cache_dir)
    first = workers[0]
    client.run(_mark, paths[first], token, workers=[first])
    seen = {w: client.run(_sees, paths[w], token, workers=[w])[w] for w in workers}
    client.run(_unmark, paths[first], token, workers=[first])
    return {"workers": len(workers), "shared": all(seen.values()), "paths": paths}


def describe_sharing(info: dict) -> str:
    """One line for the gate's output."""
    paths = sorted(set(info["paths"].values()))
    if info["shared"]:
        return (f"decomposition cache: shared by all {info['workers']} workers ({paths[0]}); a "
                "part is decomposed once on the whole cluster")
    return (f"decomposition cache: each of the {info['workers']} workers keeps its own "
            f"({', '.join(paths)}); put FIXVERIFY_CACHE on a shared path to decompose each "
            "part once")

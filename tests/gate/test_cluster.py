"""The gate on a real Dask cluster: a scheduler and two worker processes on this machine."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

distributed = pytest.importorskip("distributed")

from fixverify.gate.check import check_part, read_baseline, run_check  # noqa: E402
from fixverify.gate.cluster import cache_sharing  # noqa: E402

from ..conftest import SCENES  # noqa: E402

BASELINE = os.path.join(SCENES, "baseline.toml")
# one worker runs these and test_check's shipped gate: the session's serial gate run
# (conftest.shipped_gate_serial) is then made once, not once per worker
pytestmark = pytest.mark.xdist_group("gate")


def _same(a, b):
    """Results equal in everything but the time they took."""
    return [(r.part.name, r.quality, r.verdict, r.ok, r.message, r.error) for r in a] == \
        [(r.part.name, r.quality, r.verdict, r.ok, r.message, r.error) for r in b]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """`dask scheduler` and two `dask worker` processes (nannies restart killed workers);
    the scheduler gives up on a task after its first dead worker, so the retry is ours."""
    folder = tmp_path_factory.mktemp("dask")
    sfile = str(folder / "scheduler.json")
    env = dict(os.environ, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0")
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    # each in its own process group, so that a nanny and the worker it spawned go together
    quiet = dict(env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                 start_new_session=True)
    procs = [subprocess.Popen(dask + ["--scheduler-file", sfile, "--port", "0", "--no-dashboard"],
                              **quiet)]
    for _ in range(2):
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", "--scheduler-file", sfile,
             "--nthreads", "1", "--no-dashboard"], **quiet))
    try:
        deadline = time.time() + 60
        while not os.path.exists(sfile) and time.time() < deadline:
            time.sleep(0.2)
        client = distributed.Client(scheduler_file=sfile, timeout="30s")
        client.wait_for_workers(2, timeout=60)
        yield sfile, client
        client.close()
    finally:
        # killed, not asked to close: a worker that has run the gate took 8 s to stop
        # after a SIGTERM, and nothing of theirs outlives the tests
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()


def _strip_times(text: str) -> str:
    return re.sub(r' time="[0-9.]+"', "", text)


@pytest.mark.slow
def test_killed_worker_loses_no_part_and_the_cli_writes_the_serial_run(cluster, shipped_gate_serial,
                                                                       tmp_path):
    """`fixverify check --scheduler` on a scheduler and two workers, one killed mid-task:
    the part on it runs again, and the results (every number) and the JUnit file are the
    serial run's (the session's serial results, written by the function `fixverify check
    -j 1` writes them with). One gate on the cluster for both: each took 15-22 s."""
    import json

    from fixverify.gate.check import write_junit

    serial = shipped_gate_serial
    sfile, client = cluster
    pids = client.run(os.getpid)
    cli = [sys.executable, "-m", "fixverify.cli", "check", BASELINE, "-q", "--json",
           "--scheduler", sfile, "--junit", str(tmp_path / "a.xml")]
    proc = subprocess.Popen(cli, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        victim = None
        deadline = time.time() + 120
        while victim is None and time.time() < deadline:
            for worker, keys in client.processing().items():
                if keys:
                    victim = pids[worker]
                    break
            time.sleep(0.05)
        assert victim is not None, "no task started"
        time.sleep(0.5)  # mid-task: planning a part takes seconds
        os.kill(victim, signal.SIGKILL)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    got = [(d["part"], d["quality"], d["verify"], d["ok"], d["message"], d["error"])
           for d in json.loads(out)]
    assert got == [(r.part.name, r.quality, r.verdict, r.ok, r.message, r.error) for r in serial]
    assert all(r.ok for r in serial)
    assert err.count("its worker died; ran it again on another") == 1, err  # one retry
    assert "decomposition cache: shared by all 2 workers" in err
    write_junit(str(tmp_path / "b.xml"), serial)
    assert _strip_times((tmp_path / "a.xml").read_text()) == _strip_times((tmp_path / "b.xml").read_text())
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it
    info = cache_sharing(client)
    assert info["workers"] == 2 and info["shared"]  # one machine, one FIXVERIFY_CACHE


@pytest.mark.slow
def test_a_raising_part_is_its_error_and_the_gate_goes_on(monkeypatch, tmp_path,
                                                         shipped_gate_serial):
    import fixverify.gate.check as check

    parts = read_baseline(BASELINE)[::2]  # cube, then bracket (which checks fastest)
    real = check._check_one

    def flaky(bp):
        if bp.name == "cube":
            raise RuntimeError("simulated crash\nwith a second line")
        return real(bp)

    monkeypatch.setattr(check, "_check_one", flaky)
    results = run_check(parts, jobs=1)
    assert results[0].error and results[0].message == "error: RuntimeError: simulated crash with a second line"
    assert results[1].ok and not results[1].error
    out = tmp_path / "j.xml"
    check.write_junit(str(out), results)
    text = out.read_text()
    assert 'errors="1"' in text and 'failures="0"' in text and "<error " in text
    assert _same(results[1:], shipped_gate_serial[2:3])  # the next part as in a clean run
    monkeypatch.undo()
    assert check.check_part is check_part and check._check_one is real

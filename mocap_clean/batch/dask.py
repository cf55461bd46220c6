"""The batch on a Dask cluster: ``--dask ADDRESS`` (a scheduler's address, or its scheduler
file). Each take is one task running :func:`.jobs.process_take` on a worker (the worker's
Python must import mocap_clean, and bpy for FBX/.blend takes, as ``python -m mocap_clean``
does); the outputs, report and exit codes are a local run's.

A task that ran on a worker that died is run again by the scheduler on another one. To make
that idempotent, a task claims its output before cleaning it (a hidden
``.<name>.mocap_clean-<batch>.claim`` beside it): a later attempt that finds the claim replaces
the output its first attempt may have written, and removes the temporary files it left. The
claims are removed when the batch ends. Outputs and claims must be on storage the workers and
this command share.

Stopping (Ctrl-C, SIGTERM, SIGHUP), as a local run does: the batch's state is a Dask
``Variable`` on the scheduler ("run", "finish", "stop"; deleted when a batch ends unstopped). Ctrl-C
sets "finish": no take starts any more, the takes being cleaned are finished and counted. A
second Ctrl-C, SIGTERM or SIGHUP sets "stop" (left so on the scheduler: a few bytes) and the
command exits: a worker cannot be interrupted in the middle of a take, so a take still running
there publishes nothing when it gets to it (its temporary file removed). A take claims its
output, and a BVH output is written and published, under a Dask ``Lock`` that the command
holds while it sets "stop" (it removes the claims after): every output is published before
the command counts what was written, or never, and no claim or temporary file of a BVH take
is left. (Blender writes an FBX/.blend take's temporary file before it gets to the lock.)
"""

from __future__ import annotations

import contextlib
import glob
import json
import os
import signal
import socket
import sys
import uuid

from ..take.pipeline import TakeError
from .jobs import Interrupted, blender_loader, process_take, register_blender_loader
from .report import new_entry

#: The batch's states (:func:`_state`).
RUN, FINISH, STOP = "run", "finish", "stop"
#: How long a worker waits for the batch's state, s: the state is set before any take is
#: sent, so a wait this long means the batch is over (its state deleted) or the scheduler is
#: unreachable - the take is not published either way.
STATE_TIMEOUT_S = 10
#: How long a worker waits for the batch's lock, s: longer than the scheduler keeps the lease
#: of a worker that died holding it (distributed.scheduler.locks.lease-timeout, 30 s); after
#: that the state is read without it.
WORKER_LOCK_TIMEOUT_S = 120
#: How long the command waits for the publishing lock when it stops, s.
LOCK_TIMEOUT_S = 60


def _names(batch: str) -> tuple[str, str]:
    """The batch's state Variable and publishing Lock, by name."""
    return f"mocap_clean-{batch}-state", f"mocap_clean-{batch}-publish"


def _state(batch: str) -> str:
    """The batch's state, read on a worker: STOP when it cannot be read."""
    from distributed import Variable

    try:
        return str(Variable(_names(batch)[0]).get(timeout=f"{STATE_TIMEOUT_S}s"))
    except Exception:  # gone (the batch has ended), or no scheduler: publish nothing
        return STOP


@contextlib.contextmanager
def _batch_locked(batch: str):
    """On a worker: the batch's lock held (the command holds it while it says stop), and the
    batch's state (STOP when it cannot be read; read without the lock if that cannot be had:
    a take is never dropped for it)."""
    from distributed import Lock

    lock = Lock(_names(batch)[1])
    try:
        held = lock.acquire(timeout=f"{WORKER_LOCK_TIMEOUT_S}s")
    except Exception:
        held = False
    try:
        yield _state(batch)
    finally:
        if held:
            lock.release()


@contextlib.contextmanager
def _publish_guard(batch: str):
    """On a worker, around an output's writing and publication: raises TakeError if the
    batch was stopped."""
    with _batch_locked(batch) as state:
        if state == STOP:
            raise TakeError("the run was stopped before this take was written")
        yield


def _claim_path(dst: str, batch: str) -> str:
    root, ext = os.path.splitext(os.path.basename(dst))
    return os.path.join(os.path.dirname(dst), f".{root}.mocap_clean-{batch}.claim")


def clean_on_worker(job: dict, batch: str, loader=None) -> tuple[dict | None, str]:
    """One take on a Dask worker: ``(its report entry, where it ran)``, the entry None when
    the batch was stopping and the take was not started; ``loader``: the entry point's loader
    of the Blender side (:func:`.jobs.register_blender_loader`)."""
    if loader is not None:
        register_blender_loader(loader)
    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        from distributed import get_worker

        where = get_worker().address
    except (ImportError, ValueError):
        pass
    dst = job["output"]
    # under the batch's lock: a batch stopping sets STOP under it, then removes the claims,
    # so a claim is made before that (and removed) or never
    with _batch_locked(batch) as state:
        if state != RUN:  # stopping: no take starts
            return None, where
        if dst and not job.get("error"):
            claim = _claim_path(dst, batch)
            if os.path.exists(claim):  # an attempt on a worker that died: its own output
                root, ext = os.path.splitext(os.path.basename(dst))
                folder = glob.escape(os.path.dirname(dst))
                for p in glob.glob(os.path.join(folder, f".{root}.partial*{ext}")):
                    os.remove(p)
                job = {**job, "overwrite": True}
            elif job["overwrite"] or not os.path.lexists(dst):
                os.makedirs(os.path.dirname(dst) or ".", exist_ok=True)
                with open(claim, "x", encoding="utf-8") as f:
                    f.write(f"{socket.gethostname()} {os.getpid()}\n")
    return process_take(job, guard=lambda: _publish_guard(batch)), where


def _client(address: str):
    from distributed import Client

    def refuse(why: str):
        print(f"--dask {address}: {why}", file=sys.stderr)
        print("nothing was cleaned or written", file=sys.stderr)
        raise SystemExit(2) from None

    if os.path.isfile(address):
        try:
            with open(address, encoding="utf-8") as f:
                info = json.load(f)
            if not isinstance(info, dict) or "address" not in info:
                raise ValueError("no scheduler address in it")
        except (OSError, ValueError) as exc:
            refuse(
                f"not a Dask scheduler file ({exc}): give the file the scheduler wrote "
                "(dask scheduler --scheduler-file FILE) or its address (tcp://host:8786)"
            )
    elif "://" not in address and ":" not in address:
        refuse("no such scheduler file, and no scheduler address (tcp://host:8786)")
    try:
        if os.path.isfile(address):
            return Client(scheduler_file=address, timeout="20s")
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        refuse(f"cannot reach the Dask scheduler: {exc}")


def run_dask(jobs: list[dict], address: str, quiet: bool, out: list[dict]) -> list[dict]:
    """Clean every job on the cluster at ``address``; ``out`` receives each entry as it
    finishes, then all of them in the jobs' order (as :func:`.jobs.run_jobs`). Ctrl-C: no
    new take starts, the takes being cleaned are finished; a second Ctrl-C, SIGTERM or SIGHUP:
    nothing more is published (see the module's notes); then :class:`.jobs.Interrupted`."""
    from distributed import Lock, Variable, as_completed

    batch = uuid.uuid4().hex[:12]
    results: list[dict | None] = [None] * len(jobs)
    client = _client(address)
    futures: dict = {}
    state = Variable(_names(batch)[0], client=client)
    finished = [0]
    stopped: list[bool] = []
    stopping: list[bool] = []  # Ctrl-C: takes not started come back as None

    def record(fut) -> None:
        job = jobs[futures[fut]]
        try:
            entry, where = fut.result()
        except Exception as exc:  # KilledWorker: this take's workers died every time
            entry, where = new_entry(job["input"], job["output"]), "no worker"
            entry["error"] = f"the cluster could not clean it ({type(exc).__name__}: {exc})"
        if entry is None and stopping:  # not started: the batch was stopping
            return
        if entry is None:  # its worker could not read the batch's state
            entry, where = new_entry(job["input"], job["output"]), where
            entry["error"] = (
                "the cluster did not start it (its worker could not reach the scheduler)"
            )
        finished[0] += 1
        results[futures[fut]] = entry
        out.append(entry)
        if not quiet:
            state_ = "ok    " if entry["status"] == "ok" else "FAILED"
            print(
                f"[{finished[0]}/{len(jobs)}] {state_} {entry['input']} (on {where})",
                file=sys.stderr,
                flush=True,
            )

    try:
        state.set(RUN)  # before any take is sent: a worker that cannot read it publishes nothing
        futures = {
            client.submit(
                clean_on_worker,
                job,
                batch,
                blender_loader(),
                key=f"mocap_clean-{batch}-{i}",
                pure=False,
            ): i
            for i, job in enumerate(jobs)
        }
        if not quiet:
            n = len(client.scheduler_info(n_workers=-1)["workers"])
            print(
                f"{len(jobs)} takes sent to the Dask cluster at {address} ({n} workers)",
                file=sys.stderr,
            )
        for fut in as_completed(futures):
            record(fut)
    except KeyboardInterrupt as exc:
        stop = exc if isinstance(exc, Interrupted) else Interrupted(signal.SIGINT)
        left = [f for f in futures if results[futures[f]] is None]
        if stop.signum == signal.SIGINT and left:
            try:
                stopping.append(True)
                state.set(FINISH)  # no take starts; the ones being cleaned go on
                print(
                    "\nstopping: finishing the takes being cleaned on the cluster (Ctrl-C "
                    "again to stop them now)",
                    file=sys.stderr,
                    flush=True,
                )
                for fut in as_completed(left):
                    record(fut)
            except KeyboardInterrupt as again:  # stop now (a second Ctrl-C, SIGTERM, SIGHUP)
                if isinstance(again, Interrupted):
                    stop = again
        stopped.append(True)
        stopping.append(True)
        with _signals_ignored():  # stopping: a further signal changes nothing
            _stop_now(client, state, Lock(_names(batch)[1]), list(futures))
        raise stop from None
    finally:
        with _signals_ignored():
            if not stopped:  # else left at STOP: a take still running sees it at once
                with contextlib.suppress(Exception):
                    state.delete()
            client.close(timeout=30)
            for job in jobs:
                if job["output"]:
                    claim = _claim_path(job["output"], batch)
                    if os.path.exists(claim):
                        os.remove(claim)
    out[:] = [r for r in results if r is not None]
    return out


def _stop_now(client, state, lock, futures: list) -> None:
    """Nothing more is published: the state set to STOP while the publishing lock is held (a
    worker publishing now finishes first), the takes not started cancelled."""
    try:
        held = lock.acquire(timeout=f"{LOCK_TIMEOUT_S}s")
    except Exception:
        held = False
    try:
        state.set(STOP)
    except Exception:  # no scheduler: nothing can be published without its lock either
        pass
    finally:
        if held:
            lock.release()
    with contextlib.suppress(Exception):
        client.cancel(futures)


@contextlib.contextmanager
def _signals_ignored():
    """Ctrl-C, SIGTERM and SIGHUP ignored (main thread only), the handlers restored after."""
    old = {}
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            try:
                old[name] = signal.signal(getattr(signal, name), signal.SIG_IGN)
            except ValueError:  # not the main thread
                pass
    try:
        yield
    finally:
        for name, handler in old.items():
            signal.signal(getattr(signal, name), handler)

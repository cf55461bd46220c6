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
"""

from __future__ import annotations

import glob
import json
import os
import socket
import sys
import uuid

from .jobs import blender_loader, process_take, register_blender_loader
from .report import new_entry


def _claim_path(dst: str, batch: str) -> str:
    root, ext = os.path.splitext(os.path.basename(dst))
    return os.path.join(os.path.dirname(dst), f".{root}.mocap_clean-{batch}.claim")


def clean_on_worker(job: dict, batch: str, loader=None) -> tuple[dict, str]:
    """One take on a Dask worker: ``(its report entry, where it ran)``; ``loader``: the
    entry point's loader of the Blender side (:func:`.jobs.register_blender_loader`)."""
    if loader is not None:
        register_blender_loader(loader)
    dst = job["output"]
    if dst and not job.get("error"):
        claim = _claim_path(dst, batch)
        if os.path.exists(claim):  # an attempt on a worker that died: this take's own output
            root, ext = os.path.splitext(os.path.basename(dst))
            pattern = os.path.join(glob.escape(os.path.dirname(dst)), f".{root}.partial*{ext}")
            for p in glob.glob(pattern):
                os.remove(p)
            job = {**job, "overwrite": True}
        elif job["overwrite"] or not os.path.lexists(dst):
            os.makedirs(os.path.dirname(dst) or ".", exist_ok=True)
            with open(claim, "x", encoding="utf-8") as f:
                f.write(f"{socket.gethostname()} {os.getpid()}\n")
    where = f"{socket.gethostname()}:{os.getpid()}"
    try:
        from distributed import get_worker

        where = get_worker().address
    except (ImportError, ValueError):
        pass
    return process_take(job), where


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
    finishes, then all of them in the jobs' order (as :func:`.jobs.run_jobs`)."""
    from distributed import as_completed

    batch = uuid.uuid4().hex[:12]
    results: list[dict | None] = [None] * len(jobs)
    client = _client(address)
    futures: dict = {}
    try:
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
        for done, fut in enumerate(as_completed(futures), 1):
            job = jobs[futures[fut]]
            try:
                entry, where = fut.result()
            except Exception as exc:  # KilledWorker: this take's workers died every time
                entry, where = new_entry(job["input"], job["output"]), "no worker"
                entry["error"] = f"the cluster could not clean it ({type(exc).__name__}: {exc})"
            results[futures[fut]] = entry
            out.append(entry)
            if not quiet:
                state = "ok    " if entry["status"] == "ok" else "FAILED"
                print(
                    f"[{done}/{len(jobs)}] {state} {entry['input']} (on {where})",
                    file=sys.stderr,
                    flush=True,
                )
    except KeyboardInterrupt:
        client.cancel(list(futures))
        raise
    finally:
        client.close()
        for job in jobs:
            if job["output"]:
                claim = _claim_path(job["output"], batch)
                if os.path.exists(claim):
                    os.remove(claim)
    out[:] = [r for r in results if r is not None]
    return out

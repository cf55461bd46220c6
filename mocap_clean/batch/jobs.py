"""One take from start to finish (read, clean, write a temporary file, publish it), and many
takes in worker processes or one after another; nothing is left half written."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
import traceback
import warnings
from concurrent.futures.process import BrokenProcessPool

from ..core import Params
from ..core.keys import KeyTolerance
from ..core.rotations import RotationSettings
from ..take.pipeline import TakeError
from ..take.ranges import BLEND_DEFAULT_S, frame_span
from .bvh_takes import clean_bvh_take
from .discover import check_take_file
from .files import (
    CURRENT_TMP,
    make_folder,
    os_error_text,
    partial_name,
    publish,
    remove_current_tmp,
)
from .plot import plot_take
from .report import fill_entry, fill_rotations, new_entry

#: The cleaner of takes that need Blender (FBX, .blend; BVH written as FBX or .blend),
#: registered by ``mocap_clean.blender.batch``: (src, tmp, fmt, params, unit, bones, keys,
#: rotation, lock_feet) ->
#: a dict: "bones", "reports" (locations), "rotations" ([(bone, mode, report)], worst
#: first), "keys" (the key reduction's numbers or None), "feet" (the lock's summary or None),
#: "tracks" (for plots), "unit", "timing".
_BLENDER_CLEANER: list = []
#: How to load the Blender side when a take needs it, registered by the entry point
#: (``python -m mocap_clean`` with the bpy module): a picklable function that imports it, so
#: that it registers its cleaner; worker processes get it too. This package never names it.
_BLENDER_LOADER: list = []


def register_blender_cleaner(fn) -> None:
    """Called by the Blender side when it is loaded (this package never imports it)."""
    _BLENDER_CLEANER[:] = [fn]


def register_blender_loader(load) -> None:
    """Called by the entry points: ``load()`` loads the Blender side (raising ImportError
    without ``bpy``), which registers its cleaner; called when a take first needs it."""
    _BLENDER_LOADER[:] = [load]


def blender_loader():
    """The registered loader of the Blender side, or None."""
    return _BLENDER_LOADER[0] if _BLENDER_LOADER else None


def _blender_cleaner():
    if not _BLENDER_CLEANER and _BLENDER_LOADER:
        try:
            _BLENDER_LOADER[0]()
        except ImportError as exc:
            raise TakeError(
                "FBX and .blend takes need Blender: run inside Blender or install the bpy "
                f"module ({exc})"
            ) from exc
    if not _BLENDER_CLEANER:
        raise TakeError("FBX and .blend takes need Blender: run inside Blender")
    return _BLENDER_CLEANER[0]


def _clean_blender(
    src, tmp, fmt, params, unit, bones, keys, rotation, entry, lock_feet=False, part=None
):
    extra = {"frames": part[0], "blend_s": part[1]} if part and part[0] is not None else {}
    out = _blender_cleaner()(src, tmp, fmt, params, unit, bones, keys, rotation, lock_feet, **extra)
    if extra:
        entry["part"] = {"frames": f"frames {frame_span(*part[0])}", "blend_s": part[1]}
    entry["warnings"] += out.get("warnings", [])  # the file's own (a BVH read first)
    entry["unit"] = out["unit"]
    entry["timing"] = out["timing"]
    entry["first_frame"] = out.get("first_frame")
    if out["bones"]:
        fill_entry(entry, out["bones"], out["reports"])
    if out["rotations"]:
        fill_rotations(entry, out["rotations"], out["frames"], out["fps"])
    entry["keys"] = out["keys"]
    entry["feet"] = out.get("feet")
    return out["tracks"]


def process_take(job: dict, guard=None) -> dict:
    """Clean one take (runs in a worker process with ``--jobs`` > 1). ``guard()``, if given,
    is a context manager the output is written (BVH) and published inside; it raises
    :class:`TakeError` when it must not be (a Dask run that stopped meanwhile: batch.dask)."""
    t0 = time.perf_counter()
    src, dst = job["input"], job["output"]
    entry = new_entry(src, dst)
    tmp = None
    try:
        if job.get("error"):
            raise TakeError(job["error"])
        if os.path.lexists(dst) and not job["overwrite"]:
            raise TakeError(f"output {dst} exists (use --overwrite to replace it)")
        if os.path.realpath(dst) == os.path.realpath(src) or (
            os.path.exists(dst) and os.path.samefile(dst, src)
        ):
            raise TakeError(f"the output {dst} is the input {src} (the same file): not written")
        make_folder(os.path.dirname(dst))
        tmp = partial_name(dst)
        CURRENT_TMP["output"] = tmp
        params = Params(**job["params"])
        rotation = RotationSettings(**job.get("rotation", {}))
        in_ext = os.path.splitext(src)[1].lower()
        check_take_file(src)
        if in_ext == ".bvh" and job["format"] == "bvh":
            finish = _published(guard, tmp, dst, job["overwrite"]) if guard else None
            tracks = clean_bvh_take(
                src,
                tmp,
                params,
                job["unit"],
                job["bones"],
                entry,
                rotation,
                job.get("lock_feet"),
                frames=job.get("frames"),
                blend_s=job.get("blend_s", BLEND_DEFAULT_S),
                finish=finish,
            )
            if finish is not None:  # written and published inside the guard
                tmp = None
        else:
            keys = KeyTolerance(**job["keys"]) if job.get("keys") else None
            with signals_deferred():  # Blender loading or working: a signal waits for the take
                tracks = _clean_blender(
                    src,
                    tmp,
                    job["format"],
                    params,
                    job["unit"],
                    job["bones"],
                    keys,
                    rotation,
                    entry,
                    job.get("lock_feet", False),
                    (job.get("frames"), job.get("blend_s", BLEND_DEFAULT_S)),
                )
                with guard() if guard else contextlib.nullcontext():
                    publish(tmp, dst, job["overwrite"])
                tmp = None
        if tmp is not None:
            with guard() if guard else contextlib.nullcontext():
                publish(tmp, dst, job["overwrite"])  # complete outputs only
            tmp = None
        entry["status"] = "ok"
        if job.get("plot"):
            try:
                entry["warnings"] += plot_take(
                    tracks, job["plot"], job["plot_name"], job["overwrite"]
                )
            except Exception as exc:  # any failed plot fails the take (its output stays)
                raise _PlotFailed(exc) from exc
    except KeyboardInterrupt as stop:
        # a signal held while Blender worked (signals_deferred) acted on once the take was
        # published: it is written, and the report says so (the run stops after it)
        if tmp is None and os.path.lexists(dst) and isinstance(stop, Interrupted):
            entry["status"] = "ok"
            if job.get("plot"):
                entry["warnings"].append("--plot: the run was interrupted before the plot")
            entry["seconds"] = round(time.perf_counter() - t0, 4)
            stop.entry = entry
        raise
    except _PlotFailed as exc:
        entry["status"] = "failed"
        entry["error"] = f"the output {dst} was written, but its plot failed: {_plot_why(exc)}"
    except OSError as exc:
        entry["status"] = "failed"
        entry["error"] = os_error_text(exc, tmp, dst)
    except (TakeError, ValueError) as exc:
        entry["status"] = "failed"
        entry["error"] = _without_take_name(str(exc), src)
    except Exception as exc:  # a bug must not stop the batch: report it with its trace
        entry["status"] = "failed"
        entry["error"] = f"{type(exc).__name__}: {exc}"
        entry["warnings"].append(traceback.format_exc(limit=3))
    finally:
        CURRENT_TMP.pop("output", None)
        if tmp:
            try:
                if os.path.lexists(tmp):
                    os.remove(tmp)
            except OSError as exc:  # the take's failure, never the run's
                entry["status"] = "failed"
                entry["error"] = entry["error"] or os_error_text(exc, tmp, dst)
    entry["seconds"] = round(time.perf_counter() - t0, 4)
    return entry


@contextlib.contextmanager
def _published(guard, tmp: str, dst: str, overwrite: bool):
    """Inside ``guard()``: the temporary file written (the body), then published."""
    with guard():
        yield
        publish(tmp, dst, overwrite)


def _plot_why(exc: _PlotFailed) -> str:
    """Why a plot failed, in one line: an OS error with its path, a message of ours as it is,
    anything else (matplotlib's own errors) as its first line with its kind."""
    cause = exc.__cause__
    if isinstance(cause, OSError):
        return os_error_text(cause)
    if isinstance(cause, TakeError):
        return str(cause)
    first = (str(cause).strip().splitlines() or [""])[0]
    return f"matplotlib could not draw it ({type(cause).__name__}: {first})"


def _without_take_name(message: str, src: str) -> str:
    """``message`` without a leading name of the take (the file's, or the armature Blender
    named after it: "a: no bone named Nope" for a.bvh): the take is named where the error is
    shown, so not again inside it."""
    name = os.path.basename(src)
    for prefix in (name, os.path.splitext(name)[0]):
        message = message.removeprefix(prefix + ": ")
    return message


class _PlotFailed(Exception):
    """A take's plot could not be written (its output was)."""


#: Peak memory of cleaning one BVH take, in multiples of its file's size, above the
#: interpreter's (:data:`WORKER_BASE_BYTES`): what --jobs's default budgets per worker.
#: Issue 18's budget; measured by bench/memory.py (bench/results/memory.md, 100,000 frames x
#: 96 channels): 2.1x for the hip, 2.6x with --bones all (a long take is cleaned in
#: windows, core.chunks; the file's bytes are not kept, take.bvh). Before: 4.2x and 7.4x.
MEMORY_PER_FILE_BYTE = 3
#: With --lock-feet: the lock works window by window (core.feet_chunks; the whole take's
#: matrices at once were 27.5x the file with --bones all): measured 2.7x, bench/memory.py.
MEMORY_PER_FILE_BYTE_LOCK = 3
#: A worker's interpreter, numpy and this package, bytes.
WORKER_BASE_BYTES = 100 * 2**20


def available_memory() -> int | None:
    """Bytes of memory free for new processes (Linux: MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def default_jobs(jobs: list[dict], cpus: int | None = None, memory: int | None = None) -> int:
    """Worker processes when --jobs is not given: one per CPU, no more than there are takes,
    and no more than the free memory holds (``memory`` bytes, None: :func:`available_memory`)
    at the largest take's peak, :data:`MEMORY_PER_FILE_BYTE` times its file's size
    (:data:`MEMORY_PER_FILE_BYTE_LOCK` with --lock-feet) plus :data:`WORKER_BASE_BYTES`
    (two 1-GB takes at once needed 17 GB before issue 18's budget)."""
    cpus = cpus if cpus is not None else (os.cpu_count() or 1)
    memory = memory if memory is not None else available_memory()
    peaks = []
    for job in jobs:
        try:
            size = os.path.getsize(job["input"])
        except OSError:
            continue
        per = MEMORY_PER_FILE_BYTE_LOCK if job.get("lock_feet") else MEMORY_PER_FILE_BYTE
        peaks.append(per * size + WORKER_BASE_BYTES)
    n = min(cpus, max(1, len(jobs)))
    if memory is not None and peaks:
        n = min(n, memory // max(peaks))
    return max(1, int(n))


#: The Blender binary this run is inside (``blender --command mocap_clean``), registered by
#: that entry point; empty for ``python -m mocap_clean`` (with or without the bpy module).
_HOST_BLENDER: list[str] = []


def register_host_blender(binary_path: str) -> None:
    """Called by the Blender command's entry point with ``bpy.app.binary_path``: the run is
    inside that Blender (its takes one after another; a job bundle names it)."""
    _HOST_BLENDER[:] = [binary_path] if binary_path else []


def host_blender() -> str:
    """The Blender binary this run is inside, or "" (see :func:`register_host_blender`)."""
    return _HOST_BLENDER[0] if _HOST_BLENDER else ""


def in_blender_binary() -> bool:
    return bool(host_blender())


def run_jobs(jobs: list[dict], n_jobs: int, quiet: bool, out: list[dict]) -> list[dict]:
    """Clean every job; ``out`` receives each entry as it finishes (what was done so far
    stays known when the run is interrupted). Returns the entries in the jobs' order."""
    results: list[dict | None] = [None] * len(jobs)
    bar = _Progress(len(jobs), enabled=not quiet and sys.stderr.isatty())

    # No pool inside Blender or from the installed extension: a fresh worker process cannot
    # import the extension's package (bl_ext.*), so takes run one after another there.
    sequential = (
        n_jobs == 1 or len(jobs) == 1 or in_blender_binary() or __name__.startswith("bl_ext.")
    )
    local = list(range(len(jobs))) if sequential else []
    pooled = [i for i in range(len(jobs)) if i not in set(local)]
    for i in local:
        try:
            results[i] = process_take(jobs[i])
        except KeyboardInterrupt as stop:  # a take finished as the run stopped: reported
            if getattr(stop, "entry", None) is not None:
                out.append(stop.entry)
            raise
        out.append(results[i])
        bar.step()
    if pooled:
        _run_pool(jobs, pooled, n_jobs, results, out, bar)
    bar.done()
    out[:] = [r for r in results if r is not None]
    return out


class Interrupted(KeyboardInterrupt):
    """The run was stopped by a signal (Ctrl-C: SIGINT; SIGTERM; SIGHUP: a closed terminal);
    the exit code is 128 + its number."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signum)
        self.signum = int(signum)
        self.entry: dict | None = None  # the report's entry of a take finished as it stopped


@contextlib.contextmanager
def signals_deferred():
    """Ctrl-C, SIGTERM and SIGHUP held while Blender loads or cleans a take in this process,
    then acted on: Blender's importers, exporters and add-on loader catch KeyboardInterrupt (a
    signal was lost and the run ended 0, a good take was called damaged, or Blender crashed),
    so the take is finished and published first, and the run stops right after it as the
    signal asked. (Outside the main thread signals cannot be set: nothing is held.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    names = [  # one the run ignores (nohup: SIGHUP) stays ignored
        n for n in ("SIGINT", "SIGTERM", "SIGHUP")
        if hasattr(signal, n) and signal.getsignal(getattr(signal, n)) != signal.SIG_IGN
    ]  # fmt: skip
    old = {n: signal.signal(getattr(signal, n), lambda s, _f: pending.append(s)) for n in names}
    try:
        yield
    finally:
        for n, handler in old.items():
            signal.signal(getattr(signal, n), handler)
        if pending:
            raise Interrupted(pending[0])


def raise_interrupted(signum, _frame) -> None:
    """The signal handler of the parent process for SIGTERM and SIGHUP: stop like Ctrl-C."""
    raise Interrupted(signum)


def _run_pool(jobs, pooled, n_jobs, results, out, bar) -> None:
    """The pooled jobs in worker processes, as many at a time as there are workers (none
    waits in a queue: stopping cancels nothing). Ctrl-C: no new take starts, the takes being
    cleaned are finished (and counted); a second Ctrl-C, SIGTERM or SIGHUP: the workers are
    stopped now (each removes the file it was writing)."""
    workers = min(n_jobs, len(pooled))
    ctx = multiprocessing.get_context("spawn")
    todo = list(pooled)
    running: dict = {}
    # which worker cleans which take (its pid, 0 when none): a worker that dies fails its own
    # take; the others the broken pool stopped with it are cleaned again
    # (its last slot: the first worker that a signal stopped - one sent to a worker alone
    # fails its own take; the pool then stops the others with the same signal)
    cleaner = ctx.Array("q", len(jobs) + 1, lock=False)
    procs: dict = {}
    # the signals the run ignores (nohup: SIGHUP) the workers ignore too
    ignored = tuple(
        n for n in ("SIGTERM", "SIGHUP")
        if hasattr(signal, n) and signal.getsignal(getattr(signal, n)) == signal.SIG_IGN
    )  # fmt: skip

    def start_pool():
        with _parent_signals_held():  # workers and their helper start with them set aside
            _start_resource_tracker()
            pool = cf.ProcessPoolExecutor(
                max_workers=workers,
                mp_context=ctx,
                initializer=_worker_init,
                initargs=(blender_loader(), cleaner, ignored),
            )
            while todo and len(running) < workers:
                i = todo.pop(0)
                running[pool.submit(_pooled_take, i, jobs[i])] = i
        procs.update(getattr(pool, "_processes", None) or {})
        pids.update(procs)
        return pool

    pids: set[int] = set()

    stopping: list[bool] = []

    def collect(fut, dead: set[int] | None = None) -> None:
        i = running.pop(fut)
        held = fut.exception() if fut.done() else None
        if isinstance(held, KeyboardInterrupt):
            # a signal Blender's work held in the worker (signals_deferred): its take is
            # written (its entry came with it) or not; the run stops with the parent's own
            # signal when it is stopping already (the worker's may be the SIGTERM the
            # parent stopped it with), else with the worker's
            entry = getattr(held, "entry", None)
            if entry is None:
                entry = new_entry(jobs[i]["input"], jobs[i]["output"])
                entry["error"] = "the run was stopped before this take was written"
            results[i] = entry
            out.append(entry)
            bar.step()
            if not stopping:
                raise Interrupted(getattr(held, "signum", signal.SIGTERM))
            return
        if fut.done() and fut.exception() is None:
            results[i] = fut.result()
        elif not fut.done() or isinstance(fut.exception(), BrokenProcessPool):
            # a worker died on its own (the out-of-memory killer, a signal to it alone):
            # the take it was cleaning is lost, the rest go on
            for pid in pids:  # what a worker killed outright left (it cannot remove it)
                tmp = partial_name(jobs[i]["output"], pid)
                if os.path.lexists(tmp):
                    os.remove(tmp)
            if dead and cleaner[i] not in dead:
                todo.insert(0, i)  # stopped with the pool, not by its own worker: again
                cleaner[i] = 0
                return
            if stopping:
                # stopped with the run (the signal reached the workers too, or the parent
                # stopped them): not cleaned, as the report's interrupted field says - not a
                # take that failed because its worker died
                return
            results[i] = new_entry(jobs[i]["input"], jobs[i]["output"])
            results[i]["error"] = (
                "a worker process died while this take was being cleaned (killed by a "
                "signal, or out of memory?): it was not written"
            )
        else:
            raise fut.exception()
        out.append(results[i])
        bar.step()

    ex = start_pool()
    try:
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            broken = any(isinstance(f.exception(), BrokenProcessPool) for f in done)
            if broken:
                cf.wait(running, timeout=10)  # the others fail with it
                ex.shutdown(wait=True)
                # killed outright or crashed; else the one a signal stopped first
                dead = _died_on_their_own(procs) or ({cleaner[len(jobs)]} - {0})
                cleaner[len(jobs)] = 0
                for fut in list(running):  # those done among them too
                    collect(fut, dead)
                procs.clear()
                ex = start_pool()
                continue
            for fut in done:
                collect(fut)
            while todo and len(running) < workers:
                i = todo.pop(0)
                running[ex.submit(_pooled_take, i, jobs[i])] = i
    except KeyboardInterrupt as exc:
        stop = exc if isinstance(exc, Interrupted) else Interrupted(signal.SIGINT)
        stopping.append(True)
        try:
            if stop.signum == signal.SIGINT and running:
                print(
                    f"\nstopping: finishing the {len(running)} takes being cleaned (Ctrl-C "
                    "again to stop them now)",
                    file=sys.stderr,
                    flush=True,
                )
                cf.wait(running)  # the takes being cleaned are finished...
        except KeyboardInterrupt:
            pass  # ...or stopped by a second Ctrl-C
        # stopping: nothing left to stop. SIGTERM and SIGHUP too (a closed terminal sends
        # its SIGHUP again): one arriving while the workers are stopped cut that short, and a
        # worker whose Blender work holds signals published its take after the run had said
        # it was not written
        names = [n for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)]
        old = {n: signal.signal(getattr(signal, n), signal.SIG_IGN) for n in names}
        try:
            _stop_workers(ex)  # idle ones after a Ctrl-C; each removes its unfinished take
            cf.wait(running, timeout=10)  # a stopped worker's take: a broken-pool error
            for fut in [f for f in running if f.done()]:
                collect(fut)
            ex.shutdown(wait=True)  # nothing left for the interpreter to wait for at exit
        finally:
            for n, handler in old.items():
                signal.signal(getattr(signal, n), handler)
        raise stop from None
    ex.shutdown(wait=True)


def _died_on_their_own(procs: dict) -> set[int]:
    """The pids of the workers that ended otherwise than the broken pool ends the others
    (SIGTERM, to which a worker exits with 128 + 15): killed outright, crashed."""
    stopped = {128 + signal.SIGTERM, -signal.SIGTERM}
    return {pid for pid, p in procs.items() if p.exitcode is not None and p.exitcode not in stopped}


#: In a worker: the shared table of which worker cleans which take (see :func:`_run_pool`).
_CLEANER: list = []


def _pooled_take(index: int, job: dict) -> dict:
    """:func:`process_take` in a worker, known to the parent as the one cleaning it."""
    if _CLEANER:
        _CLEANER[0][index] = os.getpid()
    return process_take(job)


class _parent_signals_held:
    """While child processes start, Ctrl-C and SIGHUP are ignored, which they inherit (a
    worker interrupted while importing printed a traceback; the resource tracker, which
    ignores SIGINT and SIGTERM itself, died of a closed terminal's SIGHUP); both are also
    blocked, so that one sent meanwhile stays pending and reaches the parent afterwards."""

    def __enter__(self):
        self.masked = hasattr(signal, "pthread_sigmask")
        self.blocked = {signal.SIGINT, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])}
        if self.masked:
            signal.pthread_sigmask(signal.SIG_BLOCK, self.blocked)
        self.old = {}
        for name in ("SIGINT", "SIGHUP"):
            if hasattr(signal, name):
                try:
                    self.old[name] = signal.signal(getattr(signal, name), signal.SIG_IGN)
                except ValueError:  # not the main thread
                    pass
        return self

    def __exit__(self, *exc):
        for name, old in self.old.items():
            signal.signal(getattr(signal, name), old)
        if self.masked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, self.blocked)
        return False


def _start_resource_tracker() -> None:
    """multiprocessing's resource tracker, started now (inside :class:`_parent_signals_held`)
    rather than by the first worker, and restarted with what it knew should it die."""
    try:
        from multiprocessing import resource_tracker

        _keep_tracker_told(resource_tracker)
        resource_tracker.ensure_running()
    except (ImportError, OSError):
        pass


def _keep_tracker_told(rt) -> None:
    """A resource tracker killed during the run (it is a process of its own, a SIGKILL or the
    out-of-memory killer reaches it) is restarted by multiprocessing knowing nothing: each
    semaphore of the pool unregistered at exit then printed "Traceback ... KeyError:
    '/mp-...'" (torture 19 I2), after "process died unexpectedly, relaunching. Some resources
    might leak". Here the names registered and not yet unregistered are kept, and a restarted
    tracker is told them first: it unlinks them should the run die after, nothing leaks and
    nothing is printed. Without the tracker's usual attributes (another Python) it is left."""
    tracker = getattr(rt, "_resource_tracker", None)
    needed = ("_send", "ensure_running", "_pid", "_fd")
    if tracker is None or getattr(tracker, "_told", None) is not None:
        return
    if not all(hasattr(tracker, a) for a in needed):
        return
    live: dict[tuple[str, str], None] = {}  # (name, rtype), in the order registered
    lock = threading.RLock()  # ours: the tracker's own refuses a reentrant call
    send, ensure = tracker._send, tracker.ensure_running

    def ensure_running() -> None:
        with lock:
            pid = tracker._pid
            ensure()
            if pid is not None and tracker._pid not in (None, pid) and tracker._fd is not None:
                for name, rtype in list(live):  # a new tracker: what the dead one knew
                    os.write(tracker._fd, f"REGISTER:{name}:{rtype}\n".encode("ascii"))

    def told(cmd: str, name: str, rtype: str) -> None:
        with lock:
            send(cmd, name, rtype)
            if cmd == "REGISTER":
                live[(name, rtype)] = None
            elif cmd == "UNREGISTER":
                live.pop((name, rtype), None)

    tracker._told = live
    tracker.ensure_running = ensure_running  # the instance's: _send and getfd call it
    tracker._send = told
    # what it would leak it is told again, so this warning is not true here
    warnings.filterwarnings(
        "ignore", message="resource_tracker: process died unexpectedly", category=UserWarning
    )


def _stop_workers(ex) -> None:
    """SIGTERM to every worker (each removes its temporary file and exits), then SIGKILL to
    any still alive after 5 s."""
    procs = list(getattr(ex, "_processes", {}).values())
    for p in procs:
        if p.is_alive():
            p.terminate()
    deadline = time.monotonic() + 5.0
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def _worker_exit(signum, _frame) -> None:
    if _CLEANER and _CLEANER[0][len(_CLEANER[0]) - 1] == 0:
        # the first stopped: a signal to this worker alone (the pool stops the others after)
        _CLEANER[0][len(_CLEANER[0]) - 1] = os.getpid()
    remove_current_tmp()
    os._exit(128 + signum)


def _worker_init(loader=None, cleaner=None, ignored=()) -> None:
    """In a worker: the parent's loader of the Blender side (:func:`register_blender_loader`);
    Ctrl-C is left to the parent; SIGTERM and SIGHUP remove the take being written and exit;
    and the worker exits as soon as the parent process is gone (even killed with SIGKILL),
    removing it too, so no worker goes on writing outputs on its own."""
    if loader is not None:
        register_blender_loader(loader)
    if cleaner is not None:
        _CLEANER[:] = [cleaner]
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            handler = signal.SIG_IGN if name in ignored else _worker_exit
            signal.signal(getattr(signal, name), handler)
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        remove_current_tmp()
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class _Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.count, self.enabled = total, 0, enabled

    def step(self) -> None:
        self.count += 1
        if self.enabled:
            filled = int(30 * self.count / max(self.total, 1))
            sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {self.count}/{self.total}")
            sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")

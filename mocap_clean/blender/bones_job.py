"""Clean Bones run in the window (issue 17 §1): bone by bone from a timer, with the progress in
the status bar and the cursor, Esc to cancel, and nothing written until every bone is done.

The job only reads the take: it cleans each bone's rotation into
:data:`.bones.ROTATION_CACHE`. When every bone is done the operator runs its own ``execute``,
the path scripts and background runs take, which finds every bone in the cache and writes them
all at once (and cleans the locations and locks the feet as always): the same result as a
synchronous run, bit for bit. Cancelling leaves the take exactly as it was (only the cache has
grown). A job that read the wrong curves (a take changed under it) costs time, never a wrong
result: ``execute`` reads the take again and cleans whatever the cache does not hold.
"""

from __future__ import annotations

import time

from ..core.rotations import RotationSettings
from ..take.body import clean_rotation_track, track_key
from . import bones, cleaning, compat

#: Longest stretch of cleaning between two looks at the events, s: one bone of a 4,500-frame
#: take takes about 0.1-0.2 s here, so Esc answers within about that.
STEP_BUDGET_S = 0.05


#: Events passed on to Blender while the job runs: they only move the mouse or the views.
VIEW_EVENTS = frozenset(
    {
        "MOUSEMOVE",
        "INBETWEEN_MOUSEMOVE",
        "WHEELUPMOUSE",
        "WHEELDOWNMOUSE",
        "MIDDLEMOUSE",
        "TRACKPADPAN",
        "TRACKPADZOOM",
    }
)


class WholeBodyJob:
    """The rotations of ``names`` of ``obj`` to clean, read from the curves Clean Bones reads
    (the raw copy once there is one), cleaned by :meth:`step` into the cache.

    Raises
    ------
    CleanError
        Nothing to clean, or the take cannot be read (the caller runs ``execute`` instead,
        which reports it).
    """

    def __init__(
        self,
        obj,
        scene,
        names: list[str],
        fps: float,
        rotation: RotationSettings | None,
        smoothing: float = 1.0,
    ) -> None:
        cleaning._check_object(obj)
        st = obj.mocap_clean
        action = st.raw_action if st.raw_action is not None else cleaning.working_action(obj)
        source = compat.fcurve_container(obj, action)
        if source is None:
            raise cleaning.CleanError(f"{obj.name}: its action has no F-curves for this object")
        self.fps = cleaning.take_fps(scene, fps)
        self.rotation = rotation
        self.smoothing = smoothing  # the strength (Params.smoothing), part of the cache key
        jobs, _ = bones.rotation_jobs(obj, source, names)
        self.todo = [(name, values, mode) for name, mode, _, values in jobs]
        bones.ROTATION_CACHE.begin([(values, mode) for _, values, mode in self.todo], self.fps)
        self.total = len(self.todo)
        self.done = 0
        self.cancelled = False

    @property
    def finished(self) -> bool:
        return self.done >= self.total

    def status(self) -> str:
        """The status bar's line while the job runs."""
        if self.finished:
            return (
                f"Clean Bones: {self.total} bones cleaned, writing the keys (and the locations, "
                "Lock Feet)"
            )
        return (
            f"Clean Bones: {self.done}/{self.total} bones ({self.todo[self.done][0]}) - Esc to "
            "cancel, nothing is changed until the last bone"
        )

    def step(self, budget_s: float = STEP_BUDGET_S) -> None:
        """Clean bones until ``budget_s`` has passed (at least one), into the cache."""
        t0 = time.perf_counter()
        while not self.finished and not self.cancelled:
            _, values, mode = self.todo[self.done]
            key = track_key(values, mode, self.fps, self.rotation, self.smoothing)
            if key not in bones.ROTATION_CACHE:
                memo = bones.ROTATION_CACHE.memo  # a redo's steps kept (Min Pop changed)
                res = clean_rotation_track(
                    values, mode, self.fps, self.rotation, self.smoothing, memo
                )
                bones.ROTATION_CACHE.put(key, res)
            self.done += 1
            if time.perf_counter() - t0 >= budget_s:
                break

    def cancel(self) -> None:
        """Stop: nothing of the take was changed, nothing will be."""
        self.cancelled = True


# ----------------------------------------------------------------------------- the operator's side
def start(
    op, context, names: list[str], rotation: RotationSettings | None, smoothing: float = 1.0
) -> set[str] | None:
    """Start ``op`` (the Clean Bones operator) as a modal job in the window; None when it
    cannot run that way (no window, background, an error the caller's ``execute`` reports)."""
    wm = context.window_manager
    if context.window is None or wm is None:
        return None
    try:
        job = WholeBodyJob(context.active_object, context.scene, names, op.fps, rotation, smoothing)
    except cleaning.CleanError:
        return None
    op._job = job
    op._timer = wm.event_timer_add(0.001, window=context.window)
    wm.progress_begin(0, max(job.total, 1))
    _show(context, job.status())
    wm.modal_handler_add(op)
    return {"RUNNING_MODAL"}


def modal(op, context, event) -> set[str]:
    """One look at the events: Esc (or a right click) cancels; a timer tick cleans bones; the
    tick after the last one (its status line drawn) runs the operator's ``execute``, which
    writes them all."""
    job = op._job
    if event.type in {"ESC", "RIGHTMOUSE"} and event.value == "PRESS":
        stop(op, context)
        op.report({"INFO"}, "Clean Bones cancelled: the take is as it was")
        return {"CANCELLED"}
    if event.type in VIEW_EVENTS:
        return {"PASS_THROUGH"}  # zoom and pan the views while it runs
    if event.type != "TIMER":
        # anything else waits: a click or a key must not change the take (or the active
        # object, which the operator's execute cleans) under the job
        return {"RUNNING_MODAL"}
    if job.finished:  # the tick after the last bone: its status line has been drawn
        stop(op, context)
        return op.execute(context)
    job.step()
    context.window_manager.progress_update(job.done)
    _show(context, job.status())
    return {"RUNNING_MODAL"}


def stop(op, context) -> None:
    """The job's end, finished or cancelled: timer, progress and status line removed."""
    job = getattr(op, "_job", None)
    if job is not None:
        job.cancel()
    wm = context.window_manager
    timer = getattr(op, "_timer", None)
    if timer is not None:
        wm.event_timer_remove(timer)
        op._timer = None
    wm.progress_end()
    _show(context, None)


def _show(context, text: str | None) -> None:
    workspace = getattr(context, "workspace", None)
    if workspace is not None:
        workspace.status_text_set(text)

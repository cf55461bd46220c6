"""Every benchmark in quick mode with warnings as errors: a smoke test that they all still run.

    .venv/bin/python bench/smoke.py [--out DIR] [SCRIPT ...]     # make bench-smoke

Runs each benchmark script of bench/ (every bench/*.py but the helpers; or the ones named) in
its own process with MOCAP_CLEAN_BENCH_QUICK=1 (tiny takes, one seed, one repeat: the same code
paths and tables as ``make bench``), ``-W error`` plus the warning filters the tests deliberately
keep (pyproject.toml's pytest filterwarnings, those Python itself understands), and
PYTHONWARNINGS the same for the processes a benchmark starts (the batch command). Tables go to
bench/out/quick/ (or DIR), never to bench/results/. A benchmark fails the run when it exits
non-zero or prints no ``reproduce:`` line. tests/bench/test_bench_smoke.py runs the same in
``make test``.
"""

from __future__ import annotations

import argparse
import builtins
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

BENCH = Path(__file__).resolve().parent
ROOT = BENCH.parent
HELPERS = {"benchlib.py", "synth.py", "smoke.py"}
TIMEOUT_S = 600


def scripts() -> list[Path]:
    """The benchmark scripts: every bench/*.py but the helpers."""
    return sorted(p for p in BENCH.glob("*.py") if p.name not in HELPERS)


def warning_options() -> list[str]:
    """``-W`` options equal to the tests' filterwarnings: "error" and the ignores whose warning
    category is Python's own (pytest's own categories mean nothing outside pytest). pytest reads
    a message as a regular expression matched at the start, ``-W`` as literal text: a message
    is cut at its first regular-expression character (the start it must match is shorter;
    one with nothing literal before it is left out, the stricter choice)."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())
    filters = conf["tool"]["pytest"]["ini_options"].get("filterwarnings", [])
    out = []
    for f in filters:
        action, _, rest = f.partition(":")
        message, _, category = rest.partition(":")
        if category:
            cls = getattr(builtins, category.split(":")[0], None)
            if not (isinstance(cls, type) and issubclass(cls, Warning)):
                continue
        if not rest:
            out.append(action)
            continue
        # PYTHONWARNINGS also separates filters with commas
        cut = re.split(r"[.^$*+?{}\[\]\\|(),]", message)[0]
        if message and not cut:  # nothing literal left: keep the stricter "error"
            continue
        out.append(f"{action}:{cut}:{category}" if category else f"{action}:{cut}")
    if "error" not in out:
        out.insert(0, "error")
    return out


def command(script: Path) -> list[str]:
    return [sys.executable, *(f"-W{o}" for o in warning_options()), str(script)]


def environment(out_dir: Path | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("MOCAP_CLEAN_PUBLISH", None)
    env["MOCAP_CLEAN_BENCH_QUICK"] = "1"
    env["PYTHONWARNINGS"] = ",".join(warning_options())
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    if out_dir is not None:
        env["MOCAP_CLEAN_BENCH_OUT"] = str(out_dir)
    return env


def run(script: Path, out_dir: Path | None = None) -> tuple[int, str, float]:
    """(exit code, output, seconds) of one benchmark in quick mode; exit code 1 when its
    output has no ``reproduce:`` line."""
    t0 = time.perf_counter()
    try:
        res = subprocess.run(
            command(script),
            cwd=ROOT,
            env=environment(out_dir),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=TIMEOUT_S,
        )
        code, text = res.returncode, res.stdout
    except subprocess.TimeoutExpired as e:
        code, text = 1, f"{e.output or ''}\n{script.name}: timed out after {TIMEOUT_S} s"
    if code == 0 and not re.search(r"^reproduce: ", text, re.M):
        code, text = 1, f"{text}\n{script.name}: printed no 'reproduce:' line"
    return code, text, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, help="folder for the tables (default bench/out/quick)")
    ap.add_argument("scripts", nargs="*", help="benchmark scripts (default: all)")
    args = ap.parse_args(argv)
    chosen = [Path(s).resolve() for s in args.scripts] or scripts()
    print("warnings: " + " ".join(f"-W{o}" for o in warning_options()), flush=True)
    times, failed = [], []
    t0 = time.perf_counter()
    for script in chosen:
        print(f"==> MOCAP_CLEAN_BENCH_QUICK=1 bench/{script.name}", flush=True)
        code, text, dt = run(script, args.out)
        print(text, flush=True)
        times.append((script.name, dt, code))
        if code:
            failed.append(script.name)
    print("| benchmark (quick mode) | seconds | result |\n|---|---|---|")
    for name, dt, code in times:
        print(f"| {name} | {dt:.1f} | {'FAILED' if code else 'ok'} |")
    print(f"all: {time.perf_counter() - t0:.1f} s")
    if failed:
        print(f"FAILED: {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

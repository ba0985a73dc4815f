"""Sweeps on a Ray cluster: a ``servocell sweep ...`` split into shards, each
shard a Ray task, merged with ``servocell report`` into the files one process
writes.

Each task runs the ``servocell`` command-line binary as a child process
(``servocell sweep ... --shard K/N --resume --out DIR/shards/K``), not the
Python bindings: the binary already has everything a shard needs (the case
journal, ``--resume``, a clean stop on SIGTERM, its own threads), a crash
or a hung renderer takes down a child process and not the Ray worker, and
the task needs no compiled extension, only the binary on every node. The
shards' folders must be on a file system every node sees (a shared volume
on a cluster; any folder on one machine).

Retries: a shard whose process fails (a non-zero exit other than 2, a
signal, a lost node or worker) is submitted again, up to ``max_retries``
times, with ``--resume``, so it redoes none of its finished cases. Exit code
2 is a bad input (the same on every attempt) and fails the sweep at once.
Progress is read from the journals (one line per finished case) while the
tasks run. Rerunning the same call after a stop (Ctrl-C, a preempted
cluster) continues every shard where it stopped.

    from servocell.distributed import run_sweep
    result = run_sweep(["sweep", "stereo", "--mode", "physics", "--starts", "4"],
                       shards=8, out="out/physics", address="auto")

or from a shell (``python -m servocell.distributed --help``):

    python -m servocell.distributed --shards 8 --out out/physics --address auto \\
        -- sweep stereo --mode physics --starts 4
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time
from typing import Callable, Optional, Sequence

from ._binary import find_binary

__all__ = ["ShardFailed", "SweepResult", "run_sweep", "main"]

#: Flags the driver sets itself; a sweep's arguments must not contain them.
DRIVER_FLAGS = ("--out", "--shard", "--resume", "--overwrite")

#: The journal a shard appends its finished cases to.
JOURNAL = "cases.jsonl"


class ShardFailed(RuntimeError):
    """A shard failed on every attempt, or with a bad input (exit code 2)."""


@dataclasses.dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    #: The merged report's folder (the files one process writes).
    out: pathlib.Path
    #: The shards' folders, shard K at index K.
    shard_dirs: list
    #: Attempts per shard (1 when it succeeded at once).
    attempts: list
    #: What ``servocell report`` printed.
    report: str
    #: Wall-clock time of the sweep, s.
    wall_time_s: float


def _binary(binary: Optional[os.PathLike]) -> str:
    """The servocell binary: ``binary``, else ``$SERVOCELL_BIN``, else the
    one the wheel bundles, else the one on ``PATH``."""
    return find_binary(binary)


def _check_args(args: Sequence[str]) -> list:
    args = [str(a) for a in args]
    if not args or args[0] not in ("sweep", "benchmark"):
        raise ValueError(
            f"args must be a sweep's or a benchmark's command line, starting with 'sweep' or 'benchmark': {args}"
        )
    for arg in args:
        name = arg.split("=", 1)[0]
        if name in DRIVER_FLAGS:
            raise ValueError(f"args must not contain {name}: the driver sets it for every shard")
    return args


def _cases_done(shard_dir: pathlib.Path) -> int:
    """The finished cases in a shard's journal (its lines but the header)."""
    try:
        with open(shard_dir / JOURNAL, "rb") as journal:
            return max(sum(1 for line in journal if line.endswith(b"\n")) - 1, 0)
    except FileNotFoundError:
        return 0


def _stop_with_parent() -> None:
    """In the shard's child process, before it runs servocell: SIGTERM when
    the Ray worker that started it dies (Linux's PR_SET_PDEATHSIG), so a
    driver or worker killed outright leaves no shard running unseen; the
    shard then stops cleanly and a rerun resumes it."""
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG = 1
    except (OSError, AttributeError):
        pass


def _shard_task(binary: str, args: list, shard: str, shard_dir: str, cpus: int) -> dict:
    """One attempt at one shard: the binary as a child process, with its
    threads limited to the task's CPUs. Returns its exit code and the tail
    of its stderr. A cancelled task (Ray raises KeyboardInterrupt in the
    worker, which only lands while Python code runs: hence the polling
    wait) sends the child SIGTERM and waits for it, so its journal stays
    whole."""
    env = dict(os.environ)
    env.setdefault("RAYON_NUM_THREADS", str(cpus))
    # llvmpipe's threads are left to the binary: a physics sweep rasterises
    # its small windows on its render thread, cheaper than any worker count.
    command = [binary, *args, "--shard", shard, "--resume", "--out", shard_dir]
    with tempfile.TemporaryFile() as stderr:
        child = subprocess.Popen(
            command,
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            preexec_fn=_stop_with_parent if sys.platform.startswith("linux") else None,
        )
        try:
            while True:
                try:
                    child.wait(timeout=0.2)
                    break
                except subprocess.TimeoutExpired:
                    continue
        except BaseException:
            child.send_signal(signal.SIGTERM)
            child.wait()
            raise
        stderr.seek(0)
        tail = stderr.read().decode("utf-8", "replace")[-4000:]
    return {"code": child.returncode, "stderr": tail, "command": command}


def _total_cases(shard_dirs: list) -> Optional[int]:
    """The sweep's case count, from the first journal's header."""
    import json

    for shard_dir in shard_dirs:
        try:
            with open(shard_dir / JOURNAL, encoding="utf-8") as journal:
                return int(json.loads(journal.readline())["cases"])
        except (FileNotFoundError, ValueError, KeyError):
            continue
    return None


def _print_progress(done: int, total: Optional[int], shards_done: int, shards: int) -> None:
    cases = f"{done}/{total}" if total is not None else f"{done}"
    print(
        f"\rservocell.distributed: {cases} cases, {shards_done}/{shards} shards done",
        end="",
        file=sys.stderr,
        flush=True,
    )


def run_sweep(
    args: Sequence[str],
    shards: int,
    out: os.PathLike,
    *,
    binary: Optional[os.PathLike] = None,
    address: Optional[str] = None,
    cpus_per_shard: int = 1,
    max_retries: int = 3,
    progress: Optional[Callable[[int, Optional[int], int, int], None]] = _print_progress,
    poll_s: float = 1.0,
    overwrite: bool = False,
    stop_grace_s: float = 120.0,
) -> SweepResult:
    """Runs ``servocell ARGS`` (a sweep, e.g. ``["sweep", "hybrid", "--trials",
    "500"]``) as ``shards`` Ray tasks and merges them into ``out``.

    Shard K writes ``out/shards/K`` (resumed when it is there: rerunning a
    stopped sweep continues it); the merged report (``results.csv`` or
    ``physics_results.csv``, ``summary.md``, the plots) goes into ``out``
    itself (``overwrite`` replaces an earlier report there).

    ``address``: a running cluster (``"auto"``, ``"ray://head:10001"``) for
    ``ray.init``; ``None`` connects to ``$RAY_ADDRESS`` (set in a Ray job)
    or else starts a local cluster, unless Ray is already initialised. ``cpus_per_shard``: the CPUs a task asks Ray for, and the
    threads its process uses. ``max_retries``: further attempts for a
    failing shard. ``progress(cases_done, cases_total, shards_done,
    shards)`` is called every ``poll_s`` seconds (``None``: silent).
    Interrupted (Ctrl-C), it stops the running shards cleanly, waiting up to
    ``stop_grace_s`` for them, and raises ``KeyboardInterrupt``; the same
    call later resumes them.
    """
    import ray

    args = _check_args(args)
    if shards < 1:
        raise ValueError(f"shards = {shards}: must be at least 1")
    if cpus_per_shard < 1:
        raise ValueError(f"cpus_per_shard = {cpus_per_shard}: must be at least 1")
    binary = _binary(binary)
    out = pathlib.Path(out).resolve()
    shard_dirs = [out / "shards" / str(k) for k in range(shards)]
    (out / "shards").mkdir(parents=True, exist_ok=True)
    if not ray.is_initialized():
        if address or os.environ.get("RAY_ADDRESS"):
            # A running cluster (in a Ray job, RAY_ADDRESS names it).
            ray.init(address=address)
        else:
            ray.init(include_dashboard=False)
    # Ray's own retries stay off: the driver resubmits, so that a bad input
    # (exit code 2) is not retried and every attempt is counted.
    task = ray.remote(num_cpus=cpus_per_shard, max_retries=0)(_shard_task)

    started = time.monotonic()
    attempts = [0] * shards
    running = {}

    def submit(k: int) -> None:
        attempts[k] += 1
        ref = task.remote(binary, args, f"{k}/{shards}", str(shard_dirs[k]), cpus_per_shard)
        running[ref] = k

    for k in range(shards):
        submit(k)
    shards_done = 0
    try:
        while running:
            ready, _ = ray.wait(list(running), num_returns=1, timeout=poll_s)
            for ref in ready:
                k = running.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as error:  # a lost worker or node
                    result = {"code": None, "stderr": str(error), "command": None}
                if result["code"] == 0:
                    shards_done += 1
                    continue
                why = f"exit code {result['code']}" if result["code"] is not None else "lost"
                if result["code"] == 2 or attempts[k] > max_retries:
                    raise ShardFailed(
                        f"shard {k}/{shards} failed ({why}) after {attempts[k]} attempt(s): "
                        f"{result['stderr'].strip()}"
                    )
                print(
                    f"\nservocell.distributed: shard {k}/{shards} failed ({why}), "
                    f"retrying with --resume (attempt {attempts[k] + 1})",
                    file=sys.stderr,
                )
                submit(k)
            if progress is not None:
                done = sum(_cases_done(d) for d in shard_dirs)
                progress(done, _total_cases(shard_dirs), shards_done, shards)
    except BaseException:
        # Stopped (Ctrl-C, or a shard failed for good): each running task
        # sends its servocell SIGTERM, which finishes the case under way
        # and keeps every finished one; wait for them so no journal is cut.
        if running:
            print(
                "\nservocell.distributed: stopping the running shards (each finishes its case under way)",
                file=sys.stderr,
            )
            for ref in running:
                ray.cancel(ref)
            ray.wait(list(running), num_returns=len(running), timeout=stop_grace_s)
        raise
    if progress is not None:
        print(file=sys.stderr)
    command = [binary, "report", *map(str, shard_dirs), "--out", str(out)]
    if overwrite:
        command.append("--overwrite")
    report = subprocess.run(command, capture_output=True, text=True)
    if report.returncode != 0:
        raise ShardFailed(f"servocell report failed: {report.stderr.strip()}")
    return SweepResult(
        out=out,
        shard_dirs=shard_dirs,
        attempts=attempts,
        report=report.stdout,
        wall_time_s=time.monotonic() - started,
    )


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m servocell.distributed --shards N --out DIR [--address A] --
    sweep ...``."""
    parser = argparse.ArgumentParser(
        prog="python -m servocell.distributed",
        description="Run a servocell sweep as N Ray tasks and merge the shards.",
    )
    parser.add_argument("--shards", type=int, required=True, help="number of shards (Ray tasks)")
    parser.add_argument("--out", required=True, help="output folder (shards in OUT/shards/K)")
    parser.add_argument("--address", help="Ray cluster address (auto, ray://...); local if absent")
    parser.add_argument("--binary", help="servocell binary (default $SERVOCELL_BIN or PATH)")
    parser.add_argument("--cpus-per-shard", type=int, default=1)
    parser.add_argument("--max-retries", type=int, default=3)
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier merged report")
    parser.add_argument("sweep", nargs=argparse.REMAINDER, help="-- sweep SUBCOMMAND [FLAGS]")
    options = parser.parse_args(argv)
    sweep = options.sweep[1:] if options.sweep[:1] == ["--"] else options.sweep
    # SIGTERM (a batch system, `ray job stop`) stops the sweep as Ctrl-C
    # does, and Ctrl-C works even when started in the background of a
    # script (which starts it with SIGINT ignored).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        result = run_sweep(
            sweep,
            options.shards,
            options.out,
            binary=options.binary,
            address=options.address,
            cpus_per_shard=options.cpus_per_shard,
            max_retries=options.max_retries,
            overwrite=options.overwrite,
        )
    except (ValueError, FileNotFoundError, ShardFailed) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: rerun the same command to resume", file=sys.stderr)
        return 130
    print(result.report, end="")
    print(f"servocell.distributed: {options.shards} shards in {result.wall_time_s:.1f} s, attempts {result.attempts}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Rendering drives in worker processes, and progress reporting.

Workers are plain ``python -c`` subprocesses that read one JSON task per line and answer one result line
(see :func:`render_in_workers`); a worker also reports each rendered frame, for the progress bar.
"""
from __future__ import annotations

import json
import os
import selectors
import subprocess
import sys
import traceback
from dataclasses import asdict
from pathlib import Path

from .drive import render_task
from .spec import Effects

__all__ = ["render_in_workers", "worker_loop", "progress_reporter", "say"]


_RESULT = "GANVO_MINI_RESULT "
_FRAME = "GANVO_MINI_FRAME\n"  # a worker's progress line: one more frame rendered
_WORKER_CODE = "from ganvo_lite.mini.workers import worker_loop; worker_loop()"


def worker_loop() -> None:
    """A render worker process: reads one JSON task per line on stdin, answers one result line.

    Workers are plain ``python -c`` subprocesses rather than multiprocessing children: they never
    re-import the caller's script (spawn does, which breaks scripts without a ``__main__`` guard) and
    never inherit a forked copy of a process that runs torch threads.
    """
    import cv2  # only the worker processes write PNGs; the parent need not load OpenCV

    cv2.setNumThreads(1)  # the worker processes provide the parallelism
    results = os.fdopen(os.dup(sys.stdout.fileno()), "w")
    sys.stdout = sys.stderr  # anything else printed must not mix with the result lines
    def frame_done():
        results.write(_FRAME)
        results.flush()

    for line in sys.stdin:
        task = json.loads(line)
        try:
            reply = {"ok": True, "result": render_task((task["root"], task["spec"], task["seed"], task["effects"]),
                                                        frame_done if task.get("progress") else None)}
        except Exception:  # reported to the parent, which raises
            reply = {"ok": False, "error": traceback.format_exc()}
        results.write(_RESULT + json.dumps(reply) + "\n")
        results.flush()


def render_in_workers(root: Path, tasks, seed: int, workers: int, verbose: bool, on_frame=None,
                       effects: Effects = Effects()) -> dict:
    """Render ``tasks`` (DriveSpecs, longest first) in ``workers`` subprocesses -> {name: result}.

    ``on_frame``: called (no arguments) whenever a worker reports a rendered frame."""

    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    package_parent = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = package_parent + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    queue = list(tasks)
    results = {}
    procs = []
    sel = selectors.DefaultSelector()

    def send(proc) -> bool:
        if not queue:
            proc.stdin.close()
            return False
        spec = queue.pop(0)
        proc.stdin.write(json.dumps({"root": str(root), "spec": asdict(spec), "seed": int(seed),
                                     "effects": asdict(effects), "progress": on_frame is not None}) + "\n")
        proc.stdin.flush()
        return True

    try:
        for _ in range(min(workers, len(queue))):
            proc = subprocess.Popen([sys.executable, "-c", _WORKER_CODE], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, env=env, text=True)
            procs.append(proc)
            send(proc)
            sel.register(proc.stdout, selectors.EVENT_READ, proc)
        busy = len(procs)
        while busy:
            for key, _ in sel.select():
                proc = key.data
                line = key.fileobj.readline()
                if not line:
                    raise RuntimeError(f"render worker {proc.pid} exited unexpectedly (code {proc.wait()})")
                if line == _FRAME:
                    if on_frame is not None:
                        on_frame()
                    continue
                if not line.startswith(_RESULT):
                    continue
                reply = json.loads(line[len(_RESULT):])
                if not reply["ok"]:
                    raise RuntimeError("rendering a drive failed in a worker process:\n" + reply["error"])
                res = reply["result"]
                results[res["name"]] = res
                if verbose:
                    say(f"  {res['name']}: {res['stats']['frames']} frames in {res['seconds']:.1f} s")
                if not send(proc):
                    sel.unregister(key.fileobj)
                    busy -= 1
        for proc in procs:
            proc.wait()
    finally:
        sel.close()
        for proc in procs:
            if proc.poll() is None:
                proc.kill()  # only after an error: our own workers
                proc.wait()
            proc.stdout.close()
    return results


def say(text: str) -> None:
    """A verbose line; through tqdm.write so that it does not tear a progress bar on the same terminal."""
    try:  # tqdm only where a bar or a verbose line is shown
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        print(text, flush=True)
        return
    tqdm.write(text)


def progress_reporter(progress, total: int):
    """``(on_frame, close)`` for ``progress`` (see :func:`ensure_mini`) and ``total`` frames.

    ``on_frame()`` is called once per rendered frame (``None``: no reporting at all)."""
    if progress is None:
        progress = bool(getattr(sys.stderr, "isatty", lambda: False)())
    if callable(progress):
        done = [0]

        def call():
            done[0] += 1
            progress(done[0], total)

        return call, lambda: None
    if not progress:
        return None, lambda: None
    from tqdm import tqdm  # only when a bar is shown

    # TQDM_DISABLE is read here, not only when tqdm is imported, so that it can be changed at run time
    disable = os.environ.get("TQDM_DISABLE", "") not in ("", "0", "false", "False")
    bar = tqdm(total=total, desc="rendering the miniature dataset", unit="frame", file=sys.stderr,
               dynamic_ncols=True, disable=disable)
    return (lambda: bar.update(1)), bar.close

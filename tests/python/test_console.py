"""The ``gear`` program's own start and end (:func:`gearsim.cli.console`): it asks OpenBLAS for
one thread unless told otherwise, and it ends the process at once after the command, yet with
the command's status, its buffered output, its ``atexit`` handlers and every thread it left
running that is not a daemon."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap


def _console(body: str, env: dict[str, str] | None = None,
             tmp_path=None) -> subprocess.CompletedProcess:
    """Run :func:`gearsim.cli.console` in a fresh interpreter with ``main`` replaced by the
    function ``fake`` defined in ``body``."""
    code = textwrap.dedent(body) + "\nimport gearsim.cli as cli\ncli.main = fake\ncli.console()\n"
    full = dict(os.environ)
    full.pop("OPENBLAS_NUM_THREADS", None)
    full.update(env or {})
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=full, timeout=120, cwd=tmp_path)


def test_the_status_and_the_buffered_output_survive_the_quick_end():
    got = _console("""
        import atexit, sys
        atexit.register(lambda: print("atexit ran", file=sys.stderr, end=""))
        def fake():
            print("no newline, still buffered", end="")  # stdout is a pipe: block-buffered
            sys.stderr.write("err ")
            return 7
    """)
    assert got.returncode == 7
    assert got.stdout == "no newline, still buffered"
    assert got.stderr == "err atexit ran"


def test_a_thread_left_running_is_waited_for(tmp_path):
    marker = tmp_path / "written-by-the-thread"
    got = _console(f"""
        import pathlib, threading, time
        def late():
            time.sleep(0.5)
            pathlib.Path({str(marker)!r}).write_text("done")
        def fake():
            threading.Thread(target=late).start()  # not a daemon
            return 3
    """)
    assert got.returncode == 3
    assert marker.read_text() == "done"


def test_openblas_gets_one_thread_unless_the_environment_says_otherwise():
    body = """
        import os, sys
        def fake():
            print(os.environ.get("OPENBLAS_NUM_THREADS"), end="")
            return 0
    """
    assert _console(body).stdout == "1"
    assert _console(body, env={"OPENBLAS_NUM_THREADS": "2"}).stdout == "2"


def test_numpy_loaded_by_the_program_starts_no_blas_threads():
    body = """
        import os
        def fake():
            import numpy as np
            a = np.ones((64, 64))
            (a @ a).sum()
            print(len(os.listdir("/proc/self/task")), end="")  # this process's threads
            return 0
    """
    alone = _console(body)
    assert alone.returncode == 0, alone.stderr
    assert alone.stdout == "1"
    told = _console(body, env={"OPENBLAS_NUM_THREADS": "2"})
    assert told.stdout == "2"  # the check can fail: two BLAS threads when asked for


def test_the_commands_it_knows_while_it_starts_are_the_parser_s():
    import argparse

    import gearsim.cli as cli

    sub = next(a for a in cli.build_parser()._actions
               if isinstance(a, argparse._SubParsersAction))
    assert sorted(cli.COMMANDS) == sorted(sub.choices)
    assert set(cli.EARLY_FIGURES) <= set(cli.COMMANDS)

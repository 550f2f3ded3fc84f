"""A figure drawn in a helper process that imports matplotlib while this one works.

matplotlib's import is about half a second of CPU: more than computing a small plane, and a
quarter of a 20 × 20 one. Imported in the process that computes, it also holds the GIL the
computing threads need between their doSteps. :class:`FigureProcess` starts a second
interpreter at once (``sys.executable`` running :func:`_serve`), which imports matplotlib and the
plotting module, and parses some math text to load the fonts, on the core this process leaves
idle while it starts up, reads the model description and checks its inputs; it then waits.
:meth:`FigureProcess.submit` sends it one drawing call (a module-level function and its
arguments, pickled), which it runs while this process writes its other files;
:meth:`FigureJob.wait` waits for it.

Nothing is lost when the helper cannot serve: if it cannot be started, dies, does not answer
within :data:`WAIT_S`, or its call raises, the call is made here instead, so the figure is the
same (the same function on the same arguments) and an error is this process's own exception.
The helper runs in its own session, so Ctrl-C in the terminal reaches only this process, which
stops it (:meth:`FigureProcess.close`); if this process dies, the helper reads the end of its
input and exits. No helper is started where matplotlib is imported already (nothing to
gain), nor with ``GEARSIM_FIGURE_PROCESS=0``: the figure is drawn in this process.
"""

from __future__ import annotations

import importlib
import os
import pickle
import subprocess
import sys
import threading
from typing import Any, Callable, Sequence

__all__ = ["FigureProcess", "FigureJob", "WAIT_S"]

#: Seconds :meth:`FigureJob.wait` waits for the helper's answer before drawing here instead
#: (the first matplotlib import on a machine builds its font cache, which takes seconds).
WAIT_S = 300.0
#: What the helper imports before it waits: a plane's figure with its Agg canvas, its legend
#: and the PNG writer (imported by the first figure otherwise: 0.07–0.08 s of its drawing).
DEFAULT_MODULES = ("matplotlib.backends.backend_agg", "matplotlib.figure", "matplotlib.legend",
                   "PIL.PngImagePlugin", "gearsim.plot.plane")
#: The helper's program: the harness as this interpreter installs it; where it cannot import
#: it (the harness put on the path by other means) it exits at once, quietly, and the figure
#: is drawn in the calling process.
_BOOT = """import sys
try:
    from gearsim.plot.process import _serve
except ImportError:
    sys.exit(3)
_serve(sys.argv[1:], leave=True)
"""


class FigureJob:
    """One drawing call sent to the helper (:meth:`FigureProcess.submit`)."""

    def __init__(self, owner: "FigureProcess", func: Callable[..., Any], args: tuple,
                 kwargs: dict, talker: threading.Thread | None) -> None:
        self.owner, self.func, self.args, self.kwargs = owner, func, args, kwargs
        self.talker = talker

    def wait(self) -> None:
        """Wait until the figure is drawn; draws it in this process if the helper did not
        (raising what the drawing raises here)."""
        if self.owner._answer(self.talker):
            return
        self.func(*self.args, **self.kwargs)


class FigureProcess:
    """The helper process; a context manager (:meth:`close` on exit). ``modules`` are
    imported by the helper before it waits for its call."""

    def __init__(self, modules: Sequence[str] = DEFAULT_MODULES) -> None:
        self.proc: subprocess.Popen | None = None
        self.sent = False
        #: Why the last call was drawn in this process (None: the helper drew it).
        self.fallback: str | None = None
        self._box: dict[str, Any] = {}
        if os.environ.get("GEARSIM_FIGURE_PROCESS", "1").strip() == "0":
            self.fallback = "GEARSIM_FIGURE_PROCESS=0"
            return
        if "matplotlib.figure" in sys.modules:
            # Nothing left to import: drawing here is what the helper would do.
            self.fallback = "matplotlib is imported here already"
            return
        env = dict(os.environ)
        env.setdefault("MPLBACKEND", "Agg")
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", _BOOT, *modules],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                start_new_session=True, close_fds=True)
        except OSError as exc:
            self.fallback = f"the helper could not start ({exc})"
            self.proc = None

    def submit(self, func: Callable[..., Any], *args: Any, **kwargs: Any) -> FigureJob:
        """Send ``func(*args, **kwargs)`` to the helper and return at once (the helper still
        importing: the call is written by a thread meanwhile). ``func`` is a module-level
        function the helper can import (the harness's, the standard library's); the arguments
        must pickle. One call per helper; a second one is made in this process."""
        if self.proc is None or self.sent:
            if self.proc is not None:
                self.fallback = "one call per helper"
            return FigureJob(self, func, args, kwargs, None)
        self.sent = True
        try:
            payload = pickle.dumps((func.__module__, func.__qualname__, args, kwargs),
                                   protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # noqa: BLE001 - unpicklable arguments: draw here
            self.fallback = f"the call does not pickle ({exc})"
            self._stop()
            return FigureJob(self, func, args, kwargs, None)
        proc = self.proc
        box = self._box

        def talk() -> None:
            """Write the call, then read the answer to the end (in a thread: the helper may
            still be importing, and a large plane's pickle fills the pipe)."""
            try:
                proc.stdin.write(payload)  # type: ignore[union-attr] - both are pipes
                proc.stdin.close()
                box["answer"] = proc.stdout.read()  # type: ignore[union-attr]
            except (OSError, ValueError) as exc:
                box["error"] = exc

        talker = threading.Thread(target=talk, name="gearsim-figure-call", daemon=True)
        talker.start()
        return FigureJob(self, func, args, kwargs, talker)

    def _answer(self, talker: threading.Thread | None) -> bool:
        """True if the helper drew the submitted call; else the reason is in ``fallback``
        and the helper is stopped."""
        proc = self.proc
        if proc is None or talker is None:
            self._stop()
            return False
        talker.join(WAIT_S)
        if talker.is_alive():
            self.fallback = f"no answer within {WAIT_S:g} s"
            self._stop()
            return False
        if "error" in self._box:
            self.fallback = f"the helper failed ({self._box['error']})"
            self._stop()
            return False
        self._stop()
        try:
            status, detail = pickle.loads(self._box.get("answer", b""))
        except Exception:  # noqa: BLE001 - it died before answering
            self.fallback = f"the helper exited with status {proc.returncode} before answering"
            return False
        if status == "ok":
            self.fallback = None
            return True
        self.fallback = f"the helper's call failed: {detail}"
        return False

    def _stop(self) -> None:
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if "answer" not in self._box and proc.poll() is None:
            proc.kill()  # not answered: stopped; answered: it exits by itself
        for f in (proc.stdin, proc.stdout):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    def close(self) -> None:
        """Stop the helper if it still runs (nothing submitted, or not waited for)."""
        self._stop()

    def __enter__(self) -> "FigureProcess":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _serve(modules: Sequence[str], leave: bool = False) -> int:
    """The helper: import ``modules``, read one pickled call from standard input, make it,
    write ("ok", None) or ("error", text) to standard output. ``leave``: then end the
    process at once (``os._exit``, its output flushed and its figure written and closed):
    tearing down an interpreter with matplotlib loaded takes a tenth of a second, which the
    parent, waiting for it to exit, would spend idle."""
    import gc
    import signal

    # One call, then the end: the cyclic collector would only walk matplotlib's import again
    # and again (some 0.05 s of the helper's CPU, taken from the computing process's cores).
    gc.disable()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # its parent decides when it stops
    answers = sys.stdout.buffer
    sys.stdout = sys.stderr  # whatever the call prints does not mix with the answer
    try:
        _skip_property_docs()
        for name in modules:
            importlib.import_module(name)
        _warm_up()
    except Exception:  # noqa: BLE001 - the call imports what it needs and says why
        pass
    answer = _make_call(sys.stdin.buffer)
    if answer is not None:
        answers.write(pickle.dumps(answer))
        answers.flush()
    if leave:
        for stream in (answers, sys.stderr, sys.__stdout__):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(0)
    return 0


def _skip_property_docs() -> None:
    """Make matplotlib skip what it writes for the ``set`` method of every artist class as the
    class is made: its docstring (``matplotlib.artist.kwdoc``: an inspection of all the class's
    setters and their docstrings) and its signature (``Artist._update_set_signature_and_docstring``,
    which lists the setters again), for text and introspection nobody reads here. The first
    was 0.18 s of the helper's import (0.59 → 0.41 s, the least of eight runs each), the second
    0.09 s on a slower machine (0.636–0.652 → 0.542–0.565 s, three runs each). ``set`` itself works as before: it
    takes its keywords from the setters when called, not from its signature; the flag by which
    a subclass knows its ``set`` is the generated one is kept. Only in this process; figures
    are the same (tests/python/test_figure_process.py compares them pixel by pixel). A
    matplotlib without these functions is left as it is."""
    try:
        import matplotlib.artist as artist
    except Exception:  # noqa: BLE001 - the call imports what it needs and says why
        return
    if callable(getattr(artist, "kwdoc", None)):
        artist.kwdoc = lambda _artist: ""
    base = getattr(artist, "Artist", None)
    if callable(getattr(base, "_update_set_signature_and_docstring", None)) \
            and getattr(base.set, "_autogenerated_signature", False):

        def flag_only(cls) -> None:
            cls.set._autogenerated_signature = True

        base._update_set_signature_and_docstring = classmethod(flag_only)


def _make_call(stream) -> tuple[str, str | None] | None:
    """Read one pickled call from ``stream`` and make it: ("ok", None), ("error", text), or
    None at the end of the input (nothing to draw: the parent stopped or died)."""
    try:
        module, qualname, args, kwargs = pickle.load(stream)
    except EOFError:
        return None
    except Exception as exc:  # noqa: BLE001 - e.g. an argument whose class it cannot import
        return ("error", f"the call did not unpickle: {type(exc).__name__}: {exc}")
    try:
        func: Any = importlib.import_module(module)
        for part in qualname.split("."):
            func = getattr(func, part)
        func(*args, **kwargs)
    except Exception as exc:  # noqa: BLE001 - reported; the parent makes the call itself
        return ("error", f"{type(exc).__name__}: {exc}")
    return ("ok", None)


def _warm_up() -> None:
    """Fill what a process's first figure fills before it draws anything, without drawing: the
    math-text parser (its grammar, built at the first parse, and the math fonts) and the
    default font. That took 0.09 s and made the first plane figure 0.09 s quicker (0.41 →
    0.33 s on a 2 GHz Zen); drawing a whole small figure instead (as before) took 0.16 s more
    and gained nothing more: a waste whenever the call comes while it draws, as a small plane's
    does."""
    from matplotlib.font_manager import FontProperties, findfont
    from matplotlib.mathtext import MathTextParser

    prop = FontProperties()
    findfont(prop)
    MathTextParser("agg").parse(r"$\omega\ E_n\ \Delta_{13}$", dpi=130, prop=prop)

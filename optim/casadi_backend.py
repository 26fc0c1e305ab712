"""Common base of the back ends that wrap a CasADi ``nlpsol`` plugin, and the guard of a solve."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import threading
import time
import weakref

import numpy as np

from .problem import NLPInstance, TranscribedNLP
from .result import BackendOutput, NLPStatus

__all__ = ["CasadiNlpsolBackend", "Built", "guarded"]


_SHOW_BYTES = 2000  # captured solver output shown on stderr (CasADi dumps whole QPs when OSQP fails)

try:  # the C function behind signal.signal, which converts both handlers to enums (~7 us a pair of calls)
    from _signal import signal as _set_handler
except ImportError:  # pragma: no cover - other interpreters
    _set_handler = signal.signal


class _Capture:
    """File descriptors 1 and 2 pointed at a temporary file while any solve runs,
    reference-counted across threads (meanwhile the whole process's fds 1 and 2 are captured).
    No Python-level redirection reaches what the solvers' C and C++ code prints (std::cout,
    printf, and CasADi's own dumps of a failing QP's inputs on stderr, tens of kB)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.users = 0
        self.saved: int | None = None
        self.saved_err: int | None = None
        self.file = None  # kept and reused: creating one costs ~30 us
        self.libc = None

    def flush_c(self) -> None:
        try:
            if self.libc is None:
                import ctypes

                self.libc = ctypes.CDLL(None)
            self.libc.fflush(None)
        except (OSError, AttributeError):
            pass

    def begin(self) -> int:
        """Start capturing (or join a capture); returns the captured size so far."""
        with self.lock:
            if self.users == 0:
                try:
                    sys.stdout.flush()
                    sys.stderr.flush()
                    self.flush_c()
                    if self.file is None:
                        self.file = tempfile.TemporaryFile()
                    if os.fstat(self.file.fileno()).st_size:  # truncating costs ~10 us even when empty
                        self.file.truncate(0)
                    saved = os.dup(1)
                    try:
                        os.dup2(self.file.fileno(), 1)
                    except OSError:
                        os.close(saved)
                        raise
                    self.saved = saved
                    try:
                        err = os.dup(2)
                        try:
                            os.dup2(self.file.fileno(), 2)
                            self.saved_err = err
                        except OSError:
                            os.close(err)
                    except OSError:
                        self.saved_err = None
                except (OSError, ValueError, AttributeError):  # no real fds (embedded interpreters)
                    self.saved = None
            self.users += 1
            return self._size()

    def _size(self) -> int:
        try:
            return os.fstat(self.file.fileno()).st_size if self.saved is not None else 0
        except OSError:
            return 0

    def end(self, since: int, quiet: bool = False) -> bool:
        """Leave the capture; the last user restores fd 1 and copies (at most ``_SHOW_BYTES`` of)
        the captured text to stderr, unless the solve was interrupted (``quiet``, or a solver
        saying so: after a Ctrl-C the user wants the prompt back, not a failing QP's inputs).
        True if a solver printed, while this user was in, that it was interrupted (OSQP's own
        SIGINT listener consumes the signal and says so)."""
        with self.lock:
            interrupted = False
            if self.saved is not None:
                self.flush_c()
                size = self._size()
                try:  # pread: the file offset is shared with fd 1, which other threads may still write
                    new = os.pread(self.file.fileno(), size - since, since) if size > since else b""
                except OSError:
                    new = b""
                interrupted = b"interrupted" in new.lower()
            self.users -= 1
            if self.users == 0 and self.saved is not None:
                size = self._size()
                try:
                    text = os.pread(self.file.fileno(), size, 0) if size else b""
                except OSError:
                    text = b""
                try:
                    os.dup2(self.saved, 1)
                finally:
                    os.close(self.saved)
                    self.saved = None
                if self.saved_err is not None:
                    try:
                        os.dup2(self.saved_err, 2)
                    finally:
                        os.close(self.saved_err)
                        self.saved_err = None
                if text and not (quiet or interrupted or b"interrupted" in text.lower()):
                    shown = text if len(text) <= _SHOW_BYTES else (
                        text[:_SHOW_BYTES] + f"\n... ({len(text) - _SHOW_BYTES} more bytes of solver output)\n".encode())
                    try:
                        sys.stderr.write(shown.decode("utf-8", "replace"))
                        sys.stderr.flush()
                    except (OSError, ValueError):
                        pass
            return interrupted


_capture = _Capture()


class _Guard:
    """What :func:`guarded` yields: ``with guard.solving(): ...`` marks the solver call itself,
    the only place where a Ctrl-C raises at once (so that CasADi stops the solver)."""

    def __init__(self):
        self.in_call = False
        self.hit = False

    def handler(self, signum, frame):
        self.hit = True
        if self.in_call:
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def solving(self):
        self.in_call = True
        try:
            yield
        finally:
            self.in_call = False


@contextlib.contextmanager
def guarded():
    """Around a CasADi solver call: the solver's printing goes to stderr, never stdout, and a
    Ctrl-C (SIGINT) during the call is raised as ``KeyboardInterrupt`` once the guard has put
    everything back::

        with guarded() as guard:
            with guard.solving():
                res = solver(...)
            x = np.array(res["x"])  # a Ctrl-C here is recorded and raised on leaving

    Two ways a Ctrl-C is swallowed inside a solve: CasADi calls ``PyErr_CheckSignals``, catches
    the KeyboardInterrupt it raises and stops the solver early (Ipopt then reports
    "User_Requested_Stop"); OSQP installs its own SIGINT listener for each QP, prints "Solver
    interrupted" and returns, and sqpmethod carries on and may report success on a wrong
    iterate. The first is seen by the guard's own SIGINT handler (main thread: the only one
    Python runs signal handlers in), the second in the captured output (from a worker thread,
    the main thread is interrupted with ``_thread.interrupt_main``). Outside ``solving()`` the
    handler only records the signal, so the guard's own bookkeeping cannot be cut short.
    """
    guard = _Guard()
    previous = None
    main = threading.current_thread() is threading.main_thread()
    if main:
        try:
            previous = _set_handler(signal.SIGINT, guard.handler)
        except ValueError:  # not the main interpreter
            main = False
    since = None
    try:
        since = _capture.begin()
        try:
            yield guard
        except SystemError as exc:  # a KeyboardInterrupt inside a C extension's conversion
            if isinstance(exc.__cause__, KeyboardInterrupt) or isinstance(exc.__context__, KeyboardInterrupt):
                raise KeyboardInterrupt from None
            raise
    finally:
        guard.in_call = False
        printed = _capture.end(since, quiet=guard.hit) if since is not None else False
        if main:
            _set_handler(signal.SIGINT, previous)
    if printed:
        if main:
            raise KeyboardInterrupt
        import _thread

        _thread.interrupt_main()
    if guard.hit:
        raise KeyboardInterrupt


class _BufferedCall:
    """One ``nlpsol`` called through a CasADi ``FunctionBuffer``: numpy arrays bound once as its
    inputs ``x0, p, lbx, ubx, lbg, ubg`` and outputs ``x, f, g``, filled and read in place.

    The keyword call ``solver(x0=..., ...)`` converts six numpy arrays to ``DM`` and builds a
    dict of six ``DM`` results, three of which are converted back: ~70 us per solve, half of a
    fatrop solve of the endpoint NLP. The buffer evaluates the same function (its own memory
    object, used by one solve at a time: :attr:`lock`), leaves the multiplier inputs at their
    default 0 and does not compute the multiplier outputs nobody reads; the answers are the
    same to the last bit. Inputs of another size than the solver's are not handled here
    (``fits`` is False): the keyword call reports them.
    """

    INPUTS = ("x0", "p", "lbx", "ubx", "lbg", "ubg")
    OUTPUTS = ("x", "f", "g")

    def __init__(self, solver):
        self.buffer, self.evaluate = solver.buffer()
        self.args = {k: np.zeros(int(solver.nnz_in(k))) for k in self.INPUTS}
        self.res = {k: np.zeros(int(solver.nnz_out(k))) for k in self.OUTPUTS}
        for k, a in self.args.items():
            self.buffer.set_arg(int(solver.index_in(k)), memoryview(a))
        for k, a in self.res.items():
            self.buffer.set_res(int(solver.index_out(k)), memoryview(a))
        self.lock = threading.Lock()

    def fits(self, values: dict) -> bool:
        """True if every input in ``values`` is a vector of the solver's input size."""
        for k, a in self.args.items():
            if np.shape(values[k]) != a.shape:
                return False
        return True

    def __call__(self, values: dict) -> dict:
        """Solve with the inputs ``values`` (arrays of the solver's sizes): the outputs "x",
        "f", "g" as new numpy arrays. Raises what the solver raises (RuntimeError)."""
        for k, a in self.args.items():
            a[...] = values[k]
        self.evaluate()
        return {k: a.copy() for k, a in self.res.items()}

    def stats(self) -> dict:
        """The stats of the last solve (as ``solver.stats()`` after a keyword call)."""
        return self.buffer.stats()


_buffered: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()  # solver -> _BufferedCall
_buffered_lock = threading.Lock()


def _buffered_call(solver) -> _BufferedCall | None:
    """The buffered call of ``solver``, made on its first use (None: this CasADi has no
    ``Function.buffer``, or ``solver`` is not a CasADi Function)."""
    with _buffered_lock:
        try:
            call = _buffered.get(solver)
        except TypeError:  # not weakly referenceable
            return None
        if call is None:
            if not hasattr(solver, "buffer"):
                return None
            call = _buffered[solver] = _BufferedCall(solver)
        return call


def _guarded_solve(solve, stats_of) -> tuple[dict | None, dict, str]:
    """``solve()`` (the solver call, returning numpy "x", "f", "g") under :func:`guarded`, then
    ``stats_of()``: ``(result, stats, "")``, or ``(None, {}, message)`` if the solver raised."""
    with guarded() as guard:
        try:
            with guard.solving():
                out = solve()
        except RuntimeError as exc:  # a plugin raising on e.g. a NaN evaluation
            return None, {}, str(exc)
        try:
            stats = stats_of()
        except RuntimeError as exc:  # seen with sqpmethod + eigen-clip
            stats = {"return_status": f"no stats: {exc}"}
    return out, stats, ""


class Built:
    """A transcription with its solver(s), built once and reused (see :mod:`.cache`)."""

    def __init__(self, nlp: TranscribedNLP, solver, build_time_s: float):
        self.nlp = nlp
        self.solver = solver
        self.build_time_s = build_time_s
        self.extra: dict = {}  # back-end specific (the sqp-osqp phase-1 solver)
        self.lock = threading.Lock()  # one solve at a time per built solver


class CasadiNlpsolBackend:
    """A back end = a CasADi ``nlpsol`` plugin with options and a status classification.

    Subclasses set ``name`` and ``plugin`` and implement :meth:`options` and :meth:`classify`.

    Lifecycle: :meth:`build` makes the ``nlpsol`` of a (parametric) transcription once;
    :meth:`solve` runs it for one :class:`NLPInstance` and returns a :class:`BackendOutput`.
    The back end object itself keeps no state.
    """

    name = ""
    plugin = ""

    def unavailable_reason(self) -> str:
        """Empty if usable here, else why not."""
        import casadi as ca

        return "" if ca.has_nlpsol(self.plugin) else f"CasADi {ca.__version__} has no nlpsol plugin {self.plugin!r}"

    def options(self, nlp: TranscribedNLP) -> dict:
        """``nlpsol`` options for this transcription."""
        raise NotImplementedError

    def classify(self, stats: dict) -> NLPStatus:
        """Map the solver's stats to an :class:`NLPStatus` (before the constraint check)."""
        raise NotImplementedError

    def return_status(self, stats: dict) -> str:
        """The solver's own status as a readable string (default: ``stats["return_status"]``)."""
        return str(stats.get("return_status", "unknown"))

    def build(self, nlp: TranscribedNLP) -> Built:
        """The ``nlpsol`` of ``nlp``, built once."""
        import casadi as ca

        t0 = time.perf_counter()
        with guarded() as guard:
            with guard.solving():
                solver = ca.nlpsol(f"{nlp.formulation}_" + self.name.replace("-", "_"), self.plugin,
                                   {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}, self.options(nlp))
        return Built(nlp, solver, time.perf_counter() - t0)

    def run(self, solver, inst: NLPInstance, x0: np.ndarray | None = None) -> tuple[dict | None, dict, str]:
        """One guarded call of ``solver``: ``(result with numpy "x", "f", "g", or None; stats;
        error message)``. Raises KeyboardInterrupt if the call was interrupted."""
        values = {"x0": inst.x0 if x0 is None else x0, "p": inst.p, "lbx": inst.lbx, "ubx": inst.ubx,
                  "lbg": inst.lbg, "ubg": inst.ubg}
        call = _buffered_call(solver)
        if call is not None and call.fits(values):
            with call.lock:
                out, stats, error = _guarded_solve(lambda: call(values), call.stats)
        else:
            def keyword():
                res = solver(**values)
                return {k: np.array(res[k], dtype=float).ravel() for k in ("x", "f", "g")}

            out, stats, error = _guarded_solve(keyword, solver.stats)
        if error:
            return None, {}, error
        if "interrupt" in str(stats.get("return_status", "")).lower() or stats.get("return_status") == "User_Requested_Stop":
            raise KeyboardInterrupt
        return out, stats, ""

    def solve(self, built: Built, inst: NLPInstance) -> BackendOutput:
        """Solve ``inst`` from ``inst.x0``; never raises on a solver failure (it is classified)."""
        t0 = time.perf_counter()
        with built.lock:
            res, stats, err = self.run(built.solver, inst)
        elapsed = time.perf_counter() - t0
        if res is None:
            return BackendOutput(np.array(inst.x0, dtype=float), float("nan"), NLPStatus.FAILED, f"error: {err}", 0, elapsed)
        return BackendOutput(
            x=res["x"],
            objective=float(res["f"][0]),
            status=self.classify(stats),
            return_status=self.return_status(stats),
            iterations=int(stats.get("iter_count", 0)),
            solve_time_s=elapsed,
            g=res["g"],
        )

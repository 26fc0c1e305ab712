"""Common base of the back ends that wrap a CasADi ``nlpsol`` plugin, and the guard of a solve."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import tempfile
import threading
import time

import numpy as np

from .problem import NLPInstance, TranscribedNLP
from .result import BackendOutput, NLPStatus

__all__ = ["CasadiNlpsolBackend", "Built", "guarded"]


_fd_lock = threading.Lock()
_fd_users = 0
_fd_saved: int | None = None
_fd_file = None
_fd_seen_interrupt = False
_SHOW_BYTES = 2000  # captured solver output shown on stderr (CasADi dumps whole QPs when OSQP fails)


_libc: list = []


def _flush_c_stdio() -> None:
    """Flush the C library's stdio buffers (solvers print with printf / std::cout)."""
    try:
        if not _libc:
            import ctypes

            _libc.append(ctypes.CDLL(None))
        _libc[0].fflush(None)
    except (OSError, AttributeError):
        pass


def _capture_begin() -> None:
    """Point file descriptor 1 at a temporary file while any solve runs (reference-counted
    across threads: the whole process's fd 1 is captured meanwhile). No Python-level
    redirection reaches what the solvers' C and C++ code prints."""
    global _fd_users, _fd_saved, _fd_file
    with _fd_lock:
        if _fd_users == 0:
            try:
                sys.stdout.flush()
                _flush_c_stdio()
                if _fd_file is None:
                    _fd_file = tempfile.TemporaryFile()  # kept and reused: creating one costs ~30 us
                _fd_file.seek(0)
                _fd_file.truncate()
                _fd_saved = os.dup(1)
                os.dup2(_fd_file.fileno(), 1)
            except (OSError, ValueError, AttributeError):  # no real fds (embedded interpreters)
                _fd_saved = None
        _fd_users += 1


def _capture_end() -> bool:
    """Undo :func:`_capture_begin`; the captured text goes to stderr. True if a solver printed
    that it was interrupted (OSQP's own SIGINT listener consumes the signal and says so)."""
    global _fd_users, _fd_saved, _fd_file, _fd_seen_interrupt
    with _fd_lock:
        _fd_users -= 1
        if _fd_users == 0 and _fd_saved is not None:
            _flush_c_stdio()
            try:
                os.dup2(_fd_saved, 1)
                os.close(_fd_saved)
                size = _fd_file.tell()
                _fd_file.seek(0)
                text = _fd_file.read(size) if size else b""
            except OSError:
                text = b""
            _fd_saved = None
            if text:
                shown = text if len(text) <= _SHOW_BYTES else (
                    text[:_SHOW_BYTES] + f"\n... ({len(text) - _SHOW_BYTES} more bytes of solver output)\n".encode())
                try:
                    sys.stderr.write(shown.decode("utf-8", "replace"))
                    sys.stderr.flush()
                except (OSError, ValueError):
                    pass
                if b"interrupted" in text.lower():
                    _fd_seen_interrupt = True
        seen = _fd_seen_interrupt
        if _fd_users == 0:
            _fd_seen_interrupt = False
        return seen


_wake = None  # (reader, writer) socket pair of the SIGINT wake-up fd


def _drain(sock) -> bytes:
    """Everything waiting on the non-blocking socket ``sock``."""
    out = b""
    while True:
        try:
            chunk = sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return out
        except OSError:
            return out
        if not chunk:
            return out
        out += chunk


@contextlib.contextmanager
def guarded():
    """Around a CasADi solver call: the solver's printing goes to stderr, never stdout, and a
    Ctrl-C (SIGINT) during the call is raised as ``KeyboardInterrupt`` when it returns.

    Two ways a Ctrl-C is swallowed inside a solve: CasADi polls ``PyErr_CheckSignals`` and stops
    the solver early (Ipopt then reports "User_Requested_Stop"); OSQP installs its own SIGINT
    listener for each QP, prints "Solver interrupted" and returns, and sqpmethod carries on and
    may report success on a wrong iterate. The first is seen through :func:`signal.set_wakeup_fd`
    (written by Python's C-level handler), the second in the captured output. Either way the
    interrupted iterate never reaches the caller. Signals reach the main thread only.
    """
    global _wake
    wake = None
    previous_fd = -1
    if threading.current_thread() is threading.main_thread():
        try:
            if _wake is None:
                r, w = socket.socketpair()  # kept and reused (main thread only)
                r.setblocking(False)
                w.setblocking(False)
                _wake = (r, w)
            _drain(_wake[0])
            previous_fd = signal.set_wakeup_fd(_wake[1].fileno(), warn_on_full_buffer=False)
            wake = _wake
        except (ValueError, OSError):  # not the main interpreter, or no sockets
            wake = None
    interrupted = False
    _capture_begin()
    try:
        yield
    finally:
        interrupted = _capture_end()
        if wake is not None:
            signal.set_wakeup_fd(previous_fd)
            data = _drain(wake[0])
            interrupted = interrupted or signal.SIGINT in data
            if previous_fd != -1 and data:  # pass the signals on to whoever listened before
                try:
                    os.write(previous_fd, data)
                except OSError:
                    pass
    if interrupted:
        raise KeyboardInterrupt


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
        with guarded():
            solver = ca.nlpsol(f"{nlp.formulation}_" + self.name.replace("-", "_"), self.plugin,
                               {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}, self.options(nlp))
        return Built(nlp, solver, time.perf_counter() - t0)

    def run(self, solver, inst: NLPInstance, x0: np.ndarray | None = None) -> tuple[dict | None, dict, str]:
        """One guarded call of ``solver``: ``(result or None, stats, error message)``."""
        with guarded():
            try:
                res = solver(x0=inst.x0 if x0 is None else x0, p=inst.p, lbx=inst.lbx, ubx=inst.ubx, lbg=inst.lbg, ubg=inst.ubg)
            except RuntimeError as exc:  # a plugin raising on e.g. a NaN evaluation
                return None, {}, str(exc)
            try:
                stats = solver.stats()
            except RuntimeError as exc:  # seen with sqpmethod + eigen-clip
                stats = {"return_status": f"no stats: {exc}"}
        if "interrupt" in str(stats.get("return_status", "")).lower() or stats.get("return_status") == "User_Requested_Stop":
            raise KeyboardInterrupt
        return res, stats, ""

    def solve(self, built: Built, inst: NLPInstance) -> BackendOutput:
        """Solve ``inst`` from ``inst.x0``; never raises on a solver failure (it is classified)."""
        t0 = time.perf_counter()
        with built.lock:
            res, stats, err = self.run(built.solver, inst)
        elapsed = time.perf_counter() - t0
        if res is None:
            return BackendOutput(np.array(inst.x0, dtype=float), float("nan"), NLPStatus.FAILED, f"error: {err}", 0, elapsed)
        x = np.array(res["x"], dtype=float).ravel()
        return BackendOutput(
            x=x,
            objective=float(res["f"]),
            status=self.classify(stats),
            return_status=self.return_status(stats),
            iterations=int(stats.get("iter_count", 0)),
            solve_time_s=elapsed,
            g=np.array(res["g"], dtype=float).ravel(),
        )

"""A second process for the independent parts of one verification: both cores, same results.

:func:`flnn_sym.verify.verify` hands the parts that need nothing from the rest (Theorem 2's
whole verification, Theorem 1's ``true arm`` certificate with its own samples, fit, proof and
scan) to one :class:`SecondProcess` while it builds the other certificates itself. The
process runs the very same functions on the same inputs with the same libraries, so every
number is the one a serial run computes (the tests compare them).

The process is a fresh interpreter (``python -c``, this package first on its path) that reads
its whole task list from standard input before it imports anything, so starting it never
waits on the caller, and that imports no ``__main__``: a script calling ``verify`` needs no
``if __name__ == "__main__":`` guard, and nothing is forked from a process with threads. Its
results and log lines come back pickled on a duplicate of its standard output (its own
standard output goes to standard error, so a stray print cannot corrupt them); the log lines
of a task are handed to the caller's ``log`` when its result is collected, so they appear
where a serial run prints them.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

__all__ = ["SecondProcess", "Pending", "SecondProcessError"]


class SecondProcessError(RuntimeError):
    """The second process stopped without returning a result (it crashed or was killed).

    Notes
    -----
    A task's own exception is re-raised as itself; this one means no result came back.
    """


@dataclass
class Pending:
    """A task handed to a :class:`SecondProcess`; :meth:`SecondProcess.result` collects it.

    Parameters
    ----------
    index : int
        Its position in the task list (results come back in that order).

    Notes
    -----
    Tasks run one after the other in the second process, in the order they were given.
    """

    index: int


_LAUNCH = ("import sys; tasks = sys.stdin.buffer.read(); "
           "from flnn_sym.verify.parallel import _serve; _serve(tasks)")


class SecondProcess:
    """One worker interpreter that runs a fixed list of tasks in order.

    Parameters
    ----------
    tasks : list of (callable, dict)
        Module-level functions and their keyword arguments (picklable). A function that
        takes ``log`` gets one that sends its lines back.

    Notes
    -----
    Use as a context manager: leaving it (normally or by an exception) ends the process.
    A thread of the caller reads the messages as they come, so the process never waits for
    the caller to collect a result before it starts the next task. :meth:`result` re-raises
    a task's exception in the caller.
    """

    def __init__(self, tasks: list) -> None:
        self._tasks = list(tasks)
        self._payload = pickle.dumps(self._tasks, protocol=pickle.HIGHEST_PROTOCOL)
        self._path = _import_roots([fn for fn, _ in tasks])
        self.pending = [Pending(index=i) for i in range(len(tasks))]
        self._messages: dict = {}
        self._logs: dict = {}
        self._stopped: str | None = None
        self._ready = threading.Condition()
        self._proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None

    def __enter__(self) -> SecondProcess:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([*self._path,
                                             *filter(None, [env.get("PYTHONPATH")])])
        self._proc = subprocess.Popen([sys.executable, "-c", _LAUNCH], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, env=env)
        try:
            self._proc.stdin.write(self._payload)
            self._proc.stdin.close()
        except OSError:          # it died at once; result() reports it
            pass
        self._reader = threading.Thread(target=self._read, name="flnn_sym-second-process",
                                        daemon=True)
        self._reader.start()
        return self

    def __exit__(self, *exc) -> None:
        proc = self._proc
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        self._reader.join()
        proc.stdout.close()
        self._proc = None

    def _read(self) -> None:
        stream = self._proc.stdout
        while True:
            try:
                kind, index, value = pickle.load(stream)
            except Exception as exc:  # noqa: BLE001 - EOF or a broken stream: it stopped
                with self._ready:
                    self._stopped = type(exc).__name__
                    self._ready.notify_all()
                return
            with self._ready:
                if kind == "log":
                    self._logs.setdefault(index, []).append(value)
                else:
                    self._messages[index] = (kind, value)
                self._ready.notify_all()

    def result(self, pending: Pending, log=print, *, here: bool = True):
        """The result of one task (waiting for it), its log lines first handed to ``log``.

        Parameters
        ----------
        pending : Pending
            One of :attr:`pending`.
        log : callable
            Receives the task's log lines, in order.
        here : bool
            When the process stopped before sending this result (it crashed or was
            killed), run the task in this process instead (saying so to ``log``); False
            raises :class:`SecondProcessError` then.

        Returns
        -------
        object
            What the task's function returned.

        Raises
        ------
        SecondProcessError
            When the process stopped before sending the result and ``here`` is False.
        Exception
            The task's own exception, re-raised.

        Notes
        -----
        Each task's result can be collected once.
        """
        with self._ready:
            while pending.index not in self._messages and self._stopped is None:
                self._ready.wait()
            lines = self._logs.pop(pending.index, [])
            message = self._messages.pop(pending.index, None)
        for line in lines:
            log(line)
        if message is None:
            self._proc.wait()
            why = (f"the second verification process stopped (exit code "
                   f"{self._proc.returncode}, {self._stopped}) before task {pending.index} "
                   f"returned")
            if not here:
                raise SecondProcessError(why)
            fn, kwargs = self._tasks[pending.index]
            log(f"verify: {why}; computing it in this process")
            return fn(**kwargs, **({"log": log} if _takes_log(fn) else {}))
        kind, value = message
        if kind == "error":
            raise value
        return value


def _import_roots(functions: list) -> list[str]:
    """The directories the second process imports from: this package's, then each task's
    top-level package's (so that it finds the same modules as this process)."""
    roots = [str(Path(__file__).resolve().parents[2])]
    for fn in functions:
        module = sys.modules.get(getattr(fn, "__module__", ""), None)
        where = getattr(module, "__file__", None)
        if where is None:
            continue
        root = Path(where).resolve().parent
        for _ in range(module.__name__.count(".") + (Path(where).stem == "__init__")):
            root = root.parent
        if str(root) not in roots:
            roots.append(str(root))
    return roots


def _send(stream, message) -> None:
    try:
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # noqa: BLE001 - an unpicklable exception still reaches the caller
        kind, index, value = message
        data = pickle.dumps((kind, index, RuntimeError(f"{type(value).__name__}: {value} "
                                                        f"(not picklable: {exc})")))
    stream.write(data)
    stream.flush()


def _takes_log(fn) -> bool:
    import inspect

    return "log" in inspect.signature(fn).parameters


def _serve(payload: bytes) -> None:
    """The second process: run each task, send back its log lines and its result."""
    import signal

    # Ctrl-C is the caller's to handle: it ends this process when it stops
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)                       # prints go to standard error, not into the results
    sys.stdout = sys.stderr
    for index, (fn, kwargs) in enumerate(pickle.loads(payload)):
        if _takes_log(fn):
            kwargs = {**kwargs, "log": lambda line, i=index: _send(out, ("log", i, str(line)))}
        try:
            message = ("done", index, fn(**kwargs))
        except Exception as exc:  # noqa: BLE001 - handed to the caller, which re-raises
            message = ("error", index, exc)
        _send(out, message)
    out.close()

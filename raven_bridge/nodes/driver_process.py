"""The parent's handle on the mock driver's real-time process.

:class:`RealtimeProcess` starts :func:`raven_bridge.nodes.driver_realtime.run` as a fresh Python
process (multiprocessing "spawn": a process with threads must not fork), shares the state block
with it, sends it commands through a pipe and collects its answers in a thread of its own. Every
command carries a token; :meth:`RealtimeProcess.request` waits for the answer to it, and a
goal's outcome ("ended") arrives under the goal's token whenever the loop reports it.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import os
import threading
from multiprocessing.shared_memory import SharedMemory

from raven_bridge.nodes.driver_ipc import STATE_BYTES, SharedArmStates
from raven_bridge.nodes.driver_realtime import RealtimeConfig, run

ANSWER_TIMEOUT = 5.0
"""Seconds to wait for the child's answer to a command."""


class RealtimeProcessError(RuntimeError):
    """The real-time process did not answer or is gone."""


class RealtimeProcess:
    """The child that runs the 1 kHz loop; the methods are safe from any thread.

    Started with ``"fork"`` only while this process has no threads (before ``rclpy.init``):
    the child then has every module already imported and is up at once; otherwise with
    ``"spawn"``, a fresh interpreter that imports them again. It waits for :meth:`configure`.
    """

    def __init__(self, start_method: str = "spawn") -> None:
        context = multiprocessing.get_context(start_method)
        self._connection, child_end = context.Pipe(duplex=True)
        self.process = context.Process(target=run, args=(child_end, os.getpid()),
                                       name="mock_raven_loop", daemon=True)
        self._send_lock = threading.Lock()
        self._answers: dict[int, tuple] = {}
        self._answered = threading.Condition()
        self._tokens = itertools.count(1)
        self._memory: SharedMemory | None = None
        self.process.start()
        child_end.close()

    def configure(self, parameters: dict, node_name: str, namespace: str,
                  ros_args: list[str], parent_only_environment: tuple[str, ...] = ()) -> None:
        """Share the state block and have the child build its node and start the loop."""
        self._memory = SharedMemory(create=True, size=STATE_BYTES)
        self.states = SharedArmStates(self._memory.buf)
        self._connection.send(RealtimeConfig(parameters, node_name, namespace, list(ros_args),
                                             self._memory.name, parent_only_environment))
        self._receiver = threading.Thread(target=self._receive, name="raven_answers",
                                          daemon=True)
        self._receiver.start()

    def _receive(self) -> None:
        try:
            while True:
                kind, token, *rest = self._connection.recv()
                with self._answered:
                    self._answers[token] = (kind, *rest)
                    self._answered.notify_all()
        except (EOFError, OSError):
            with self._answered:
                self._answered.notify_all()

    def alive(self) -> bool:
        return self.process.is_alive()

    def ready(self) -> bool:
        """Configured, and the loop runs (it may have failed since: see the fault flag)."""
        return self._memory is not None and bool(self.states.flag("ready")) and self.alive()

    def send(self, kind: str, *arguments) -> int:
        """Send a command; its token, under which its answers arrive."""
        token = next(self._tokens)
        with self._send_lock:
            try:
                self._connection.send((kind, token, *arguments))
            except OSError as error:
                raise RealtimeProcessError(f"the real-time process is gone: {error}") from error
        return token

    def answer(self, token: int, timeout: float | None, kinds: tuple[str, ...]) -> tuple | None:
        """The answer of one of ``kinds`` to ``token`` (taken), or None after ``timeout``."""
        with self._answered:
            def found() -> bool:
                answer = self._answers.get(token)
                return (answer is not None and answer[0] in kinds) or not self.alive()
            self._answered.wait_for(found, timeout)
            if self._answers.get(token, ("",))[0] in kinds:
                return self._answers.pop(token)
        if not self.alive():
            raise RealtimeProcessError("the real-time process is gone")
        return None

    def request(self, kind: str, *arguments) -> None:
        """Send a command and wait until the child has applied it."""
        token = self.send(kind, *arguments)
        answer = self.answer(token, ANSWER_TIMEOUT, ("done", "failed"))
        if answer is None:
            raise RealtimeProcessError(f"no answer to {kind} within {ANSWER_TIMEOUT} s")
        if answer[0] == "failed":
            raise RealtimeProcessError(f"{kind} failed in the real-time process: {answer[1]}")

    def close(self) -> None:
        """Shut the child down (it stops its loop and logs), then free the state block."""
        if self.alive():
            with contextlib.suppress(RealtimeProcessError):
                self.send("shutdown")
            self.process.join(timeout=10.0)
            if self.alive():
                self.process.terminate()
                self.process.join(timeout=5.0)
        self._connection.close()
        if self._memory is not None:
            del self.states
            self._memory.close()
            self._memory.unlink()

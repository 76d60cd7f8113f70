"""The nodes' main loop: the executor they spin (make_executor), the Jazzy-style main of a
process of one or several nodes (run_node, run_nodes) and its signal handling (ShutdownSignals),
so that the nodes of a process stop in one piece on Ctrl-C, SIGTERM or when one of them is
done."""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ..signals import StopSignalHandler

SPIN_TIMEOUT_S = 0.5  # every spin of run_nodes has a timeout: see make_executor


def make_executor(context=None):
    """The executor the nodes spin: rclpy's EventsExecutor (rclpy.experimental), whose wait and
    dispatch run in C++; rclpy's SingleThreadedExecutor rebuilds its wait set in Python at every
    wake-up and costs the three-process graph about twice the CPU per trial
    (docs/benchmarks.md). SSRL_EXECUTOR=single selects that one instead.

    Two limits of this rclpy's (Jazzy's) EventsExecutor shape the nodes: spun without a
    timeout (spin(), or spin_once() without one) it busy-loops and runs no callback, so
    run_nodes always passes SPIN_TIMEOUT_S; and it cannot hand a subscription callback the
    message info, so the recorder takes the receive time itself."""
    choice = os.environ.get("SSRL_EXECUTOR", "events")
    if choice == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor(context=context)
    if choice != "events":
        from ..errors import SsrlError

        raise SsrlError(f"SSRL_EXECUTOR={choice!r}: expected events (the default) or single")
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


def run_node(factory: Callable[[], Node], args: list[str] | None = None,
             drain: bool = False) -> int:
    """Jazzy-style main of one node: see `run_nodes`."""
    return run_nodes([factory], args, drain)


DRAIN_S = 0.2  # after a node is done, the other nodes of its process still spin this long
QUIET_S = 0.2  # a recorder that has had no message this long has taken what was in flight
DRAIN_MAX_S = 3.0
# a reliable writer sends again what a reader has not acknowledged at its next heartbeat (every
# 3 s in Fast DDS) and, destroyed, takes it with it: a done node waits for that, once
ACKED_MAX_S = 2 * 3.0


def _enable_faulthandler() -> None:
    """A crash in native code (rclpy, the middleware) then leaves the Python stacks in the
    node's log (stderr), not just an exit code."""
    if faulthandler.is_enabled():
        return
    with contextlib.suppress(AttributeError, OSError, RuntimeError, ValueError):
        faulthandler.enable()  # fails on a stderr without a file


class ShutdownSignals(StopSignalHandler):
    """SIGINT and SIGTERM for a process whose nodes must shut down in one piece.

    rclpy's signal thread, on SIGINT or SIGTERM, triggers every executor's SIGINT guard
    condition and then shuts the contexts down, while the main thread, woken by the same signal,
    is already destroying the executor (freeing that guard condition and rclpy's list of them)
    and the nodes: a use-after-free that killed nodes with SIGSEGV in rcl_trigger_guard_condition
    (a core dump of a recorder stopped by SIGTERM showed it). So `stop_signal_thread()` comes
    before anything is destroyed: uninstalling rclpy's handlers joins that thread.

    `install()` before rclpy.init puts this object's handler under rclpy's (rclpy calls the
    handler it found, and puts it back when uninstalled), so no signal ever meets the default
    action. The first signal acts like Python's defaults (SIGINT: KeyboardInterrupt, raised
    once the spin has ended if the nodes were spinning, and none if they are done; SIGTERM
    before rclpy's handler is up: exit 143) and leaves a running graph's SIGTERM to rclpy (its
    context shutdown ends the spin between callbacks). Every later signal is only reported, so
    that the shutdown finishes what it writes (SIGKILL stops it at once)."""

    def __init__(self) -> None:
        super().__init__()
        self.rclpy_handles_sigterm = False
        self.stopping = False
        self._reported = False
        # while the nodes spin, a SIGINT sets `interrupted` instead of raising
        # KeyboardInterrupt: raised, it would come inside a callback (the main thread runs
        # Python only there), which the EventsExecutor logs as that callback's fatal error. A
        # flag, not a future: a handler must take no lock its own thread may hold.
        self.spinning = False
        self.interrupted = False

    def handle(self, signum: int) -> None:
        if self.stopping:
            if not self._reported:
                self._reported = True
                self.report(f"{signal.Signals(signum).name} while shutting down: finishing "
                            "first (SIGKILL stops at once)")
            return
        self.stopping = True  # the first signal starts the shutdown; later ones are reported
        if signum == signal.SIGINT:
            if self.spinning:
                self.interrupted = True  # the spin ends within SPIN_TIMEOUT_S
                return
            raise KeyboardInterrupt
        if not self.rclpy_handles_sigterm:
            raise SystemExit(128 + signum)

    def stop_signal_thread(self) -> None:
        """Signals are only reported from here on (if not already); rclpy's signal thread is
        joined."""
        from rclpy.signals import uninstall_signal_handlers

        self.stopping = True
        uninstall_signal_handlers()


def drain_in_flight(executor, nodes: Sequence[Node]) -> None:
    """After a SIGINT: spin while a node that records (`idle_s()`: seconds since its last
    message) is still taking messages sent before the interrupt, until it has had none for
    QUIET_S, or for at most DRAIN_MAX_S (below bringup's 5 s before it kills a process)."""
    recording = [n for n in nodes if hasattr(n, "idle_s")]
    end = time.monotonic() + DRAIN_MAX_S
    while (recording and rclpy.ok() and time.monotonic() < end
           and min(n.idle_s() for n in recording) < QUIET_S):
        executor.spin_once(timeout_sec=QUIET_S / 4)


def wait_for_acks(nodes: Sequence[Node]) -> None:
    """Until every reliable reader (a recorder that lagged under load) has acknowledged what the
    nodes published, for at most ACKED_MAX_S: the last messages of a run that ends here."""
    end = time.monotonic() + ACKED_MAX_S
    for node in nodes:
        for publisher in node.publishers:
            left = end - time.monotonic()
            if left <= 0.0:
                return
            publisher.wait_for_all_acked(Duration(seconds=left))


def any_done(futures: Sequence[Future]) -> Future:
    """A future done when the first of `futures` is (never, if there is none)."""
    first = Future()
    for f in futures:
        f.add_done_callback(lambda _, first=first: first.done() or first.set_result(None))
    return first


def spin_some(executor, until: Future) -> None:
    """Run callbacks for up to SPIN_TIMEOUT_S or until `until` is done. The EventsExecutor's
    spin_until_future_complete stays in C++ between callbacks, where a Python loop of spin_once
    paid its own overhead at every message (composed, a third of the graph's time; see
    docs/benchmarks.md). rclpy's SingleThreadedExecutor adds a done callback to the future at
    every wake-up there, so memory would grow per message: it spins once. Never without a
    timeout (see make_executor)."""
    if isinstance(executor, Executor):  # rclpy's own executors
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    else:
        executor.spin_until_future_complete(until, timeout_sec=SPIN_TIMEOUT_S)


def run_nodes(factories: Sequence[Callable[[], Node]], args: list[str] | None = None,
              drain: bool = False) -> int:
    """Jazzy-style main: init, build the nodes, spin them on one executor until one of them
    says it is done (a `done` future, if it has one) or until Ctrl-C, then shut down cleanly:
    each node's `close()` (if any) in reverse order. Returns the exit code. `drain` (a process
    with a recorder): rclpy handles SIGTERM only, so that after a SIGINT the context is still up
    and the recorder takes what was in flight (drain_in_flight) before it finishes."""
    from ..errors import SsrlError

    _enable_faulthandler()
    signals = ShutdownSignals().install()
    rclpy.init(args=args, signal_handler_options=(SignalHandlerOptions.SIGTERM if drain
                                                  else SignalHandlerOptions.ALL))
    signals.rclpy_handles_sigterm = True
    nodes: list[Node] = []
    executor = None
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        dones = [d for d in (getattr(n, "done", None) for n in nodes) if d is not None]
        done = any_done(dones)
        signals.spinning = True
        while rclpy.ok() and not done.done() and not signals.interrupted:
            spin_some(executor, done)
        if signals.interrupted and not done.done():
            raise KeyboardInterrupt  # Ctrl-C while spinning, handled as one before it
        if dones:
            code = next((int(d.result() or 0) for d in dones if d.done()), 0)
            end = time.monotonic() + (DRAIN_S if len(nodes) > 1 else 0.0)
            while rclpy.ok() and time.monotonic() < end:  # e.g. a composed recorder's last
                executor.spin_once(timeout_sec=0.05)  # messages, published just before
            if rclpy.ok():
                wait_for_acks(nodes)
    except KeyboardInterrupt:
        code = 0
        if drain and executor is not None:
            drain_in_flight(executor, nodes)
    except ExternalShutdownException:
        code = 0
    except SsrlError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 2
    except Exception:
        if rclpy.ok():
            raise
        code = 0  # Ctrl-C while starting up: rclpy shut the context down under us
    finally:
        signals.stop_signal_thread()
        with contextlib.ExitStack() as stack:  # every step runs, last pushed first
            stack.callback(signals.restore)
            stack.callback(rclpy.try_shutdown)
            for node in nodes:
                stack.callback(node.destroy_node)
                closer = getattr(node, "close", None)
                if closer is not None:
                    stack.callback(closer)
            if executor is not None:
                stack.callback(executor.shutdown)
    return code

"""A lean single-threaded executor for the protocol nodes.

rclpy's SingleThreadedExecutor rebuilds its wait set in Python on every wake-up (one context
manager per entity, ~20 per node), wraps every callback in a Task and triggers its own guard
condition twice per callback, which makes the next wait return at once with nothing to do. On
this graph that was most of each node's CPU per trial (docs/benchmarks.md). This executor keeps
one wait set and the entities' handles for as long as the nodes' entities stay the same (any
change wakes the executor through its guard condition, and it then rebuilds), and runs the
callbacks directly.

Scope: plain (non-async) callbacks of subscriptions, timers, services, guard conditions and
waitables, client responses and tasks queued with create_task, all in the spinning thread;
callback groups are irrelevant with one thread; `shutdown` from the spinning thread.
`SSRL_EXECUTOR=single` selects rclpy's executor instead (see common.make_executor).

For a sink such as the recorder, `batch_period_s` > 0 waits at most once per period and then
takes every message that has arrived (each wake-up costs about as much as a message): it trades
that much latency for fewer wake-ups, with every message still taken in order.

Services and waitables (a node's parameter and type-description services, the QoS event
handlers of its /parameter_events publisher) are in the wait set only once per `cold_period_s`
(20 ms; 0: at every wait), and no wait without them lasts longer than until they are due (so a
`spin_once` without a timeout may return having run nothing); a ready service then answers
every request it has queued. Every wait set has
to be filled again before each wait (rcl empties what was not ready), one Python call per
entity, and these were most of the entities: a composed process spent a third of its time
refilling the wait set (docs/benchmarks.md). A parameter request waits at most about that
period for its answer, in the service's queue.
"""

from __future__ import annotations

import inspect
import time
from contextlib import ExitStack
from typing import Optional

from rclpy.executors import Executor, ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.subscription import Subscription
from rclpy.waitable import NumberOfEntities


class LeanExecutor(Executor):
    """Single-threaded executor with a persistent wait set (see the module docstring)."""

    def __init__(self, *, context=None, batch_period_s: float = 0.0,
                 cold_period_s: float = 0.02) -> None:
        super().__init__(context=context)
        self._handles: ExitStack | None = None
        self._wait_set = None
        self._waitables: list = []
        self._adds: list = []
        self._cold_adds: list = []
        self._cold_period = float(cold_period_s)
        self._cold_due = 0.0
        self._by_pointer: dict = {}
        self._own_pointers: set = set()
        self._batch_period = float(batch_period_s)
        self._stale = False
        self._last_wake = 0.0

    # -- the wait set -------------------------------------------------------------------------
    def _release(self) -> None:
        self._drop_wait_set()
        if self._handles is not None:
            self._handles.close()
        self._handles = None

    def _drop_wait_set(self) -> None:
        # before the context and entity handles it refers to are released: freed afterwards
        # it can touch a finalized context
        ws, self._wait_set = self._wait_set, None
        self._adds, self._cold_adds, self._by_pointer = [], [], {}
        if ws is not None:
            ws.destroy_when_not_in_use()

    def _build(self) -> None:
        """Collect the nodes' entities, hold their handles, size one wait set for them."""
        self._release()
        with ExitStack() as stack:  # released again if anything below fails
            try:
                self._enter_entities(stack)
                self._handles = stack.pop_all()
            except BaseException:  # e.g. Ctrl-C: the half-built wait set goes first
                self._drop_wait_set()
                raise
        self._stale = False

    def _enter_entities(self, stack: ExitStack) -> None:
        """Enter every live entity of the nodes into `stack` and size the wait set."""
        subs, timers, clients, services, guards, waitables = [], [], [], [], [], []
        count = NumberOfEntities()
        for node in self.get_nodes():
            for kind, entities in ((subs, node.subscriptions), (timers, node.timers),
                                   (clients, node.clients), (services, node.services),
                                   (guards, node.guards)):
                for entity in entities:
                    try:
                        stack.enter_context(entity.handle)
                    except Exception:  # InvalidHandle: destroyed meanwhile
                        continue
                    kind.append(entity)
            for waitable in node.waitables:
                try:
                    stack.enter_context(waitable)
                except Exception:
                    continue
                waitables.append(waitable)
                count += waitable.get_num_entities()
        own_guards = [self._guard, self._sigint_gc]
        for gc in own_guards:
            stack.enter_context(gc.handle)
        stack.enter_context(self._context.handle)
        self._wait_set = _rclpy.WaitSet(
            len(subs) + count.num_subscriptions, len(guards) + len(own_guards)
            + count.num_guard_conditions, len(timers) + count.num_timers,
            len(clients) + count.num_clients, len(services) + count.num_services,
            count.num_events, self._context.handle)
        self._waitables = waitables
        # what each wake-up needs, computed once per build: the handles to add, in order, and
        # the entity behind each ready pointer
        # (unbound methods: a bound one would keep a replaced wait set alive past _release)
        ws_type = type(self._wait_set)
        self._adds = [(add, [e.handle for e in group]) for add, group in (
            (ws_type.add_subscription, subs), (ws_type.add_client, clients),
            (ws_type.add_timer, timers),
            (ws_type.add_guard_condition, guards + own_guards)) if group]
        self._cold_adds = [(ws_type.add_service, [e.handle for e in services])] if services \
            else []
        self._cold_due = 0.0  # the first wait after a build includes them
        self._by_pointer = {kind: {e.handle.pointer: e for e in group} for kind, group in (
            ("timer", timers), ("subscription", subs), ("guard_condition", guards),
            ("client", clients), ("service", services)) if group}
        self._own_pointers = {gc.handle.pointer for gc in own_guards}

    # -- spinning -----------------------------------------------------------------------------
    def spin_once(self, timeout_sec: Optional[float] = None) -> None:
        """Wait up to timeout_sec (None: until something is ready, or the services and waitables
        are due, see the module docstring) and run every callback that is ready, in the order
        timers, subscriptions, guard conditions, clients, services, waitables."""
        if self._is_shutdown:
            return
        if self._wait_set is None or self._stale:
            self._build()
        ws = self._wait_set
        waitables = self._waitables
        ws.clear_entities()
        for add, handles in self._adds:
            for h in handles:
                add(ws, h)
        now = time.monotonic()
        cold = now >= self._cold_due  # always with a period of 0: now >= the last now
        if cold:  # services and waitables: see the module docstring
            for add, handles in self._cold_adds:
                for h in handles:
                    add(ws, h)
            for w in waitables:
                w.add_to_wait_set(ws)
            self._cold_due = now + self._cold_period
        else:
            waitables = ()
        if self._batch_period > 0 and timeout_sec != 0:  # a poll does not wait
            rest = self._last_wake + self._batch_period - now
            if rest > 0:
                time.sleep(rest)  # let messages gather: one wake-up takes them all
        timeout = -1.0 if timeout_sec is None or timeout_sec < 0 else float(timeout_sec)
        if not cold and (self._cold_adds or self._waitables):
            cap = max(0.0, self._cold_due - time.monotonic())
            timeout = cap if timeout < 0 else min(timeout, cap)
        ws.wait(-1 if timeout < 0 else int(timeout * 1e9))
        self._last_wake = time.monotonic()
        if self._is_shutdown:
            return
        by_pointer = self._by_pointer
        guards_ready = ws.get_ready_entities("guard_condition")
        live = None
        if guards_ready and not self._own_pointers.isdisjoint(guards_ready):
            # the context's shutdown and SIGINT trigger these guards (rclpy's Executor wakes
            # itself on shutdown), so a shut down context is noticed here
            if not self._context.ok():
                raise ExternalShutdownException()
            if self._guard.handle.pointer in guards_ready:
                # entities or nodes changed: rebuild before the next wait, skip what is gone
                # (the old wait set is destroyed then, while its handles are still held)
                self._stale = True
                live = {id(e) for node in self.get_nodes() for group in (
                    node.subscriptions, node.timers, node.clients, node.services, node.guards,
                    node.waitables) for e in group}
        ready_waitables = [w for w in waitables if w.is_ready(ws)] if waitables else ()
        if live is not None:
            ready_waitables = [w for w in ready_waitables if id(w) in live]
        for kind in by_pointer:
            if kind == "service" and not cold:
                continue
            ready = ws.get_ready_entities(kind) if kind != "guard_condition" else guards_ready
            if not ready:
                continue
            entities = by_pointer[kind]
            for pointer in ready:
                entity = entities.get(pointer)
                if entity is None or (live is not None and id(entity) not in live):
                    continue
                self._execute(kind, entity)
        for w in ready_waitables:
            _finish(w.execute(w.take_data()))
        if self._tasks:
            self._run_tasks()

    def _execute(self, kind: str, entity) -> None:
        """Take the ready entity's work and run its callback."""
        if kind == "subscription":
            sub = entity
            # batching: everything queued (bounded, so no subscription starves the rest)
            for _ in range(_BATCH_TAKES if self._batch_period > 0 else 1):
                msg_info = sub.handle.take_message(sub.msg_type, sub.raw)
                if msg_info is None:
                    break
                if sub._callback_type is Subscription.CallbackType.MessageOnly:
                    _run(sub.callback, msg_info[0])
                else:
                    _run(sub.callback, *msg_info)
        elif kind == "timer":
            if entity.handle.is_timer_ready():
                entity.handle.call_timer()
                _run(entity.callback)
        elif kind == "guard_condition":
            if entity.callback is not None:
                _run(entity.callback)
        elif kind == "client":
            header, response = entity.handle.take_response(entity.srv_type.Response)
            if header is not None:
                try:
                    future = entity.get_pending_request(header.request_id.sequence_number)
                except KeyError:
                    return  # the request was cancelled
                future._set_executor(self)
                future.set_result(response)
        else:  # service: every queued request (it is in the wait set once per cold period)
            for _ in range(_BATCH_TAKES):
                request, header = entity.handle.service_take_request(entity.srv_type.Request)
                if header is None:
                    break
                entity.send_response(entity.callback(request, entity.srv_type.Response()),
                                     header)

    def _run_tasks(self) -> None:
        """Tasks queued with create_task (rclpy queues one per client response)."""
        with self._tasks_lock:
            tasks = list(self._tasks)
        for task, _, _ in tasks:
            if not task.executing() and not task.done():
                task()
        with self._tasks_lock:
            self._tasks = [t for t in self._tasks if not t[0].done()]

    def spin_once_until_future_complete(self, future, timeout_sec: Optional[float] = None
                                        ) -> None:
        self.spin_once(timeout_sec)

    def spin(self) -> None:
        while self._context.ok() and not self._is_shutdown:
            self.spin_once()

    def shutdown(self, timeout_sec: Optional[float] = None) -> bool:
        """Call it from the spinning thread (as run_node does) or after spinning stopped: the
        handles held for the wait set are released here."""
        self._release()
        return super().shutdown(timeout_sec)


_BATCH_TAKES = 1000  # per subscription and wake-up when batching, per service and cold wake-up


def _run(callback, *args) -> None:
    result = callback(*args)
    if result is not None and inspect.iscoroutine(result):  # plain callbacks return None
        _finish(result)


def _finish(coro) -> None:
    """Run a coroutine that completes without suspending (rclpy's waitables' `execute`)."""
    try:
        coro.send(None)
    except StopIteration:
        return
    coro.close()
    raise RuntimeError("LeanExecutor runs plain callbacks only; use SSRL_EXECUTOR=single for "
                       "callbacks that await")


"""The LCM bus as both ends of the deploy path read it (hardware/README.md, "Timing"): opening a
URL (one that LCM cannot use is a one-line error), every message of a channel in the order it
arrived (Inbox), and the clocks the guards judge freshness on.

LCM itself neither raises for an unknown provider, a bad address or a bad option value (it prints
a line on stderr and hands back a bus that never delivers) nor counts what it delivers. A
DrakeLcm subscription over udpm holds one message between two HandleSubscriptions calls and
discards the others (the newer ones: measured, tests/test_hardware_bus.py), which pydrake gives
no way to change; so does every LcmSubscriberSystem. The guards need each message once, in
order, so that every one is counted and none is taken for fresher than it is: an Inbox reads its
channel through an LCM instance of its own with a deep queue (over memq://, where DrakeLcm
delivers every message, through the DrakeLcm itself).
"""

from __future__ import annotations

import collections
import contextlib
import os
import re
import tempfile
import time

from pinch_drake.output import UserError

URL_FORMS = ("udpm://GROUP:PORT?ttl=0 (GROUP a multicast address, 224.0.0.0-239.255.255.255)",
             "memq:// (this process only)", "file://PATH?mode=r|w (an LCM log)")


@contextlib.contextmanager
def _captured_stderr(lines: list):
    """Collects what C code writes on file descriptor 2 meanwhile (LCM's complaints) into
    ``lines`` instead of the terminal."""
    with tempfile.TemporaryFile(mode="w+b") as sink:
        saved = os.dup(2)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            lines += sink.read().decode(errors="replace").strip().splitlines()


def open_lcm(url: str, option: str = "--lcm-url"):
    """A DrakeLcm on ``url``. Raises UserError naming ``option``, LCM's complaint and the forms
    that would be valid when LCM cannot use the URL (anything LCM reports while opening it, a
    warning included: LCM goes on with a bus that does not work as asked)."""
    from pydrake.lcm import DrakeLcm

    complaints: list[str] = []
    try:
        with _captured_stderr(complaints):
            lcm = DrakeLcm(url)
    except RuntimeError as e:
        complaints.insert(0, str(e).strip().splitlines()[0])
    if complaints:
        complaint = complaints[0].strip().split(" -- ")[-1]  # less the C source location
        raise UserError(f"{option} {url}: LCM cannot use it ({complaint}); valid: "
                        f"{'; '.join(URL_FORMS)}")
    return lcm


class Inbox:
    """Every message (raw bytes) of one LCM channel, in arrival order, kept until its reader has
    read it.

    Subscribes on construction: over memq:// on ``lcm`` itself (the DrakeLcm, which delivers
    every message there, when the diagram's LcmInterfaceSystem or a caller handles
    subscriptions); over any other URL through an ``lcm.LCM`` of its own on the same URL, with a
    queue of ``capacity`` messages, which ``poll()`` drains (``since`` polls first).
    Messages are numbered from 0 in arrival order; ``since(i)`` returns those from number i on
    and forgets the ones before i (the reader has committed to them). At most ``capacity`` are
    kept: beyond it the oldest are dropped, and ``since`` says how many of those its reader
    never saw, so that the reader's counts still add up to the messages that arrived.
    """

    def __init__(self, lcm, channel: str, capacity: int = 10_000):
        self.channel = channel
        self._messages: collections.deque[bytes] = collections.deque()
        self._first = 0  # the number of self._messages[0]
        self._capacity = capacity
        url = lcm.get_lcm_url()
        if url.startswith("memq://"):
            self._own = None
            lcm.Subscribe(channel, self._append)
        else:
            import lcm as lcm_module

            self._own = lcm_module.LCM(url)
            subscription = self._own.subscribe(f"^{re.escape(channel)}$",
                                               lambda _, data: self._append(data))
            subscription.set_queue_capacity(capacity)

    def _append(self, data: bytes) -> None:
        self._messages.append(data)
        if len(self._messages) > self._capacity:
            self._messages.popleft()
            self._first += 1

    def poll(self) -> None:
        """Takes in what has arrived (a no-op over memq://, where the DrakeLcm delivers)."""
        if self._own is not None:
            while self._own.handle_timeout(0) > 0:
                pass

    def fileno(self) -> int | None:
        """The socket to wait on for messages (None over memq://)."""
        return None if self._own is None else self._own.fileno()

    @property
    def end(self) -> int:
        """The number the next message will get (= messages arrived so far)."""
        return self._first + len(self._messages)

    def since(self, index: int) -> tuple[int, list[bytes]]:
        """Polls, then: (how many of the messages from ``index`` on were dropped unread, the
        messages still kept from ``index`` on, oldest first); the ones before ``index`` are
        forgotten."""
        self.poll()
        while self._first < index and self._messages:
            self._messages.popleft()
            self._first += 1
        lost = max(self._first - index, 0)
        start = max(index - self._first, 0)
        if start == 0:
            return lost, list(self._messages)
        return lost, [self._messages[k] for k in range(start, len(self._messages))]


class MonotonicClock:
    """Hand seconds on CLOCK_MONOTONIC: time.monotonic() x ``rate`` (``--real-time-rate``), so
    that every limit, given in hand seconds, holds at any rate. Wall time, not the diagram's:
    a loop that falls behind does not slow this clock down."""

    def __init__(self, rate: float = 1.0):
        self.rate = rate

    def now(self) -> float:
        return time.monotonic() * self.rate


class ManualClock:
    """A clock its owner sets (``t`` [s]): lock-step runs, where a test decides what time it is,
    and may stall one side while the other goes on."""

    def __init__(self, t: float = 0.0):
        self.t = t

    def now(self) -> float:
        return self.t

"""One MAVLink connection (pymavlink), a clock that may run faster than real time, and a faulty network.

pymavlink is the MAVLink reference implementation's Python binding (ArduPilot's, generated from the message
definitions): it speaks the wire protocol directly over UDP, with no server process in between — what both ends
here need, since the simulated vehicle must produce the raw messages. MAVSDK (``mavsdk`` ≥ 4, the C++ library
through a native Python binding) exposes PX4's offboard API instead; the tests fly ``piezonav sitl`` with it as the
third-party client that checks the vehicle behaves as PX4 does (``tests/deploy/test_mavsdk.py``).

Connection strings are pymavlink's: ``udp:HOST:PORT`` (or ``udpin:``) listens where a vehicle sends its telemetry
— what a companion computer or ground station does, and what ``piezonav fly`` uses — and ``udpout:HOST:PORT`` sends
to a listener and takes its replies, what an autopilot does (``piezonav sitl``); ``DEVICE,BAUD`` is a serial port
(a Pixhawk's TELEM port on a Raspberry Pi).

Every time here is simulated time [s] from :class:`Clock`: ``time_scale`` × wall time, so a test can fly a 25 s
episode in a few wall seconds, and the impairments scale with it — or from :class:`StepClock`, the time a lockstep
vehicle has stepped to (``piezonav sitl --lockstep``); a receive's timeout is a wall duration then.

An autopilot's link (``peers=True``, what ``piezonav sitl`` opens) sends every message to its ``udpout`` address
*and* to every address that has sent to it, as PX4's UDP links answer a ground station beside the offboard
computer; ``listen_port`` fixes the port it sends from and listens on (PX4 SITL: 14580), else the system picks one.
"""

from __future__ import annotations

import heapq
import itertools
import math
import os
import socket
import time
from dataclasses import dataclass

import numpy as np

from piezonav.validation import require_range


class Clock:
    """Simulated seconds since creation: ``time_scale`` × the wall time (1 = real time)."""

    def __init__(self, time_scale: float = 1.0):
        require_range("time_scale", time_scale, 1e-3, 1000.0)
        self.time_scale = float(time_scale)
        self._t0 = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._t0) * self.time_scale

    def wall(self, sim_s: float) -> float:
        """A simulated duration in wall seconds."""
        return max(sim_s, 0.0) / self.time_scale


class StepClock:
    """Simulated seconds that advance only when the lockstep loop sets :attr:`t` (one env step at a time); a
    simulated duration is waited as that many wall seconds."""

    time_scale = 1.0

    def __init__(self):
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def wall(self, sim_s: float) -> float:
        return max(sim_s, 0.0)


@dataclass(frozen=True)
class Impairment:
    """What the network does to each message, in each direction: a delay of ``latency_s`` plus a uniform jitter in
    [−jitter_s, +jitter_s] (never below zero), and a loss with probability ``loss``."""

    latency_s: float = 0.0
    jitter_s: float = 0.0
    loss: float = 0.0

    def __post_init__(self):
        require_range("latency_s", self.latency_s, 0.0, 10.0)
        require_range("jitter_s", self.jitter_s, 0.0, 10.0)
        require_range("loss", self.loss, 0.0, 1.0)

    @property
    def active(self) -> bool:
        return self.latency_s > 0 or self.jitter_s > 0 or self.loss > 0


class Link:
    """A pymavlink connection with a sender identity, an optional :class:`Impairment` on both directions (messages
    held in a queue until their time, or dropped) and byte counters."""

    def __init__(self, connect: str, clock: Clock, source_system: int, source_component: int,
                 impairment: Impairment | None = None, seed: int = 0, peers: bool = False,
                 listen_port: int | None = None):
        os.environ.setdefault("MAVLINK20", "1")           # MAVLink 2: the extension fields (sensor quaternions)
        from pymavlink import mavutil

        device, baud = parse_connect(connect)
        try:
            self.conn = mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                                   source_component=source_component, dialect="common")
        except OSError as exc:
            raise ValueError(f"connect = {connect!r}: {exc.strerror or exc}") from exc
        self.mav = self.conn.mav
        self.peers: list = []
        if peers:
            self._serve_peers(connect, listen_port)
        self.clock = clock
        self.impairment = impairment or Impairment()
        self._rng = np.random.default_rng(seed)
        self._outgoing: list = []
        self._incoming: list = []
        self._order = itertools.count()
        self.bytes_sent = 0
        self.bytes_received = 0

    def _serve_peers(self, connect: str, listen_port: int | None) -> None:
        """Send to the ``udpout`` address and to every sender heard (``self.peers``), from ``listen_port``."""
        if not connect.startswith("udpout:"):
            raise ValueError(f"connect = {connect!r}: peers need a udpout:HOST:PORT link")
        sock, dest = self.conn.port, self.conn.destination_addr
        if listen_port is not None:
            try:
                sock.bind(("0.0.0.0", listen_port))
            except OSError as exc:
                raise ValueError(f"listen_port = {listen_port}: {exc.strerror or exc}") from exc
        self.peers.append((socket.gethostbyname(dest[0]), dest[1]))

        def recv(n=None):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return ""
            if addr not in self.peers:
                self.peers.append(addr)
            return data

        def write(buf):
            for addr in self.peers:
                try:
                    sock.sendto(buf, addr)
                except OSError:                             # one peer gone (unreachable) must not starve the rest
                    pass

        self.conn.recv, self.conn.write = recv, write

    def _delay(self) -> float | None:
        """This message's delay [s], or None when it is lost."""
        imp = self.impairment
        if imp.loss and self._rng.random() < imp.loss:
            return None
        return max(imp.latency_s + imp.jitter_s * (2.0 * self._rng.random() - 1.0), 0.0)

    def _hold(self, queue: list, msg) -> None:
        """Queue ``msg`` until its delay has passed, or drop it (the impairment decides)."""
        delay = self._delay()
        if delay is not None:
            heapq.heappush(queue, (self.clock.now() + delay, next(self._order), msg))

    def send(self, msg) -> None:
        """Send a message built with ``link.mav.<name>_encode(...)`` (held back or dropped by the impairment)."""
        if self.impairment.active:
            self._hold(self._outgoing, msg)
        else:
            self._write(msg)

    def _write(self, msg) -> None:
        try:
            self.mav.send(msg)
            self.bytes_sent += len(msg.get_msgbuf())
        except OSError:                                     # nobody listening yet (connection refused): UDP drops it
            pass

    def flush(self) -> None:
        """Send what the impairment held back and is now due."""
        now = self.clock.now()
        while self._outgoing and self._outgoing[0][0] <= now:
            self._write(heapq.heappop(self._outgoing)[2])

    def receive(self, timeout_s: float) -> list:
        """Messages due within ``timeout_s`` simulated seconds (waits at most that long for the first one)."""
        deadline = time.monotonic() + self.clock.wall(timeout_s)
        while True:
            self.flush()
            out = self._due()
            for msg in self._read():
                if self.impairment.active:
                    self._hold(self._incoming, msg)
                else:
                    out.append(msg)
            out += self._due()
            wall_left = deadline - time.monotonic()
            if out or wall_left <= 0:
                return out
            now = self.clock.now()
            waits = [wall_left, *(self.clock.wall(q[0][0] - now) for q in (self._incoming, self._outgoing) if q)]
            self.conn.select(max(min(waits), 1e-4))

    def _read(self) -> list:
        msgs = []
        while True:
            try:
                msg = self.conn.recv_msg()
            except (OSError, ValueError):
                return msgs
            if msg is None:
                return msgs
            if msg.get_type() != "BAD_DATA":
                self.bytes_received += len(msg.get_msgbuf())
                msgs.append(msg)

    def _due(self) -> list:
        now, out = self.clock.now(), []
        while self._incoming and self._incoming[0][0] <= now:
            out.append(heapq.heappop(self._incoming)[2])
        return out

    def close(self) -> None:
        self.conn.close()


def parse_connect(connect: str) -> tuple[str, int]:
    """``(device, baud)`` of a connection string: ``udp:``/``udpin:``/``udpout:``/``tcp:HOST:PORT`` (baud unused)
    or a serial port ``DEVICE,BAUD`` (e.g. ``/dev/serial0,921600``)."""
    scheme, _, rest = (connect or "").partition(":")
    if scheme in ("udp", "udpin", "udpout", "tcp") and rest.count(":") == 1:
        host, port = rest.split(":")
        if host and port.isdigit() and 1 <= int(port) <= 65535:
            return connect, 115200
    device, _, baud = (connect or "").partition(",")
    if device.startswith("/dev/") and baud.isdigit():
        return device, int(baud)
    raise ValueError(f"connect = {connect!r} is invalid; allowed: udp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT, "
                     f"tcp:HOST:PORT or a serial port DEVICE,BAUD")


def time_boot_ms(sim_s: float) -> int:
    """A MAVLink ``time_boot_ms`` field from simulated seconds."""
    return int(math.floor(sim_s * 1e3)) & 0xFFFFFFFF

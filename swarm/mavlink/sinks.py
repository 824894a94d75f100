"""Where packets go: a .tlog file, or live UDP to PX4 SITL-style ports (loopback unless allowed)."""

from __future__ import annotations

import ipaddress
import os
import selectors
import socket
import struct
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .streams import Packet
    from .vehicle import LiveVehicles

OFFBOARD_BASE_PORT = 14540  # PX4 SITL instance i: offboard API endpoint on UDP 14540 + i
GROUND_STATION_PORT = 14550  # QGroundControl listens here
_TLOG_TIMESTAMP = struct.Struct(">Q")  # 8-byte big-endian microseconds since the Unix epoch, before each packet


class SinkError(ValueError):
    """A destination that cannot, or may not, be written to."""


@dataclass
class Tally:
    """Packets and bytes written, per (system, component), and the span of simulated time covered."""

    packets: Counter = field(default_factory=Counter)
    bytes: Counter = field(default_factory=Counter)
    first_us: int | None = None
    last_us: int | None = None

    def add(self, packet: Packet) -> None:
        source = (packet.system, packet.component)
        self.packets[source] += 1
        self.bytes[source] += len(packet.data)
        if self.first_us is None:
            self.first_us = packet.time_us
        self.last_us = packet.time_us

    @property
    def total_packets(self) -> int:
        return sum(self.packets.values())

    @property
    def total_bytes(self) -> int:
        return sum(self.bytes.values())

    def merge(self, other: Tally) -> None:
        self.packets.update(other.packets)
        self.bytes.update(other.bytes)
        if other.first_us is not None and (self.first_us is None or other.first_us < self.first_us):
            self.first_us = other.first_us
        if other.last_us is not None and (self.last_us is None or other.last_us > self.last_us):
            self.last_us = other.last_us


def write_tlog(path: str | os.PathLike, packets: Iterable[Packet], epoch_us: int) -> Tally:
    """Write packets as a .tlog (timestamp, packet, timestamp, packet, ...), as QGroundControl and MAVProxy log."""
    tally = Tally()
    chunks: list[bytes] = []
    for packet in packets:
        chunks.append(_TLOG_TIMESTAMP.pack(epoch_us + packet.time_us))
        chunks.append(packet.data)
        tally.add(packet)
    directory = os.path.dirname(os.fspath(path))
    if directory:
        os.makedirs(directory, exist_ok=True)
    with open(path, "wb") as tlog:
        tlog.write(b"".join(chunks))
    return tally


def is_loopback(host: str) -> bool:
    """True for 'localhost' and loopback IP literals; other names are not resolved (no DNS for a safety check)."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class UdpTarget:
    """Vehicle with index i goes to (host, base_port + i); every vehicle also to (host, ground_station_port) unless 0."""

    host: str = "127.0.0.1"
    base_port: int = OFFBOARD_BASE_PORT
    ground_station_port: int = GROUND_STATION_PORT
    allow_remote: bool = False

    def check(self, systems: Iterable[int]) -> UdpTarget:
        if not self.allow_remote and not is_loopback(self.host):
            raise SinkError(f"refusing to send MAVLink to non-loopback host {self.host!r} ; pass --allow-remote to allow it")
        vehicle_ports = {self.vehicle_port(system) for system in systems}
        for port in vehicle_ports | ({self.ground_station_port} if self.ground_station_port else set()):
            if not 0 < port < 65536:
                raise SinkError(f"UDP port {port} is out of range 1..65535")
        if self.ground_station_port in vehicle_ports:
            raise SinkError(f"ground station port {self.ground_station_port} collides with a vehicle port "
                            f"{min(vehicle_ports)}..{max(vehicle_ports)}; choose another base or ground station port")
        return self

    def vehicle_port(self, system: int) -> int:
        return self.base_port + system - 1  # system id = vehicle index + 1

    def destinations(self, system: int) -> list[int]:
        ports = [self.vehicle_port(system)]
        if self.ground_station_port:
            ports.append(self.ground_station_port)
        return ports


def send_udp(
    packets: Iterable[Packet],
    target: UdpTarget,
    speed: float | None = None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    vehicles: LiveVehicles | None = None,
) -> Tally:
    """Send each packet as one datagram; speed None = as fast as possible, 1.0 = real time, 10 = ten times faster.

    With `vehicles`, each vehicle sends from a socket of its own, as a PX4 instance does, and answers what
    arrives there (mission download, commands, parameters) between packets: reading never blocks the stream,
    and waiting for a packet's due time is spent answering.
    """
    if speed is not None and not speed > 0:
        raise SinkError(f"speed must be positive, got {speed}")
    target.check(())  # the host first: nothing is opened, resolved or sent for a refused address
    host = target.host if is_loopback(target.host) or not target.allow_remote else socket.gethostbyname(target.host)
    if host.lower() == "localhost":
        host = "127.0.0.1"
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    tally = Tally()
    checked: set[int] = set()
    started = clock()
    first_us: int | None = None
    with _Link(family, host, vehicles) as link:
        for packet in packets:
            if packet.system not in checked:
                target.check([packet.system])
                checked.add(packet.system)
            if speed is not None:
                first_us = packet.time_us if first_us is None else first_us
                due = started + (packet.time_us - first_us) / 1e6 / speed
                delay = due - clock()
                if delay > 0:
                    link.wait(delay, packet.time_us, tally) if vehicles is not None else sleep(delay)
            if vehicles is not None:
                link.wait(0, packet.time_us, tally)
            for port in target.destinations(packet.system):
                link.send(packet.system, packet.data, (host, port))
            tally.add(packet)
    return tally


class _Link:
    """The sending sockets: one shared (no vehicles to answer for) or one per vehicle, polled for requests."""

    def __init__(self, family: int, host: str, vehicles: LiveVehicles | None):
        self.family, self.host, self.vehicles = family, host, vehicles
        self.sockets: dict[int | None, socket.socket] = {}
        self.selector = selectors.DefaultSelector()

    def __enter__(self) -> _Link:
        return self

    def __exit__(self, *exc) -> None:
        self.selector.close()
        for sock in self.sockets.values():
            sock.close()

    def _socket(self, system: int) -> socket.socket:
        key = system if self.vehicles is not None else None
        sock = self.sockets.get(key)
        if sock is None:
            sock = socket.socket(self.family, socket.SOCK_DGRAM)
            if self.vehicles is not None:
                # Bound where replies can reach it: loopback for a loopback target, any address for a remote one.
                sock.bind((self.host if is_loopback(self.host) else ("::" if self.family == socket.AF_INET6 else "0.0.0.0"), 0))
                sock.setblocking(False)
                self.selector.register(sock, selectors.EVENT_READ, system)
            self.sockets[key] = sock
        return sock

    def send(self, system: int, data: bytes, address: tuple) -> None:
        try:
            self._socket(system).sendto(data, address)
        except ConnectionRefusedError:  # nobody listening yet on loopback: UDP is fire-and-forget
            pass

    def wait(self, timeout_s: float, now_us: int, tally: Tally) -> None:
        """Answer every request that arrives within timeout_s (0: only those already waiting)."""
        if not self.sockets:
            if timeout_s > 0:
                time.sleep(timeout_s)
            return
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = max(0.0, deadline - time.monotonic())
            ready = self.selector.select(remaining)
            for key, _events in ready:
                self._drain(key.fileobj, key.data, now_us, tally)
            if remaining <= 0:
                return

    def _drain(self, sock: socket.socket, system: int, now_us: int, tally: Tally) -> None:
        responder = self.vehicles.responders.get(system)
        while True:
            try:
                datagram, sender = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # an ICMP error for an earlier datagram: nothing to read
                continue
            if responder is None:
                continue
            for answer in responder.handle(datagram, now_us):
                try:
                    sock.sendto(answer.data, sender)
                except OSError:
                    pass
                tally.add(answer)

"""Thin I/O edges: UDP (PX4 SITL style), TCP server (ArduPilot SITL style), memory.

A :class:`Link` is one conversation (channel + stream table) of one vehicle;
transports only move bytes and hand them to ``vehicle.ingest(link, data)``.
"""
from __future__ import annotations

import asyncio
import logging

from sitl_bridge.channel import MavlinkChannel
from sitl_bridge.telemetry import StreamTable

log = logging.getLogger("sitl_bridge.transport")
TCP_WRITE_BUFFER_LIMIT = 1 << 20


class Link:
    """One MAVLink conversation: encoder/parser, stream rates, byte sink."""

    def __init__(self, kind: str, sysid: int, stream_hz: dict[int, float], now_s: float):
        self.kind = kind
        self.channel = MavlinkChannel(sysid)
        self.streams = StreamTable(stream_hz, now_s)
        self.handled_this_frame = 0
        self.tx_dropped = 0
        self.closed = False
        self.severed = False   # fault injection: the radio is cut both ways

    def sever(self, severed: bool = True) -> None:
        """Cut (or restore) the link in both directions, as a lost telemetry radio."""
        self.severed = severed   # flush() still drains the encoder, so nothing queues up

    def send(self, msg) -> None:
        self.channel.encode(msg)

    def flush(self) -> None:
        raise NotImplementedError


class UdpLink(Link, asyncio.DatagramProtocol):
    """Sends to the configured remote until a peer talks MAVLink, then to that peer
    (as PX4); datagrams without a single valid message do not redirect telemetry."""

    def __init__(self, vehicle, remote, now_s):
        Link.__init__(self, "udp", vehicle.sysid, vehicle.flavour.default_stream_hz, now_s)
        self.vehicle = vehicle
        self.remote = remote
        self.transport: asyncio.DatagramTransport | None = None

    def connection_made(self, transport):
        self.transport = transport

    def datagram_received(self, data, addr):
        if self.vehicle.ingest(self, data) and addr != self.remote:
            self.remote = addr

    def error_received(self, exc):   # ICMP port unreachable while nobody listens: normal
        pass

    def flush(self):
        if not self.channel.has_pending():
            return
        grams = self.channel.take_datagrams()
        if self.transport is None or self.remote is None or self.closed or self.severed:
            return
        for g in grams:
            try:
                self.transport.sendto(g, self.remote)
            except OSError:
                self.tx_dropped += 1


class TcpLink(Link):
    def __init__(self, vehicle, writer: asyncio.StreamWriter, now_s):
        super().__init__("tcp", vehicle.sysid, vehicle.flavour.default_stream_hz, now_s)
        self.writer = writer

    def flush(self):
        if not self.channel.has_pending():
            return
        data = self.channel.take_stream()
        if self.closed or self.severed or self.writer.is_closing():
            return
        if self.writer.transport.get_write_buffer_size() > TCP_WRITE_BUFFER_LIMIT:
            self.tx_dropped += 1   # slow reader: drop rather than grow without bound
            return
        self.writer.write(data)


class MemoryLink(Link):
    """In-process link for deterministic tests: bytes in, bytes collected out."""

    def __init__(self, vehicle, now_s):
        super().__init__("memory", vehicle.sysid, vehicle.flavour.default_stream_hz, now_s)
        self.vehicle = vehicle
        self.received = bytearray()

    def to_vehicle(self, data: bytes) -> None:
        self.vehicle.ingest(self, data)

    def flush(self):
        if self.channel.has_pending():
            self.received += self.channel.take_stream()

    def drain(self) -> bytes:
        out = bytes(self.received)
        self.received.clear()
        return out


async def open_udp(vehicle, local, remote, now_s) -> UdpLink:
    loop = asyncio.get_running_loop()
    link = UdpLink(vehicle, remote, now_s)
    await loop.create_datagram_endpoint(lambda: link, local_addr=local)
    return link


async def serve_tcp(vehicle, listen, now_fn) -> asyncio.base_events.Server:
    async def on_client(reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        link = TcpLink(vehicle, writer, now_fn())
        vehicle.add_link(link)
        try:
            while True:
                data = await reader.read(65536)
                if not data:
                    break
                vehicle.ingest(link, data)
        except (ConnectionError, OSError):
            pass
        finally:
            link.closed = True
            vehicle.remove_link(link)
            writer.close()

    return await asyncio.start_server(on_client, listen[0], listen[1])

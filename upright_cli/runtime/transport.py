"""The robot interface's transport: ZeroMQ over TCP, one port (docs/design.md §Runtime).

The server binds a ROUTER socket at ``tcp://HOST:PORT``; a controller connects a DEALER to it.
ROUTER knows every peer by its connection, so the server can tell the active controller from
a second one, and sends its states to the active one only. Loopback (127.0.0.0/8, ::1,
``localhost``) is the default; any other address needs CURVE authentication
(:mod:`upright_cli.runtime.keys`): the server refuses to bind it without keys, and a peer
whose key it does not know never gets past the handshake.

Send queues are short (:data:`QUEUE`): a message that cannot go out at once is dropped, never
delivered late — a stale state or command is worth less than none.
"""

from __future__ import annotations

import ipaddress
import socket
import threading
from typing import NamedTuple

from ..errors import UprightError

#: The default address of both sides.
DEFAULT_ADDRESS = "127.0.0.1:5599"
#: Messages a socket queues per peer before it drops.
QUEUE = 64


class Address(NamedTuple):
    host: str
    port: int

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"tcp://{host}:{self.port}"

    @property
    def loopback(self) -> bool:
        if self.host == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"


def parse_address(text: str) -> Address:
    """``HOST:PORT`` (``[v6]:PORT`` for IPv6) into an :class:`Address`; raises UprightError."""
    text = str(text).strip()
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UprightError(f"option 'address': expected HOST:PORT with a port in 1..65535 (got {text!r})")
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            try:
                host = socket.gethostbyname(host)
            except OSError:
                raise UprightError(f"option 'address': cannot resolve host {host!r}") from None
    return Address(host, int(port))


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on ``host`` that nothing listens on now."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def _context():
    import zmq

    return zmq.Context.instance()


def _common(sock) -> None:
    import zmq

    sock.setsockopt(zmq.LINGER, 0)
    sock.setsockopt(zmq.SNDHWM, QUEUE)
    sock.setsockopt(zmq.RCVHWM, 4 * QUEUE)


class ZapHandler:
    """The server's ZeroMQ authentication handler (ZAP, RFC 27): a CURVE peer whose public key
    is in ``allowed`` passes, any other is refused and counted (``refused``)."""

    ENDPOINT = "inproc://zeromq.zap.01"

    def __init__(self, ctx, allowed: set[bytes]):
        import zmq

        self.allowed, self.refused, self.accepted = allowed, 0, 0
        self._sock = ctx.socket(zmq.REP)
        self._sock.setsockopt(zmq.LINGER, 0)
        self._sock.bind(self.ENDPOINT)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, name="upright-zap", daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        import zmq
        import zmq.utils.z85

        while not self._stop.is_set():
            if not self._sock.poll(100):
                continue
            try:
                frames = self._sock.recv_multipart()
            except zmq.ZMQError:
                return
            version, request_id, _domain, _address, _identity, mechanism = frames[:6]
            key = zmq.utils.z85.encode(frames[6]) if mechanism == b"CURVE" and len(frames) > 6 else b""
            ok = key in self.allowed
            if ok:
                self.accepted += 1
            else:
                self.refused += 1
            self._sock.send_multipart([version, request_id, b"200" if ok else b"400",
                                       b"OK" if ok else b"unknown key", b"controller" if ok else b"", b""])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self._sock.close(0)


class ServerSocket:
    """The server's end: a ROUTER bound at ``address``, CURVE-secured when ``keys`` (a
    :class:`~upright_cli.runtime.keys.ServerKeys`) are given. Raises UprightError when the
    address is not loopback and no keys are given, or when it cannot bind."""

    def __init__(self, address: Address, keys=None):
        import zmq

        if not address.loopback and keys is None:
            raise UprightError(f"option 'address': {address} is not a loopback address, and a robot server on the "
                               "network must authenticate its controllers: give --keys DIR (made by `upright keys DIR`)")
        ctx = _context()
        self.zap = None
        self.sock = ctx.socket(zmq.ROUTER)
        _common(self.sock)
        self.sock.setsockopt(zmq.ROUTER_HANDOVER, 0)
        if keys is not None:
            self.zap = ZapHandler(ctx, set(keys.allowed))
            self.sock.curve_server = True
            self.sock.curve_publickey, self.sock.curve_secretkey = keys.public, keys.secret
        if ":" in address.host:
            self.sock.setsockopt(zmq.IPV6, 1)
        try:
            self.sock.bind(address.url)
        except zmq.ZMQError as exc:
            self.close()
            raise UprightError(f"option 'address': cannot listen on {address}: {exc.strerror} "
                               "(another robot server there? choose another --address)") from None
        self.address = address

    def poll(self, timeout_ms: float) -> bool:
        return bool(self.sock.poll(max(0, int(timeout_ms))))

    def receive(self) -> tuple[bytes, bytes] | None:
        """(peer, frame) of the next message waiting, None when there is none. A message of
        more or fewer than one frame yields its first frame joined (and fails to decode)."""
        import zmq

        if not self.sock.getsockopt(zmq.EVENTS) & zmq.POLLIN:  # cheaper than a raised zmq.Again
            return None
        try:
            parts = self.sock.recv_multipart(zmq.NOBLOCK)
        except zmq.Again:
            return None
        return parts[0], b"".join(parts[1:])

    def send(self, peer: bytes, frame: bytes) -> None:
        import zmq

        try:
            self.sock.send_multipart([peer, frame], zmq.NOBLOCK)
        except zmq.ZMQError:  # queue full or peer gone: dropped, never delivered late
            pass

    def close(self) -> None:
        self.sock.close(0)
        if self.zap is not None:
            self.zap.close()


class ControllerSocket:
    """The controller's end: a DEALER connected to the server at ``address`` (with ``keys``, a
    :class:`~upright_cli.runtime.keys.ControllerKeys`, for a CURVE server)."""

    def __init__(self, address: Address, keys=None):
        import zmq

        self.sock = _context().socket(zmq.DEALER)
        _common(self.sock)
        if keys is not None:
            self.sock.curve_serverkey = keys.server_public
            self.sock.curve_publickey, self.sock.curve_secretkey = keys.public, keys.secret
        if ":" in address.host:
            self.sock.setsockopt(zmq.IPV6, 1)
        self.sock.connect(address.url)
        self.address = address

    def poll(self, timeout_ms: float) -> bool:
        return bool(self.sock.poll(max(0, int(timeout_ms))))

    def receive(self) -> bytes | None:
        import zmq

        if not self.sock.getsockopt(zmq.EVENTS) & zmq.POLLIN:
            return None
        try:
            return b"".join(self.sock.recv_multipart(zmq.NOBLOCK))
        except zmq.Again:
            return None

    def send(self, frame: bytes) -> None:
        import zmq

        try:
            self.sock.send(frame, zmq.NOBLOCK)
        except zmq.ZMQError:
            pass

    def close(self) -> None:
        self.sock.close(0)

"""Serving the tuner's page: where it listens, which pages may drive it.

The page drives its session over a websocket, and the session writes files (in its
working folder, :mod:`hydroservo.app.workdir`). So:

- it listens on this machine only (127.0.0.1) unless an address is named explicitly;
  another address (``0.0.0.0`` or ``::``: every interface) is served with a warning, an
  empty one is refused;
- the websocket is opened only from the page as served: the origins allowed are the
  served host names with the port the server bound (with port 0 too), never ``*``; a page
  from any other origin (another site, another local port) is refused by Bokeh's origin
  check (``BOKEH_ALLOW_WS_ORIGIN``, which would replace the list, is refused);
- every response says the page may not be framed by another page (no clickjacking of
  its buttons).
"""

from __future__ import annotations

import contextlib
import errno
import ipaddress
import os
import socket
from collections.abc import Iterable

from tornado.web import OutputTransform

from hydroservo.app.model import Tuner
from hydroservo.errors import InputError

__all__ = ["serve", "listening_address", "allowed_origins", "check_port", "page_url", "LOOPBACK"]

LOOPBACK = "127.0.0.1"
EVERY_INTERFACE = ("0.0.0.0", "::")


def _ip(address: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(address.strip("[]"))
    except ValueError:
        return None


def _is_loopback(address: str) -> bool:
    """Whether ``address`` is this machine only: a loopback address, or a name whose
    every address is one (``localhost``)."""
    ip = _ip(address)
    if ip is not None:
        return ip.is_loopback
    try:
        found = socket.getaddrinfo(address, None)
    except (OSError, UnicodeError):
        return False
    return bool(found) and all(_ip(info[4][0]).is_loopback for info in found)


def listening_address(address: str, workdir: str = "the working folder") -> str | None:
    """Check the address the page is served on; the warning to print, if any.

    Parameters
    ----------
    address : str
        ``--address``: a loopback address or name (no warning), or another one named
        explicitly (``0.0.0.0``/``::`` every interface, or one interface's address).
    workdir : str
        The working folder, named in the warning.

    Returns
    -------
    str or None
        ``warning: ...`` for an address other machines can reach.

    Raises
    ------
    InputError
        An empty address (it would mean every interface without saying so).
    """
    if not address.strip():
        raise InputError(
            f"--address {address!r}: give an address: {LOOPBACK} (this machine only, the "
            "default), or name another explicitly (0.0.0.0: every interface)"
        )
    if _is_loopback(address):
        return None
    ip = _ip(address)
    where = (
        f"every interface ({address})"
        if address in EVERY_INTERFACE or (ip is not None and ip.is_unspecified)
        else address
    )
    return (
        f"warning: --address {address}: serving on {where}, not this machine only: anyone "
        f"who can reach it can open the page, change the design and read and write design "
        f"files and figures in {workdir}"
    )


def check_port(address: str, port: int) -> None:
    """Refuse a port that cannot be listened on (in use, or not a port) before serving.

    Raises
    ------
    InputError
        Not 0 (any free port) to 65535, or the address and port cannot be bound.
    """
    if not 0 <= port <= 65535:
        raise InputError(f"--port {port}: must be 0 (any free port) to 65535")
    ip = _ip(address)
    family = socket.AF_INET6 if ip is not None and ip.version == 6 else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as probe:
        try:
            probe.bind((address.strip("[]"), port))
        except OSError as exc:
            reason = "already in use" if exc.errno == errno.EADDRINUSE else exc.strerror
            raise InputError(f"--port {port} on {address}: {reason}") from None


def _host(name: str) -> str:
    """A host as it appears in an ``Origin`` header (an IPv6 address in brackets)."""
    ip = _ip(name)
    return f"[{ip}]" if ip is not None and ip.version == 6 else name.lower()


def allowed_origins(address: str, port: int) -> set[str]:
    """The ``host:port`` origins whose pages may open the websocket: the names the page
    is served as on ``address`` at the bound ``port``.

    A loopback address: ``localhost``, ``127.0.0.1`` (and the address itself). Another
    address: that address. Every interface: the loopback names, this machine's host
    names and their addresses.
    """
    hosts = {address}
    ip = _ip(address)
    if _is_loopback(address) or address in EVERY_INTERFACE or (ip and ip.is_unspecified):
        hosts |= {"localhost", LOOPBACK}
    if address in EVERY_INTERFACE or (ip is not None and ip.is_unspecified):
        names = {socket.gethostname(), socket.getfqdn()}
        hosts |= names
        for name in names:
            with contextlib.suppress(OSError):
                hosts |= {info[4][0] for info in socket.getaddrinfo(name, None)}
    hosts -= {"", "0.0.0.0", "::"}
    return {f"{_host(host)}:{port}" for host in hosts}


def page_url(address: str, port: int) -> str:
    """The page's address to open: on ``address`` (this machine's loopback address when
    it is every interface)."""
    ip = _ip(address)
    every = address in EVERY_INTERFACE or (ip is not None and ip.is_unspecified)
    return f"http://{LOOPBACK if every else _host(address)}:{port}/"


def _allow_only(server, origins: Iterable[str]) -> None:
    """Make ``origins`` the websocket's allow-list of a server not yet started.

    Bokeh builds the list when it binds (``localhost:PORT`` unless told otherwise) and
    checks every websocket's ``Origin`` against it (``WSHandler.check_origin``); the port
    is known only once bound, so the list is replaced here, before anything is served.
    """
    allowed = server._tornado.websocket_origins  # the set Bokeh checks against
    allowed.clear()
    allowed.update(origins)


class _NotFramed(OutputTransform):
    """Every response: no other page may show this one in a frame."""

    def transform_first_chunk(self, status_code, headers, chunk, finishing):
        headers["X-Frame-Options"] = "DENY"
        headers["Content-Security-Policy"] = "frame-ancestors 'none'"
        return status_code, headers, chunk


def serve(tuner: Tuner, port: int = 0, address: str = LOOPBACK, show: bool = True):
    """The server of the tuner's page, bound and not started: a fresh copy of ``tuner``
    for every browser session. Start it with ``server.start()``, then run its
    ``io_loop`` (``server.stop()`` ends it).

    Parameters
    ----------
    tuner : Tuner
        The start of every session (its set-up, design, bounds and working folder).
    port : int
        0: any free port (``server.port`` is the one bound).
    address : str
        The interface to listen on (default the local machine only; check another with
        :func:`listening_address`).
    show : bool
        Open the page in the browser once the loop runs.

    Returns
    -------
    panel.io.server.Server
        Its websocket accepts only :func:`allowed_origins` of the bound port.

    Raises
    ------
    InputError
        ``BOKEH_ALLOW_WS_ORIGIN`` is set (it would replace the origins allowed).
    """
    import panel as pn

    from hydroservo.app.page import TunerPage

    if os.environ.get("BOKEH_ALLOW_WS_ORIGIN"):
        raise InputError(
            "BOKEH_ALLOW_WS_ORIGIN is set: the tuner allows only its own page to drive it; unset it"
        )

    def session():
        page = TunerPage(tuner.copy(), connected=False)
        page.doc = pn.state.curdoc
        pn.state.onload(page.connected)
        return page.view

    server = pn.serve(
        {"/": session},
        port=port,
        address=address,
        show=False,
        threaded=False,
        start=False,
        title="hydroservo tune",
        verbose=False,
        transforms=[_NotFramed],
    )
    _allow_only(server, allowed_origins(address, server.port))
    if show:
        import webbrowser

        server.io_loop.add_callback(webbrowser.open, page_url(address, server.port))
    return server

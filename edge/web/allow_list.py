"""The legacy endpoint's camera allow-list: a cameraHostname is fetched only if it names the same
camera as an entry of camera_allow_list (EDGE_CAMERA_ALLOW_LIST), compared after normalising
both the way RFC 3986 section 6.2.3 does (scheme and host case, default port, an empty path),
and nothing else: no name is resolved, and "localhost" is not "127.0.0.1".

Spellings that a URL parser would quietly repair (percent-encoding, spaces or tabs, a query or
fragment, a port with a leading zero) are refused as they stand.
"""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass

from edge.config import ConfigError, EdgeConfig
from edge.errors import CameraNotAllowedError
from edge.serve.acquire import legacy_camera_url

ALLOW_LIST_KEY = "camera_allow_list"
ALLOW_LIST_ENV = "EDGE_CAMERA_ALLOW_LIST"
DEFAULT_PORTS = {"http": 80, "https": 443}
CAMERA_RE = re.compile(
    r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
    r"(?:(?P<userinfo>[A-Za-z0-9._~!$&'()*+,;=:-]*)@)?"
    r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?)"
    r"(?::(?P<port>[1-9][0-9]{0,4}))?"
    r"(?P<path>/[A-Za-z0-9._~!$&'()*+,;=:@/-]*)?"
)


@dataclass(frozen=True)
class CameraAddress:
    """A camera address in its normal form: what two spellings of one camera share."""

    scheme: str
    host: str
    port: int
    path: str
    userinfo: str


def normalised(text: str) -> CameraAddress | None:
    """The normal form of "host[:port][/path]" or "http(s)://[user@]host[:port][/path]", or
    None if the text is not one (no lookup of any kind)."""
    m = CAMERA_RE.fullmatch(text)
    if m is None:
        return None
    scheme = (m["scheme"] or "http").lower()
    if scheme not in DEFAULT_PORTS:
        return None
    port = int(m["port"]) if m["port"] else DEFAULT_PORTS[scheme]
    host = _host(m["host"])
    if host is None or port > 65535:
        return None
    path = (m["path"] or "").rstrip("/")
    return CameraAddress(scheme, host, port, path, m["userinfo"] or "")


def _host(text: str) -> str | None:
    """A host name or IPv4 address in lower case as written, an IPv6 address compressed."""
    if text.startswith("["):
        try:
            return f"[{ipaddress.IPv6Address(text[1:-1]).compressed}]"
        except ValueError:
            return None
    return text.lower()


def allowed_camera_url(hostname: str, cfg: EdgeConfig) -> str:
    """The camera URL of the allow-list entry that cameraHostname names; CameraNotAllowedError
    (naming the key and its variable, never the entries) if none does."""
    wanted = normalised(hostname)
    for entry in cfg.camera_allow_list:
        have = normalised(entry)
        if wanted is not None and have is not None and _same_camera(wanted, have):
            return legacy_camera_url(entry, cfg)
    raise CameraNotAllowedError(
        f"cameraHostname {hostname[:120]!r} is not on the server's camera allow-list "
        f"(configuration key {ALLOW_LIST_KEY}, environment variable {ALLOW_LIST_ENV}; "
        "entries are host:port or http(s)://host:port, compared without resolving names)"
    )


def _same_camera(wanted: CameraAddress, entry: CameraAddress) -> bool:
    """The same scheme, host, port and path; credentials only as the entry has them (a client
    may leave them out, never add others)."""
    same_place = (wanted.scheme, wanted.host, wanted.port, wanted.path) == (
        entry.scheme,
        entry.host,
        entry.port,
        entry.path,
    )
    return same_place and wanted.userinfo in ("", entry.userinfo)


def check_allow_list(entries: tuple[str, ...]) -> None:
    """Refuse an entry that is not a camera address (ConfigError naming it, credentials out)."""
    for i, entry in enumerate(entries):
        if normalised(entry) is None:
            shown = entry.rpartition("@")[2]
            raise ConfigError(
                f"{ALLOW_LIST_KEY}[{i}]={shown!r}: must be host[:port] or http(s)://host[:port]"
                " (no spaces, query or percent-encoding)"
            )

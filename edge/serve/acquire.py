"""Image acquisition: GET /capture from the remote camera (timeouts, size limit) and decoding."""

from __future__ import annotations

import http.client
from dataclasses import dataclass
from urllib.parse import urlsplit, urlunsplit

import cv2
import numpy as np

from edge.config import EdgeConfig
from edge.errors import (
    CameraImageTooLargeError,
    CameraIncompleteError,
    CameraNotAllowedError,
    CameraNotAnImageError,
    CameraTimeoutError,
    CameraUnreachableError,
    ImageDecodeError,
    ImageTooLargeError,
)
from edge.serve.bounded_http import (
    Answer,
    BodyIncompleteError,
    BodyTooLargeError,
    DeadlinePassedError,
    bounded_get,
)

CAMERA_IMAGE_TYPES = frozenset({"image/jpeg", "image/jpg", "image/pjpeg", "image/png"})
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_IEND = b"IEND\xaeB`\x82"
SOF_MARKERS = frozenset({*range(0xC0, 0xD0)} - {0xC4, 0xC8, 0xCC})  # not DHT, JPG, DAC
STANDALONE_MARKERS = frozenset({0x01, *range(0xD0, 0xD8)})  # TEM, RST0..7: no length field
SOS = b"\xff\xda"  # start of scan: never inside entropy-coded data (0xFF is stuffed there)
MAX_ASPECT = 16  # a camera image is 4:3 or 16:9; a sliver cannot show the cell (and breaks resizes)
MAX_JPEG_SCANS = 100  # progressive encoders write about 10; each scan is a pass over the image
MAGIC_NAMES = (
    (b"BM", "BMP"),
    (b"GIF87a", "GIF"),
    (b"GIF89a", "GIF"),
    (b"II*\x00", "TIFF"),
    (b"MM\x00*", "TIFF"),
    (b"\x00\x00\x00\x0cjP  ", "JPEG 2000"),
    (b"\xff\x4f\xff\x51", "JPEG 2000"),
    (b"v/1\x01", "OpenEXR"),
    (b"#?RADIANCE", "Radiance HDR"),
    (b"%PDF", "PDF"),
    (b"{", "JSON"),
)


def capture_url(camera_url: str) -> str:
    """The camera's still-image URL (base URL + /capture unless a path is given)."""
    parts = urlsplit(camera_url)
    try:
        port_ok = parts.port is None or parts.port > 0
    except ValueError:
        port_ok = False
    if parts.scheme not in ("http", "https") or not parts.hostname or not port_ok:
        raise CameraUnreachableError(
            f"camera URL {redacted(camera_url)!r} is not an http(s)://host[:port] URL"
        )
    return camera_url if parts.path not in ("", "/") else camera_url.rstrip("/") + "/capture"


def legacy_camera_url(hostname: str, cfg: EdgeConfig) -> str:
    """Camera URL for the legacy cameraHostname; CameraNotAllowedError unless allow-listed."""
    if hostname not in cfg.camera_allow_list:
        shown = [shown_entry(entry) for entry in cfg.camera_allow_list]
        raise CameraNotAllowedError(f"cameraHostname {hostname!r} is not on the allow-list {shown}")
    return hostname if "://" in hostname else f"http://{hostname}"


def shown_entry(entry: str) -> str:
    """An allow-list entry ("host:port", "user:pw@host" or a URL) without its credentials."""
    if "://" in entry:
        return redacted(entry)
    return redacted(f"http://{entry}").removeprefix("http://")


def fetch_image(url: str, cfg: EdgeConfig) -> bytes:
    """The image bytes from GET url within cfg.camera_total_timeout_s (headers and body), or a
    typed camera error: unreachable/incomplete/not an image/too large (502), timeout (504)."""
    shown = redacted(url)
    try:
        answer = bounded_get(
            url,
            cfg.camera_connect_timeout_s,
            cfg.camera_read_timeout_s,
            cfg.camera_total_timeout_s,
            cfg.max_image_bytes,
        )
    except DeadlinePassedError as exc:
        raise CameraTimeoutError(
            f"camera {shown} took over {cfg.camera_total_timeout_s} s to send the image"
        ) from exc
    except TimeoutError as exc:
        raise CameraTimeoutError(
            f"camera {shown} timed out (nothing for {cfg.camera_read_timeout_s} s)"
        ) from exc
    except BodyTooLargeError as exc:
        said = "declares" if exc.declared else "sent over"
        raise CameraImageTooLargeError(
            f"camera {shown} {said} {exc.size_bytes} bytes, over {cfg.max_image_bytes} bytes"
        ) from exc
    except BodyIncompleteError as exc:
        raise CameraIncompleteError(
            f"camera {shown} closed the connection after {exc.received_bytes} of "
            f"{exc.declared_bytes} bytes"
        ) from exc
    except http.client.HTTPException as exc:
        raise CameraUnreachableError(
            f"camera {shown} did not answer in HTTP: {exc.__class__.__name__}"
        ) from exc
    except OSError as exc:
        raise CameraUnreachableError(
            f"camera {shown} unreachable: {exc.__class__.__name__}: {exc.strerror or exc}"
        ) from exc
    return _checked_answer(shown, answer)


def _checked_answer(shown: str, answer: Answer) -> bytes:
    """The body of a 200 JPEG/PNG answer; a camera error for anything else."""
    if answer.status != 200:
        raise CameraUnreachableError(
            f"camera {shown} answered HTTP {answer.status} (redirects are not followed)"
            if 300 <= answer.status < 400
            else f"camera {shown} answered HTTP {answer.status}"
        )
    if answer.content_type not in CAMERA_IMAGE_TYPES:
        raise CameraNotAnImageError(
            f"camera {shown} answered Content-Type {answer.content_type!r}, not one of "
            f"{sorted(CAMERA_IMAGE_TYPES)}"
        )
    if answer.content_encoding not in ("", "identity"):
        raise CameraNotAnImageError(
            f"camera {shown} answered Content-Encoding {answer.content_encoding!r}; "
            "only an unencoded image is read"
        )
    return answer.body


def redacted(url: str) -> str:
    """The URL without its user:password (for messages and logs)."""
    parts = urlsplit(url)
    if parts.username is None:
        return url
    host = parts.netloc.rpartition("@")[2]
    return urlunsplit((parts.scheme, f"***@{host}", parts.path, parts.query, parts.fragment))


REDUCED_JPEG_FLAGS = {  # libjpeg's DCT scaling: 1/N of the size for little more than the
    1: cv2.IMREAD_COLOR,  # entropy decoding, which every scale pays
    2: cv2.IMREAD_REDUCED_COLOR_2,
    4: cv2.IMREAD_REDUCED_COLOR_4,
    8: cv2.IMREAD_REDUCED_COLOR_8,
}


@dataclass(frozen=True)
class DecodedImage:
    """A photo decoded at 1/reduction of the camera's size (pixel centres aligned)."""

    bgr: np.ndarray
    scale: float  # decoded px per camera px (1 / reduction)
    full_size: tuple[int, int]  # the camera's (width, height), turned by EXIF as the pixels are


def decode_image(data: bytes, cfg: EdgeConfig) -> np.ndarray:
    """BGR uint8 image from JPEG/PNG bytes; the size is read from the header and bounded before
    anything is decoded. ImageTooLargeError (413) / ImageDecodeError (422)."""
    return decode_reduced(data, cfg, 1).bgr


def reduction_for(width_px: int, height_px: int, min_side_px: int) -> int:
    """The largest DCT reduction (1, 2, 4, 8) that keeps the longer side at least min_side_px
    (1 when min_side_px is 0)."""
    side = max(width_px, height_px)
    fitting = [n for n in REDUCED_JPEG_FLAGS if min_side_px > 0 and side // n >= min_side_px]
    return max(fitting, default=1)


def decode_photo(data: bytes, cfg: EdgeConfig) -> DecodedImage:
    """The photo for the pipeline, reduced as far as cfg.decode_min_side_px allows."""
    kind, w, h = _checked_header(data, cfg)
    return _decode(data, kind, w, h, reduction_for(w, h, cfg.decode_min_side_px))


def decode_reduced(data: bytes, cfg: EdgeConfig, reduction: int) -> DecodedImage:
    """The photo at 1/reduction (1, 2, 4 or 8) of its size: a JPEG through libjpeg's DCT
    scaling, a PNG decoded whole then area-averaged; checked as decode_image checks."""
    if reduction not in REDUCED_JPEG_FLAGS:
        raise ValueError(f"reduction must be one of {sorted(REDUCED_JPEG_FLAGS)}, not {reduction}")
    kind, w, h = _checked_header(data, cfg)
    return _decode(data, kind, w, h, reduction)


def _decode(data: bytes, kind: str, w: int, h: int, reduction: int) -> DecodedImage:
    """Decode checked bytes at 1/reduction."""
    flag = REDUCED_JPEG_FLAGS[reduction] if kind == "JPEG" else cv2.IMREAD_COLOR
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), flag)
    except cv2.error as exc:  # OpenCV's own checks: an error of the image, not of the server
        raise ImageDecodeError(f"{kind} of {len(data)} bytes: {str(exc).strip()[-120:]}") from exc
    if image is None:
        raise ImageDecodeError(f"{kind} of {len(data)} bytes ({w}x{h} px) is not decodable")
    turned = _decoded_as(image, w, h, reduction if kind == "JPEG" else 1, kind)
    if kind == "PNG" and reduction > 1:
        image = _area_reduced(image, reduction)
    full = (h, w) if turned else (w, h)
    return DecodedImage(image, 1.0 / reduction, full)


def _checked_header(data: bytes, cfg: EdgeConfig) -> tuple[str, int, int]:
    """Kind and size of an image that may be decoded (bounds, aspect, completeness, scans)."""
    if len(data) > cfg.max_image_bytes:
        raise ImageTooLargeError(f"image of {len(data)} bytes exceeds {cfg.max_image_bytes} bytes")
    if not data:
        raise ImageDecodeError("image is empty (0 bytes)")
    kind, w, h = image_header(data)
    if w * h > cfg.max_image_pixels:
        raise ImageTooLargeError(
            f"{kind} header says {w}x{h} px, over {cfg.max_image_pixels} pixels (not decoded)"
        )
    if max(w, h) > MAX_ASPECT * min(w, h):
        raise ImageDecodeError(
            f"{kind} of {w}x{h} px: sides over {MAX_ASPECT}:1 cannot show the cell"
        )
    if not _complete(kind, data):
        raise ImageDecodeError(f"{kind} of {len(data)} bytes is truncated (no end marker)")
    scans = data.count(SOS) if kind == "JPEG" else 0
    if scans > MAX_JPEG_SCANS:  # a scan bomb: small file, the decoder's work grows per scan
        raise ImageTooLargeError(
            f"JPEG of {len(data)} bytes has {scans} scans, over {MAX_JPEG_SCANS} (not decoded)"
        )
    return kind, w, h


def _decoded_as(image: np.ndarray, w: int, h: int, n: int, kind: str) -> bool:
    """Whether the decoded image (1/n of the header's size, rounded up as libjpeg does) is
    turned by its EXIF orientation; ImageDecodeError when it is neither."""
    sw, sh = -(-w // n), -(-h // n)
    if image.shape[:2] == (sh, sw):
        return False
    if image.shape[:2] == (sw, sh):
        return True
    at = f" at 1/{n}" if n > 1 else ""
    raise ImageDecodeError(
        f"{kind} header says {w}x{h} px but it decodes{at} to {image.shape[1]}x{image.shape[0]}"
    )


def _area_reduced(image: np.ndarray, n: int) -> np.ndarray:
    """The image area-averaged by n x n blocks (the last partial block averaged alone)."""
    h, w = image.shape[:2]
    size = (-(-w // n), -(-h // n))
    pad_h, pad_w = size[1] * n - h, size[0] * n - w
    if pad_h or pad_w:
        image = cv2.copyMakeBorder(image, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
    return cv2.resize(image, size, interpolation=cv2.INTER_AREA)


def image_size(data: bytes) -> tuple[int, int]:
    """(width, height) from a JPEG or PNG header without decoding; ImageDecodeError otherwise."""
    _, w, h = image_header(data)
    return w, h


def image_header(data: bytes) -> tuple[str, int, int]:
    """("JPEG" | "PNG", width, height) from the header; ImageDecodeError naming what the bytes
    are when they are not a JPEG/PNG whose size can be read (BMP, GIF, TIFF, WebP, text...)."""
    if data[:8] == PNG_SIGNATURE:
        w, h = _png_size(data)
        kind = "PNG"
    elif data[:2] == b"\xff\xd8":
        w, h = _jpeg_size(data)
        kind = "JPEG"
    else:
        raise ImageDecodeError(
            f"{len(data)} bytes of {sniff(data)} are not a JPEG or PNG (only those are read)"
        )
    if w <= 0 or h <= 0:
        raise ImageDecodeError(f"{kind} of {len(data)} bytes: no readable size in its header")
    return kind, w, h


def _png_size(data: bytes) -> tuple[int, int]:
    """Width, height of the IHDR chunk ((0, 0) if it is not where PNG puts it)."""
    if len(data) < 24 or data[12:16] != b"IHDR":
        return 0, 0
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _jpeg_size(data: bytes) -> tuple[int, int]:
    """Width, height of the first start-of-frame segment ((0, 0) if none before the scan)."""
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return 0, 0
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in STANDALONE_MARKERS:
            i += 2
            continue
        if marker in (0xD9, 0xDA):  # end of image / start of scan before any frame
            return 0, 0
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        if marker in SOF_MARKERS:
            if length < 7 or i + 9 > len(data):
                return 0, 0
            return int.from_bytes(data[i + 7 : i + 9], "big"), int.from_bytes(
                data[i + 5 : i + 7], "big"
            )
        if length < 2:
            return 0, 0
        i += 2 + length
    return 0, 0


def _complete(kind: str, data: bytes) -> bool:
    """A JPEG ends with its end-of-image marker, a PNG with its IEND chunk (trailing zeros of
    some cameras' padding allowed)."""
    end = data.rstrip(b"\x00")
    return end.endswith(b"\xff\xd9") if kind == "JPEG" else end.endswith(PNG_IEND)


def sniff(data: bytes) -> str:
    """A name for what the bytes look like ("BMP", "GIF", "TIFF", "WebP", "text/HTML" or their
    first bytes in hex)."""
    for magic, name in MAGIC_NAMES:
        if data.startswith(magic):
            return name
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "WebP"
    if len(data) > 2 and data[:1] == b"P" and data[1:2] in b"1234567" and data[2:3].isspace():
        return "PNM"
    head = data[:64].lstrip().lower()
    if head.startswith((b"<!doctype", b"<html", b"<?xml", b"<")):
        return "text/HTML"
    return f"unknown data (first bytes {data[:8].hex()})"

"""The image of an upload: the body itself (image/jpeg, image/png and their aliases, or
application/octet-stream) or the one file of a multipart/form-data form (`curl -F
image=@photo.jpg`). The declared type only says "an image"; the bytes say which (the decoder
sniffs them), so a PNG sent as image/jpeg is read as the PNG it is."""

from __future__ import annotations

from flask import Request

from edge.errors import BadParameterError, ImageTooLargeError, UnsupportedMediaTypeError

IMAGE_TYPES = ("image/jpeg", "image/png")
ALIASES = ("image/jpg", "image/pjpeg", "image/x-png", "application/octet-stream")
MULTIPART = "multipart/form-data"
CURL_HINT = (
    "send the image as the body with Content-Type image/jpeg or image/png "
    "(curl --data-binary @photo.jpg -H 'Content-Type: image/jpeg') "
    "or as the one file of a multipart form (curl -F image=@photo.jpg)"
)


def upload_bytes(request: Request, max_image_bytes: int) -> bytes:
    """The uploaded image's bytes; UnsupportedMediaTypeError (415) for a type that is not an
    image, BadParameterError (400) for an empty body or a form without exactly one file,
    ImageTooLargeError (413) past max_image_bytes."""
    kind = (request.mimetype or "").lower()
    if kind == MULTIPART:
        body = _form_file(request)
    elif kind in IMAGE_TYPES or kind in ALIASES or not kind:
        body = request.get_data(cache=False)
    else:
        raise UnsupportedMediaTypeError(
            f"Content-Type {kind[:80]!r} is not an image type the server takes "
            f"({', '.join(IMAGE_TYPES + ALIASES)} or {MULTIPART}); {CURL_HINT}"
        )
    if not body:
        raise BadParameterError(f"the uploaded image is empty; {CURL_HINT}")
    if len(body) > max_image_bytes:  # a chunked body, cut one byte past the bound
        raise ImageTooLargeError(too_large_message(max_image_bytes))
    return body


def _form_file(request: Request) -> bytes:
    """The bytes of the form's one file field."""
    files = [(name, f) for name in request.files for f in request.files.getlist(name)]
    try:
        if len(files) != 1:
            names = ", ".join(repr(n[:40]) for n, _ in files[:5]) or "none"
            raise BadParameterError(
                f"a multipart upload holds exactly one file field, this one {len(files)} "
                f"({names}); e.g. curl -F image=@photo.jpg"
            )
        return files[0][1].read()
    finally:  # a large part is spooled to a temporary file: closed now, not at collection
        for _, f in files:
            f.close()


def too_large_message(max_image_bytes: int) -> str:
    """The 413's message: the limit, its key and its variable."""
    return (
        f"the upload exceeds the limit of {max_image_bytes} bytes "
        "(max_image_bytes, EDGE_MAX_IMAGE_BYTES; a multipart form's own lines count too)"
    )

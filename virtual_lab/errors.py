"""Exceptions shared by the whole package."""


class VirtualLabError(Exception):
    """Base class of the errors virtual_lab raises on purpose."""


class InputError(VirtualLabError, ValueError):
    """Invalid input: the message names the field, the value and the allowed range."""

    def __init__(self, field: str, value, allowed: str):
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {quoted(value)} is invalid: allowed {allowed}")


#: longest value an error message quotes whole; longer ones are shown as an excerpt of their
#: head and tail (a long path keeps its file name)
MAX_QUOTED = 160


def quoted(value) -> str:
    """``repr(value)``, cut to a short excerpt when long (a 1 MB garbage line is not echoed)."""
    text = repr(value)
    if len(text) <= MAX_QUOTED:
        return text
    length = len(value) if isinstance(value, (str, bytes)) else len(text)
    return f"{text[:MAX_QUOTED - 60]}...{text[-40:]} ({length} characters)"


def decode_text(data: bytes, path) -> str:
    """The text of a file that must be UTF-8 (rig, protocol and config files).

    A byte that is not UTF-8 (a Latin-1 "é" in a comment, a binary file given by mistake) or a
    NUL byte is an :class:`InputError` naming ``path:line``, the byte and its column, instead of
    a ``UnicodeDecodeError`` traceback.  A leading UTF-8 byte-order mark (Notepad, Excel's "CSV
    UTF-8") is not part of the text and is dropped.
    """
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        text = data.decode("utf-8")
        bad = text.find("\0")
        if bad < 0:
            return text
        start = len(text[:bad].encode("utf-8"))
        what = "text without NUL bytes"
    except UnicodeDecodeError as exc:
        start = exc.start
        what = "UTF-8 text"
    line = data.count(b"\n", 0, start) + 1
    column = start - (data.rfind(b"\n", 0, start) + 1) + 1
    raise InputError(f"{path}:{line}", f"byte 0x{data[start]:02x} at column {column}",
                     f"{what} (a binary file, or one saved in another encoding "
                     "such as Latin-1?)")

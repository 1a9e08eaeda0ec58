"""Reading small input files and writing outputs so that no data is ever lost.

- ``read_text(path, what)`` reads a regular file of at most ``MAX_TEXT_BYTES`` (a TF or a
  camera is a few KB; ``/dev/zero`` or a FIFO given by mistake would be read forever).
- ``check_outputs(outputs, inputs)`` refuses an output that names an input, or another
  output, compared by inode so a hard link or a second path to one file counts.
- ``atomic_write(path)`` yields a temporary path beside ``path`` (same suffix, for writers
  that go by it) and renames it over ``path`` in one step once the writer is done. Any
  failure or Ctrl-C removes it instead: the old file stays whole, no partial file appears,
  and two writers to one path leave one complete file.
"""
from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile

from .errors import HyvolError, OutputError

#: Largest JSON input read (TF and camera files).
MAX_TEXT_BYTES = 64 << 20

# The mode open() would give a new file (read once, while the process is single-threaded).
_UMASK = os.umask(0)
os.umask(_UMASK)


def read_text(path, what: str, error=HyvolError) -> str:
    """The text of the regular file ``path`` (UTF-8), or ``error`` naming ``what`` and why not."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{what} file not found: {path}") from None
    except OSError as e:
        raise error(f"cannot read {what} file {path}: {e.strerror or e}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} file {path} is a directory")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} file {path} is not a regular file")
    if st.st_size > MAX_TEXT_BYTES:
        raise error(f"{what} file {path} has {st.st_size} bytes, more than the {MAX_TEXT_BYTES} a {what} may have")
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_TEXT_BYTES + 1)
    except OSError as e:
        raise error(f"cannot read {what} file {path}: {e.strerror or e}") from None
    if len(raw) > MAX_TEXT_BYTES:
        raise error(f"{what} file {path} grew past {MAX_TEXT_BYTES} bytes while it was read")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{what} file {path} is not UTF-8 text (byte {e.start})") from None


def parse_json(text: str, what: str, error=HyvolError):
    """JSON ``text``; malformed, too deep or too large numbers give ``error`` in one line."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise error(f"{what} JSON is malformed: {e.msg} at line {e.lineno} column {e.colno}") from None
    except RecursionError:
        raise error(f"{what} JSON nests too deeply") from None
    except ValueError as e:      # e.g. an integer of thousands of digits
        raise error(f"{what} JSON holds a value Python will not read: {str(e).splitlines()[0]}") from None


def same_file(a, b) -> bool:
    """Whether two paths name one file: by inode where both exist, else by resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(outputs: dict, inputs) -> None:
    """``outputs`` maps an option name to a path; none may be an input or another output."""
    named = [(opt, os.fspath(p)) for opt, p in outputs.items() if p]
    for opt, path in named:
        for inp in inputs:
            if inp and os.path.exists(inp) and same_file(path, inp):
                raise OutputError(f"{opt} {path} would overwrite the input {inp}")
    for i, (o1, p1) in enumerate(named):
        for o2, p2 in named[i + 1:]:
            if same_file(p1, p2):
                raise OutputError(f"{o1} and {o2} name the same file {p1}")


@contextlib.contextmanager
def atomic_write(path):
    """A temporary path to write ``path``'s new content to; renamed over ``path`` on success."""
    path = os.fspath(path)
    folder, name = os.path.split(os.path.abspath(path))
    suffix = os.path.splitext(name)[1]
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=suffix)
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}") from None
    os.close(fd)
    try:
        try:
            yield tmp
        except OSError as e:   # a full disk, a file-size limit: the old file is kept
            raise OutputError(f"cannot write {path}, which is kept as it was: {e.strerror or e}") from None
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode)    # an existing file keeps its mode
        except OSError:
            mode = 0o666 & ~_UMASK
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_bytes(path, data: bytes) -> None:
    with atomic_write(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def write_json(path, obj, indent=1) -> None:
    write_bytes(path, (json.dumps(obj, indent=indent) + "\n").encode("utf-8"))

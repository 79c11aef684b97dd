"""Output paths of the command line: a bad one is refused in one line (InputError, exit 2).

Two moments matter. At argument-parse time, `check_out_dir` / `check_out_file` refuse what can
be known before the long work (a benchmark or a mission must not run for minutes and then fail
to write): a file where a folder is needed or the reverse, a path below a regular file, a place
that cannot be written, a full disk. At write time, `atomic_write_text` / `atomic_write_bytes` /
`atomic_path` write to a temporary name in the same directory and `os.replace` it onto the
target, so that a failure (ENOSPC, EFBIG, ...) leaves the old file or nothing, never half a file;
the temporary file is removed on any failure. Every OSError becomes an InputError naming the
option and the path.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import stat
import sys
from collections.abc import Iterator, Sequence

from harpia.schemas.errors import InputError

# The temporary name's prefix: a failed write leaves nothing of this name behind (tests look).
TMP_PREFIX = ".harpia-tmp-"


def _reason(e: OSError) -> str:
    if e.errno == errno.EFBIG:  # the file-size limit (RLIMIT_FSIZE) or the file system's
        return "File too large (size limit reached)"
    return e.strerror or type(e).__name__  # as the rest of Harpia words an OS error (schemas.geo)


def os_error(option: str, path: str, e: OSError) -> InputError:
    """An OSError met while writing `path` (given as `option`) as the one-line InputError."""
    return InputError(f"{option} {path}: cannot write: {_reason(e)}")


def _existing_parent(path: str) -> str:
    """The nearest ancestor of `path` that exists (the place a new file or folder goes)."""
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.lexists(parent) and parent != os.path.dirname(parent):
        parent = os.path.dirname(parent)
    return parent


def _check_place(option: str, path: str, folder: str) -> None:
    """`folder` (an existing ancestor of `path`) can take new entries and has free space."""
    try:
        st = os.stat(folder)
    except OSError as e:
        raise os_error(option, path, e) from None
    if not stat.S_ISDIR(st.st_mode):
        # e.g. `--out report.md/x.md`: a path below a regular file (ENOTDIR for anyone, root too).
        raise InputError(f"{option} {path}: {folder} is a file, not a directory")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: cannot write: Permission denied in {folder}")
    try:
        vfs = os.statvfs(folder)
    except OSError:
        return  # no free-space figure on this file system: the write itself will tell
    if vfs.f_flag & os.ST_RDONLY:
        raise InputError(f"{option} {path}: cannot write: Read-only file system")
    if vfs.f_bavail == 0 and vfs.f_blocks > 0:
        raise InputError(f"{option} {path}: cannot write: No space left on device")


def check_out_dir(option: str, path: str) -> str:
    """Refuse a bad output folder now; the folder itself is made at write time (`make_out_dir`)."""
    if not path:
        raise InputError(f"{option}: empty path")
    if os.path.lexists(path):
        if not os.path.isdir(path):
            raise InputError(f"{option} {path}: is a file, not a directory")
        _check_place(option, path, path)
    else:
        _check_place(option, path, _existing_parent(path))
    return path


def make_out_dir(option: str, path: str) -> str:
    """Check and create an output folder (with its parents); errors as one-line InputErrors."""
    check_out_dir(option, path)
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise os_error(option, path, e) from None
    return path


@contextlib.contextmanager
def writing_below(option: str, folder: str) -> Iterator[None]:
    """Turn an OSError on a file inside `folder` (an output folder's logs, recordings) into the
    one-line InputError naming the option; any other OSError (a socket's) goes on as it is."""
    try:
        yield
    except OSError as e:
        if e.filename is None or not _below(os.fsdecode(e.filename), folder):
            raise
        raise os_error(option, folder, e) from None


def _below(path: str, folder: str) -> bool:
    top = os.path.abspath(folder)
    return os.path.commonpath([os.path.abspath(path), top]) == top


def check_out_file(option: str, path: str, parents: bool = True) -> str:
    """Refuse a bad output file now: a folder, a path below a file, an unwritable place, a full
    disk; with `parents` False, a missing folder too (else it is made at write time). An existing
    device (/dev/null, /dev/stdout, /dev/full) is probed with an empty write, which /dev/full
    already refuses with ENOSPC."""
    if not path:
        raise InputError(f"{option}: empty path")
    if path.endswith(os.sep) or os.path.isdir(path):
        raise InputError(f"{option} {path}: is a directory, not a file")
    if _is_special(path):
        _probe_device(option, path)
        return path
    folder = _existing_parent(path)
    _check_place(option, path, folder)
    if not parents and folder != os.path.dirname(os.path.abspath(path)):
        raise InputError(f"{option} {path}: cannot write: No such file or directory")
    return path


def _is_special(path: str) -> bool:
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not stat.S_ISREG(mode) and not stat.S_ISDIR(mode)


def _probe_device(option: str, path: str) -> None:
    if not stat.S_ISCHR(os.stat(path).st_mode):
        return  # a FIFO: opening it would block until a reader comes
    try:
        fd = os.open(path, os.O_WRONLY)
        try:
            os.write(fd, b"")
        finally:
            os.close(fd)
    except OSError as e:
        raise os_error(option, path, e) from None


def _umask() -> int:
    """The process's umask, read without setting it (os.umask would race other threads)."""
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    return 0o022


@contextlib.contextmanager
def atomic_path(option: str, path: str, parents: bool = True) -> Iterator[str]:
    """A temporary path in `path`'s folder for a writer that wants a file name (matplotlib's
    savefig, a PDDL writer); on success it replaces `path`, on any failure it is removed.

    A device target (/dev/stdout, /dev/full) cannot be replaced: it is written in place. The
    missing folders of `path` are made unless `parents` is False.
    """
    check_out_file(option, path, parents)
    if _is_special(path):
        try:
            yield path
        except OSError as e:
            raise os_error(option, path, e) from None
        return
    import tempfile  # here, not at the top: `harpia` start-up does not pay for it

    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, suffix=os.path.splitext(path)[1], dir=folder)
        os.close(fd)
    except OSError as e:
        raise os_error(option, path, e) from None
    try:
        yield tmp
        # mkstemp makes the file 0600; a report or a plot is as readable as any file made here.
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as e:
        raise os_error(option, path, e) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def atomic_write_bytes(option: str, path: str, data: bytes, parents: bool = True) -> str:
    """Write `data` to `path` whole or not at all; returns `path`."""
    with atomic_path(option, path, parents) as tmp:
        try:
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                if tmp != path:  # a device (/dev/null) may not sync: EINVAL
                    os.fsync(f.fileno())  # a full disk may tell only here
        except OSError as e:
            raise os_error(option, path, e) from None
    return path


def atomic_write_text(option: str, path: str, text: str, parents: bool = True) -> str:
    """Write UTF-8 `text` to `path` whole or not at all; returns `path`."""
    return atomic_write_bytes(option, path, text.encode("utf-8"), parents)


def check_outputs(
    args: argparse.Namespace, files: Sequence[str] = (), dirs: Sequence[str] = (), parents: bool = True
) -> None:
    """Check the output options named (e.g. "--out") before any work; an unset one is skipped;
    `parents` as in `check_out_file`. For a command body run by `guarded` (InputError: exit 2)."""
    for option in files:
        if value := getattr(args, option.lstrip("-").replace("-", "_")):
            check_out_file(option, str(value), parents)
    for option in dirs:
        if value := getattr(args, option.lstrip("-").replace("-", "_")):
            check_out_dir(option, str(value))


def parse_check(
    ap: argparse.ArgumentParser, args: argparse.Namespace, files: Sequence[str] = (), dirs: Sequence[str] = ()
) -> None:
    """`check_outputs` right after `parse_args` in a command without `guarded` (the benchmark
    modules): a bad path exits 2 with one line on stderr, before the minutes of work."""
    try:
        check_outputs(args, files, dirs)
    except InputError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        raise SystemExit(2) from None

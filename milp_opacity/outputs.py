"""Writing output files without ever destroying an input or a special file.

Every file the package writes (``solve --out``, ``--csv``, ``export``, ``waypoints``,
:meth:`Result.save`, :meth:`Plan.save`, :func:`save_instance`, ``write_model``) goes
through :func:`atomic_write`: the text is written to a temporary file beside the
destination, flushed to disk and renamed over it, so a reader sees the old file or
the new one, never half of one.  Before that, :func:`output_problem` refuses

* a destination that is the same file as one of the command's inputs (its real path,
  or a hard link: :func:`os.path.samefile`), so ``--out`` can never overwrite the
  instance, the plan or the ``--mission-hoa`` file it reads;
* an existing destination that is not a regular file (a directory, a FIFO, a device
  such as ``/dev/null``, a socket): the rename would replace it with a plain file.

Temporary files are named ``.<name>.<host>-<pid>-<random>.milp-opacity.tmp``, removed
on any exception (an interrupt included); one left behind by a killed process is
removed by the next write to the same destination when its process is gone (same
host) or it is older than :data:`STALE_AFTER` seconds.  The file gets the mode of the
file it replaces, or ``0666`` less the umask for a new one (``0644`` under umask 022).
"""

from __future__ import annotations

import hashlib
import os
import re
import secrets
import socket
import stat
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from milp_opacity.errors import OpacityError

TEMP_SUFFIX = ".milp-opacity.tmp"
STALE_AFTER = 3600.0  # seconds after which a temporary file of ours is stale whoever made it
NAME_KEEP = 100  # characters of the destination's name kept in a temporary file's name (NAME_MAX is 255)
LIVE_TEMPS: set[str] = set()  # temporary files being written now (removed by their writer on any exit)


def host_tag() -> str:
    """Six hex digits naming this host, so a process id is only trusted on the host that wrote it."""
    return hashlib.sha1(socket.gethostname().encode("utf-8", "replace")).hexdigest()[:6]


def temp_path(dest: Path) -> Path:
    """A fresh temporary name beside ``dest`` (recognisable by :func:`stale_temps`)."""
    token = secrets.token_hex(4)
    return dest.with_name(f".{dest.name[:NAME_KEEP]}.{host_tag()}-{os.getpid()}-{token}{TEMP_SUFFIX}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True  # another user's live process (or a number we cannot check): keep its file
    return True


def stale_temps(dest: Path, now: float | None = None) -> list[Path]:
    """Temporary files of ours for ``dest`` whose writer is gone (same host) or older than :data:`STALE_AFTER`."""
    folder = dest.parent if str(dest.parent) else Path(".")
    pattern = re.compile(re.escape(f".{dest.name[:NAME_KEEP]}.") + r"([0-9a-f]{6})-(\d+)-[0-9a-f]{8}"
                         + re.escape(TEMP_SUFFIX) + "$")
    now = time.time() if now is None else now
    mine, me = host_tag(), os.getpid()
    found = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return []
    for entry in entries:
        m = pattern.match(entry.name)
        if not m or str(folder / entry.name) in LIVE_TEMPS:
            continue
        try:
            info = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISREG(info.st_mode):
            continue
        pid = int(m.group(2))
        gone = m.group(1) == mine and pid != me and not _pid_alive(pid)
        if gone or now - info.st_mtime > STALE_AFTER:
            found.append(folder / entry.name)
    return found


def clean_stale_temps(dest: Path) -> int:
    """Remove :func:`stale_temps` of ``dest``; the number removed (errors are ignored: it is housekeeping)."""
    removed = 0
    for p in stale_temps(dest):
        try:
            p.unlink()
            removed += 1
        except OSError:
            pass
    return removed


def output_problem(path: Any, inputs: Iterable[Any] = ()) -> str | None:
    """Why ``path`` cannot be written as an output of a command reading ``inputs`` (None: it can)."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        return f"{path!r} is not a file name"
    p = Path(path)
    shown = repr(str(p))
    try:
        info = os.stat(p)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        return f"{shown}: {exc.strerror or exc}"
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            return f"{shown} is a directory; give a file name"
        if not stat.S_ISREG(info.st_mode):
            return (f"{shown} is not a regular file (a pipe, device or socket) and would be replaced; "
                    "give a file name on disk")
        for src in inputs:
            if src is not None and isinstance(src, (str, os.PathLike)) and _same_file(p, Path(src)):
                return f"{shown} is the input file {str(src)!r} and would be overwritten; choose another name"
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        return f"directory {str(parent)!r} does not exist"
    if not os.access(parent, os.W_OK):
        return f"directory {str(parent)!r} is not writable"
    return None


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b) or os.path.realpath(a) == os.path.realpath(b)
    except OSError:
        return False


def check_output(path: Any, what: str, error: type[OpacityError], inputs: Iterable[Any] = ()) -> Path:
    """``path`` as a Path when ``what`` can be written there, else ``error`` saying why (before any work)."""
    why = output_problem(path, inputs)
    if why:
        raise error(f"cannot write {what}: {why}")
    return Path(path)


def atomic_write(path: Any, text: str, *, what: str = "the output file", error: type[OpacityError] = OpacityError,
                 inputs: Iterable[Any] = ()) -> None:
    """Write ``text`` (UTF-8) to ``path`` all or nothing, after :func:`check_output` (checked again here: the
    answer may come minutes after the first check).  ``OSError`` while writing becomes ``error``."""
    dest = check_output(path, what, error, list(inputs))
    clean_stale_temps(dest)
    try:
        mode = stat.S_IMODE(os.stat(dest).st_mode)
    except FileNotFoundError:
        mode = None
    except OSError as exc:  # the destination vanished or became unreadable between the two calls
        raise error(f"cannot write {what} {str(dest)!r}: {exc.strerror or exc}") from None
    tmp = temp_path(dest)
    LIVE_TEMPS.add(str(tmp))
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o666)
        try:
            if mode is not None:
                os.fchmod(fd, mode)  # replacing a file keeps its permissions
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
                fh.flush()
                os.fsync(fh.fileno())
        except BaseException:
            _unlink(tmp)
            raise
        os.replace(tmp, dest)
        _fsync_dir(dest.parent if str(dest.parent) else Path("."))
    except OSError as exc:
        _unlink(tmp)
        raise error(f"cannot write {what} {str(dest)!r}: {exc.strerror or exc}") from None
    except BaseException:
        _unlink(tmp)
        raise
    finally:
        LIVE_TEMPS.discard(str(tmp))


def _unlink(p: Path) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable (best effort: not every file system allows opening a folder)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def remove_live_temps() -> None:
    """Remove the temporary files being written now (a forced exit that skips ``finally`` blocks)."""
    for name in list(LIVE_TEMPS):
        _unlink(Path(name))

"""No half-written outputs: check every destination before the work, write under a temporary name
and rename on success (bags, reports, overlays, models, plots). The one place that decides how an
output reaches its path:

- a regular file or a new path: written under a temporary sibling
  ``.<name>.delan-tmp-<host>-<pid>-*``
  and renamed over it on success (a failure, a full disk, leaves the old file as it was);
- a character device, FIFO or socket (``/dev/null``, ``mkfifo``) or ``-`` (stdout): written
  straight into it, never replaced (a temporary file, when the writer needs one, goes to the
  system's temporary folder);
- an existing folder: refused, except a rosbag2 folder (or an empty one) where a bag goes.

Temporaries left by a killed process (SIGKILL) of this host are removed by the next write into
that folder.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import stat
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

#: marks the temporaries of this module: ``.<name>.delan-tmp-<host>-<pid>-<random>``
TEMP_TAG = "delan-tmp"
_TEMP = re.compile(r"^\..+\." + TEMP_TAG + r"-([A-Za-z0-9]*)-(\d+)-[^/]*$")


def _host() -> str:
    """This machine's name in temporary names (a shared folder: only its own are cleaned)."""
    return re.sub(r"[^A-Za-z0-9]", "", socket.gethostname())[:32]


def is_stream(path: str | Path) -> bool:
    """True for ``-`` (stdout) and an existing character / block device, FIFO or socket: written
    straight into, never replaced."""
    if str(path) == "-":
        return True
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode) or stat.S_ISBLK(mode)


def _replaceable_folder(path: Path) -> bool:
    """A folder a bag may replace: a rosbag2 directory or an empty folder."""
    return (path / "metadata.yaml").is_file() or not any(path.iterdir())


def check_writable(*paths: str | Path | None, folder: bool = False) -> None:
    """ValueError naming the first path that cannot be written (its folder missing and not creatable,
    read-only, or the path is an existing folder where a file goes); None entries are skipped.
    ``folder``: the paths are folders to create (plots)."""
    for raw in paths:
        if raw is None:
            continue
        path = Path(raw)
        if not folder and is_stream(path):
            if str(path) != "-" and not os.access(path, os.W_OK):
                raise ValueError(f"cannot write {path}: permission denied")
            continue
        target = path if folder else path.parent
        if not folder and path.is_dir() and not _replaceable_folder(path):
            raise ValueError(f"cannot write {path}: it is a folder")
        if folder and path.exists() and not path.is_dir():
            raise ValueError(f"cannot write plots into {path}: it is not a folder")
        probe = target
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
            raise ValueError(f"cannot write {path}: {probe} is not a writable folder")
        if path.exists() and not folder and not os.access(path, os.W_OK):
            raise ValueError(f"cannot write {path}: permission denied")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    elif path.exists() or path.is_symlink():
        path.unlink()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove the temporaries in ``folder`` whose writing process is gone (killed); returns them."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMP.match(entry.name)
        if not match or match.group(1) != _host():
            continue
        pid = int(match.group(2))
        if pid != os.getpid() and not _alive(pid):
            path = Path(entry.path)
            try:
                _remove(path)
            except OSError:
                continue
            removed.append(path)
    return removed


def temporary_folder(path: str | Path) -> Path:
    """A new temporary folder for writing ``path``: beside it (same file system, so the final rename
    is atomic), or in the system's temporary folder when ``path`` is a stream."""
    path = Path(path)
    name = "stdout" if str(path) == "-" else path.name
    prefix = f".{name}.{TEMP_TAG}-{_host()}-{os.getpid()}-"
    if is_stream(path):
        return Path(tempfile.mkdtemp(prefix=prefix))
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path.parent)
    return Path(tempfile.mkdtemp(prefix=prefix, dir=path.parent))


def publish(produced: Path, path: str | Path) -> None:
    """Put the finished ``produced`` (file or rosbag2 folder) at ``path``: a rename over a regular
    file or a new path, a copy into a stream; an existing folder other than a bag is refused."""
    path = Path(path)
    if is_stream(path):
        if produced.is_dir():
            raise ValueError(f"cannot write a folder to {path}: give a file name (e.g. out.mcap)")
        with open(produced, "rb") as source:
            if str(path) == "-":
                sys.stdout.flush()
                shutil.copyfileobj(source, sys.stdout.buffer)
                sys.stdout.buffer.flush()
            else:
                with open(path, "wb") as sink:
                    shutil.copyfileobj(source, sink)
        return
    if path.is_dir() and not path.is_symlink():
        if not (produced.is_dir() and _replaceable_folder(path)):  # only a bag replaces a bag
            raise ValueError(f"cannot write {path}: it is a folder")
        shutil.rmtree(path)
    elif produced.is_dir() and (path.exists() or path.is_symlink()):
        path.unlink()
    os.replace(produced, path)


@contextmanager
def staged(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path with the name of ``path`` to write a file; on success it is published
    at ``path`` (:func:`publish`), on an exception it is removed and ``path`` is left as it was.
    An existing folder at ``path`` is refused."""
    path = Path(path)
    if not is_stream(path) and path.is_dir():
        raise ValueError(f"cannot write {path}: it is a folder")
    folder = temporary_folder(path)
    tmp = folder / ("stdout" if str(path) == "-" else path.name)
    try:
        yield tmp
        publish(tmp, path)
    finally:
        _remove(folder)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path``: through a temporary file and a rename, or straight into a
    stream (``-``, a device, a FIFO)."""
    path = Path(path)
    if str(path) == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    elif is_stream(path):
        with open(path, "w", encoding="utf-8") as sink:
            sink.write(text)
    else:
        with staged(path) as tmp:
            tmp.write_text(text, encoding="utf-8")
    return path


def markdown_beside(report: str | Path) -> Path | None:
    """Where the Markdown summary of a report goes (``x.json`` -> ``x.md``); None when the report
    is a stream (nothing is created beside ``/dev/null``)."""
    report = Path(report)
    if is_stream(report):
        return None
    md = report.with_suffix(".md")
    return md if md != report else report.with_name(report.name + ".md")


def save_figure(fig: object, path: str | Path, **kwargs: object) -> Path:
    """``fig.savefig`` through :func:`staged` (the format from the suffix of ``path``)."""
    with staged(path) as tmp:
        fig.savefig(tmp, **kwargs)  # type: ignore[attr-defined]
    return Path(path)

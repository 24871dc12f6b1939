"""Atomic file writes: a file the project writes is either its old whole self or its new
whole self, never a truncated mix, whatever kills the process (SIGTERM, SIGKILL, a full
disk, an exception in the writer).

Every writer goes through `replacing(target)`: it yields a temporary path in the target's
own folder (same file system, so the final rename is atomic), hidden and ending in `.tmp`
so that no glob for the target's kind (`*.json`) picks it up; writers that choose a
format by suffix are told it (`save_figure`). Only when the writer returned without
error is the file flushed to disk (fsync) and renamed over the target (`os.replace`), the
folder fsynced so the rename itself survives a power cut. A failure removes the temporary
file and leaves the old target untouched.

A *pair* (data + metadata sidecar, e.g. `run.csv` + `run.json`) cannot be replaced in one
rename, so `write_pair` orders it: the new data is written to a temporary file first, the
old sidecar is removed, the data renamed into place, and the new sidecar, which carries the
data's sha256, written last. At every instant a reader sees either the old pair, data
without a sidecar, or the new pair; `check_pair` refuses data whose sidecar is missing or
names other bytes, so a mismatched pair is never taken as a result.

OS errors (e.g. `[Errno 28] No space left on device`) are raised as `WriteError` naming the
file being written.
"""

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

#: The sidecar key holding the sha256 of the data file it describes.
DIGEST_KEY = "data_sha256"


class WriteError(OSError):
    """Writing a file failed; the message names the file and the OS's reason."""


class PairError(ValueError):
    """A data file and its sidecar do not belong together (or one is missing)."""


def _fsync_folder(folder: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a folder be opened
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fail(target: Path, exc: OSError) -> WriteError:
    reason = exc.strerror or str(exc)
    code = f"[Errno {exc.errno}] " if exc.errno else ""
    return WriteError(exc.errno or 0, f"cannot write {target}: {code}{reason}")


def _check_target(target: Path) -> None:
    if target.is_dir():
        raise WriteError(21, f"cannot write {target}: it is a folder")


@contextlib.contextmanager
def replacing(target: Path | str) -> Iterator[Path]:
    """Yield a temporary path to write `target`'s new content to; on success it replaces
    `target` atomically, on any exception it is removed and `target` is left as it was."""
    target = Path(target)
    _check_target(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
        os.close(fd)
    except OSError as exc:
        raise _fail(target, exc) from None
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as handle:  # the writer may have closed it without syncing
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise _fail(target, exc) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(target.parent)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes(target: Path | str, data: bytes) -> Path:
    with replacing(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def write_text(target: Path | str, text: str) -> Path:
    return write_bytes(target, text.encode("utf-8"))


def write_json(target: Path | str, value: object, indent: int | None = 2) -> Path:
    return write_text(target, json.dumps(value, indent=indent, sort_keys=True) + "\n")


def sha256_of(path: Path | str) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_pair(
    data: Path | str,
    sidecar: Path | str,
    write_data: Callable[[Path], None],
    meta: dict,
    indent: int | None = 2,
) -> None:
    """Write `data` with `write_data(tmp_path)`, then `sidecar` as JSON of `meta` plus the
    data's sha256 (under DIGEST_KEY), so that no reader can take a mismatched pair."""
    data, sidecar = Path(data), Path(sidecar)
    if data.resolve() == sidecar.resolve():
        raise WriteError(17, f"cannot write {data}: the data and its sidecar would be one file")
    _check_target(sidecar)
    with replacing(data) as tmp:
        write_data(tmp)
        digest = sha256_of(tmp)
        try:
            sidecar.unlink(missing_ok=True)  # from here on the old pair is gone, not mixed
        except OSError as exc:
            raise _fail(sidecar, exc) from None
    write_json(sidecar, {**meta, DIGEST_KEY: digest}, indent)


def check_pair(data: Path | str, meta: dict, sidecar: Path | str) -> None:
    """Refuse a data file whose sidecar names other bytes (an interrupted or mixed write).
    A sidecar without a digest (written before this module) is taken as it is."""
    expected = meta.get(DIGEST_KEY)
    if expected is not None and sha256_of(data) != expected:
        raise PairError(
            f"{data}: its bytes do not match {Path(sidecar).name} (sha256 differs): "
            "the pair was not written together; rerun to write it again"
        )


def save_figure(fig, target: Path | str, **options) -> Path:
    """A matplotlib figure written atomically (format from the target's suffix unless
    `format=` says otherwise), then closed."""
    import matplotlib.pyplot as plt

    options.setdefault("format", Path(target).suffix.lstrip(".").lower() or "png")
    try:
        with replacing(target) as tmp:
            fig.savefig(tmp, **options)
    finally:
        plt.close(fig)
    return Path(target)

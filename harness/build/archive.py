"""Zip archives (FMUs, SSPs) that are byte-reproducible and written atomically.

Entries are sorted, with the zip format's earliest timestamp and fixed permissions, so the
same content always gives the same bytes (a rebuild does not invalidate anything that
hashes the files, such as a sweep's finished points). The archive is written through
`atomic.replacing` and moved over its target only when complete, after an optional check:
a failed or interrupted write never leaves a partial or mismatched file.
"""

import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path

from harness.common.atomic import replacing

FIXED_TIME = (1980, 1, 1, 0, 0, 0)


def _entry(name: str) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo(name, FIXED_TIME)
    info.compress_type = zipfile.ZIP_DEFLATED
    info.create_system = 3  # Unix, so that unzip applies the permissions below
    executable = name.endswith((".so", ".dll", ".dylib"))
    info.external_attr = (0o100755 if executable else 0o100644) << 16  # regular file + mode
    return info


def write_zip(
    target: Path, content: Mapping[str, bytes], check: Callable[[Path], None] | None = None
) -> Path:
    """Write `content` ({name in the archive: bytes}) to `target` atomically; `check(partial)`
    may raise to refuse the archive, leaving any existing `target` as it was."""
    target = Path(target)
    with replacing(target) as partial:
        with zipfile.ZipFile(partial, "w") as zf:
            for name in sorted(content):
                zf.writestr(_entry(name), content[name])
        if check is not None:
            check(partial)
    return target

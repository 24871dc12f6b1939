"""The working directory's dist/: built on demand, repacked when a source is newer, so a
command given a catalogue loop's name never runs stale FMUs."""

from pathlib import Path

from harness.build.fmus import build_all
from harness.common.errors import UsageError
from harness.common.paths import DIST, DIST_FMUS, DIST_SSP
from harness.ssp.catalogue import LOOPS, PARAMETERS, SSP_SOURCES, fmus_of, pack, pack_all
from harness.ssp.ssd import read as read_ssd


def check_may_build(what: str) -> None:
    """Building unasked writes dist/ (9 FMUs, 28 SSPs) under the working directory: done
    only in the project's own tree or where a dist/ already is; elsewhere refused, saying
    what to do."""
    here = Path.cwd().resolve()
    if here == SSP_SOURCES.parent.resolve() or DIST.is_dir():
        return  # the project's tree, or a folder the user built in before
    raise UsageError(
        f"{what} is not built in {here}: run `sma-cosim build` in this folder to build the "
        f"catalogue into {here / DIST}, or run from {SSP_SOURCES.parent}"
    )


def ensure_built(
    fmus: tuple[str, ...] = (), ssp: bool = False, fmu_dir: Path | None = None, what: str = ""
):
    """Build what a command needs (FMUs into fmu_dir, or every SSP into dist/ssp) if it is
    not there yet."""
    fmu_dir = DIST_FMUS if fmu_dir is None else Path(fmu_dir)
    default = fmu_dir == DIST_FMUS
    missing = [n for n in fmus if not (fmu_dir / f"{n}.fmu").is_file()]
    unpacked = ssp and any(not (DIST_SSP / f"{n}.ssp").is_file() for n in LOOPS)
    if unpacked or (missing and default):
        check_may_build(what or (f"{DIST_SSP}" if unpacked else f"{fmu_dir}/{missing[0]}.fmu"))
    if unpacked:
        for path in build_all(fmu_dir):
            print(f"built {path}")
        pack_all(fmu_dir, DIST_SSP)
    elif missing:
        for path in build_all(fmu_dir, only=missing):
            print(f"built {path}")


def ssp_path(text: str) -> Path:
    """A .ssp file, an unpacked folder, or a catalogue name (dist/ssp/<name>.ssp, built)."""
    path = Path(text)
    if path.exists() or text not in LOOPS:
        return path
    ensure_built(ssp=True, what=f"{text} (a catalogue loop, {DIST_SSP / text}.ssp)")
    return repacked_if_stale(text)


def repacked_if_stale(name: str) -> Path:
    """dist/ssp/<name>.ssp, packed again first if an FMU it carries (`build --only`), its
    SSD (`write-ssp`) or a parameter set is newer: a run never uses stale FMUs silently."""
    target = DIST_SSP / f"{name}.ssp"
    ssd = SSP_SOURCES / f"{name}.ssd"
    sources = [ssd, *PARAMETERS.glob("*.ssv")]
    sources += [DIST_FMUS / f"{fmu}.fmu" for fmu in fmus_of(read_ssd(ssd))]
    newer = [s for s in sources if s.exists() and s.stat().st_mtime > target.stat().st_mtime]
    if newer:
        pack(ssd, DIST_FMUS, DIST_SSP)
        print(f"repacked {target} ({newer[0]} is newer)")
    return target

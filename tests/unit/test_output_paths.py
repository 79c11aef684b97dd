"""Every option that writes refuses a bad path with exit 2 and one stderr line naming the option
and the path, never a traceback, and leaves no temporary or half-written file behind.

The kinds of bad path: a regular file where a folder is needed (and a folder where a file is),
a path below a regular file (ENOTDIR: CI runs as root, so permission bits would not stop it),
and a full disk (/dev/full, an injected statvfs with no free block, a file-size limit that gives
EFBIG at write time, an injected ENOSPC). The benchmarks must refuse at parse time: the in-process
runs here would otherwise take minutes.
"""

from __future__ import annotations

import errno
import os
import re
import resource
import signal
import subprocess
import sys
import types
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest
from harpia.cli import main as harpia_main
from harpia.schemas.errors import InputError
from harpia.services.mesh import outpaths

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "tests" / "golden" / "campus_2goals_h1.0.mcap"
MISSION = ROOT / "tests" / "missions" / "campus_2goals.json"


def _direct(module: str, prefix: list[str] | None = None) -> Callable[[list[str]], int]:
    """A command run through its module's main() (commands outside `harpia`, e.g. the config
    generator), SystemExit from the parse-time check taken as its status."""

    def run(argv: list[str]) -> int:
        import importlib

        try:
            rc: int = importlib.import_module(module).main([*(prefix or []), *argv])
        except SystemExit as e:
            return int(e.code or 0)
        return rc

    return run


def _harpia(*head: str) -> Callable[[list[str]], int]:
    def run(argv: list[str]) -> int:
        with warnings.catch_warnings():
            # runpy warns when a benchmark module is already imported (another test did): harmless.
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                return harpia_main([*head, *argv])
            except SystemExit as e:  # a refusal at parse time, as argparse's own errors
                return int(e.code or 0)

    return run


# (name, command, option, the other arguments it needs, "dir" or "file")
COMMANDS: list[tuple[str, Callable[[list[str]], int], str, list[str], str]] = [
    ("run --out", _harpia("run"), "--out", ["--map", "campus", "--mission", str(MISSION)], "dir"),
    ("demo --out", _harpia("demo"), "--out", [], "dir"),
    ("replay --plot", _harpia("replay", str(GOLDEN)), "--plot", [], "file"),
    ("replay --foxglove-layout", _harpia("replay", str(GOLDEN)), "--foxglove-layout", [], "file"),
    ("plan --emit-pddl", _harpia("plan"), "--emit-pddl", ["--map", "campus", "--mission", str(MISSION)], "dir"),
    ("up --log-dir", _harpia("up"), "--log-dir", [], "dir"),
    ("bench table3 --out", _harpia("bench", "table3"), "--out", [], "dir"),
    ("bench table3 --runs-dir", _harpia("bench", "table3"), "--runs-dir", [], "dir"),
    ("bench paths --out", _harpia("bench", "paths"), "--out", [], "file"),
    ("bench planning --out", _harpia("bench", "planning"), "--out", [], "file"),
    ("bench fault --out", _harpia("bench", "fault"), "--out", [], "file"),
    ("bench vehicle --out", _harpia("bench", "vehicle"), "--out", [], "file"),
    ("bench mesh --out", _harpia("bench", "mesh"), "--out", [], "file"),
    ("bench recorder --out", _harpia("bench", "recorder"), "--out", [], "file"),
    ("bench fleet --report", _harpia("bench", "fleet"), "--report", [], "file"),
    ("bench fleet --work", _harpia("bench", "fleet"), "--work", [], "dir"),
    ("bench fleet run --work", _harpia("bench", "fleet", "run"), "--work", [], "dir"),
    ("bench selector --out", _harpia("bench", "selector"), "--out", [], "file"),
    (
        "fleet observe --out",
        _direct("harpia.bench.fleet", ["observe"]),
        "--out",
        ["--endpoint", "x"],
        "file",
    ),
    ("secure bench --out", _direct("harpia.bench.secure"), "--out", [], "file"),
    ("paths train --out", _direct("harpia.bench.selector_train"), "--out", [], "file"),
    ("paths train --report", _direct("harpia.bench.selector_train"), "--report", [], "file"),
    (
        "gen_configs --out",
        _direct("harpia.deploy.secure.gen_configs"),
        "--out",
        ["--certs", ".", "--endpoint", "tls/127.0.0.1:7447"],
        "dir",
    ),
]


def _bad_paths(tmp: Path, kind: str) -> dict[str, tuple[str, str]]:
    """Bad path kind -> (path, what the message says)."""
    afile = tmp / "afile"
    afile.write_text("not a folder\n")
    adir = tmp / "adir"
    adir.mkdir()
    out = {"below a file": (str(afile / "sub" / ("x.md" if kind == "file" else "d")), "is a file, not a directory")}
    if kind == "dir":
        out["a file for a folder"] = (str(afile), "is a file, not a directory")
    else:
        out["a folder for a file"] = (str(adir), "is a directory, not a file")
        out["/dev/full"] = ("/dev/full", "No space left on device")
    return out


def _listing(tmp: Path) -> list[str]:
    return sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*"))


def _assert_one_line(err: str, option: str, path: str, says: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert option in lines[0] and path in lines[0] and says in lines[0], lines[0]
    assert "Traceback" not in err


@pytest.mark.parametrize(("name", "command", "option", "extra", "kind"), COMMANDS, ids=[c[0] for c in COMMANDS])
def test_every_writing_option_refuses_a_bad_path_at_parse_time(
    name: str,
    command: Callable[[list[str]], int],
    option: str,
    extra: list[str],
    kind: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    for case, (path, says) in _bad_paths(tmp_path, kind).items():
        before = _listing(tmp_path)
        rc = command([*extra, option, path])
        err = capsys.readouterr().err
        assert rc == 2, f"{name}, {case}: exit {rc}: {err}"
        _assert_one_line(err, option, path, says)
        assert _listing(tmp_path) == before, f"{name}, {case}: left files behind"


@pytest.mark.parametrize(("name", "command", "option", "extra", "kind"), COMMANDS, ids=[c[0] for c in COMMANDS])
def test_a_full_disk_is_refused_before_the_work(
    name: str,
    command: Callable[[list[str]], int],
    option: str,
    extra: list[str],
    kind: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A file system with no free block, as statvfs reports it, for the test's folder only (the
    # command's other output options keep their defaults, on the real disk).
    full = types.SimpleNamespace(f_bavail=0, f_blocks=1000, f_flag=0)
    real = os.statvfs
    monkeypatch.setattr(os, "statvfs", lambda p: full if str(p).startswith(str(tmp_path)) else real(p))
    path = str(tmp_path / ("out" if kind == "dir" else "out.md"))
    rc = command([*extra, option, path])
    err = capsys.readouterr().err
    assert rc == 2, f"{name}: exit {rc}: {err}"
    _assert_one_line(err, option, path, "No space left on device")
    assert _listing(tmp_path) == []


# ---- at write time: a file-size limit (EFBIG) in a subprocess ------------------------------------
def _limited(limit: int) -> None:
    # SIGXFSZ ignored: the write fails with EFBIG instead of the process being killed.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))


def _harpia_limited(args: list[str], cwd: Path, limit: int = 64) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "MPLCONFIGDIR": str(cwd / "mpl")}
    # matplotlib's font cache first, without the limit (else its warning is a second line).
    if "--plot" in args:
        subprocess.run([sys.executable, "-c", "import matplotlib.font_manager"], env=env, check=True, timeout=120)
    return subprocess.run(
        [sys.executable, "-m", "harpia", *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: _limited(limit),
        check=False,
    )


@pytest.mark.parametrize(
    ("option", "target", "extra"),
    [
        ("--foxglove-layout", "layout.json", ["replay", str(GOLDEN)]),
        ("--plot", "plot.png", ["replay", str(GOLDEN)]),
        ("--emit-pddl", "pddl", ["plan", "--map", "campus", "--mission", str(MISSION)]),
    ],
)
def test_a_write_that_hits_the_size_limit_is_one_line_and_leaves_nothing(
    option: str, target: str, extra: list[str], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "mpl").mkdir()
    r = _harpia_limited([*extra, option, str(out / target)], tmp_path)
    assert r.returncode == 2, r.stderr
    _assert_one_line(r.stderr, option, str(out / target), "File too large")
    left = [p.name for p in out.rglob("*") if p.is_file()]
    assert left == [], left  # no temporary file, no partial target


# ---- the writer itself --------------------------------------------------------------------------
def test_atomic_write_replaces_whole_and_keeps_the_umask_mode(tmp_path: Path) -> None:
    p = tmp_path / "r.md"
    p.write_text("old\n")
    assert outpaths.atomic_write_text("--out", str(p), "new\n") == str(p)
    assert p.read_text() == "new\n"
    umask = os.umask(0o022)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask
    assert [x.name for x in tmp_path.iterdir()] == ["r.md"]


def test_an_injected_enospc_keeps_the_old_file_and_removes_the_temporary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    p = tmp_path / "r.md"
    p.write_text("old\n")

    def full(_fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(InputError) as e:
        outpaths.atomic_write_text("--out", str(p), "new\n" * 1000)
    assert str(e.value) == f"--out {p}: cannot write: No space left on device"
    assert p.read_text() == "old\n"
    assert [x.name for x in tmp_path.iterdir()] == ["r.md"]


def test_a_failing_savefig_style_writer_leaves_nothing(tmp_path: Path) -> None:
    p = tmp_path / "plot.png"
    with (
        pytest.raises(InputError, match=r"--plot .*plot\.png: cannot write: File too large"),
        outpaths.atomic_path("--plot", str(p)) as tmp,
    ):
        Path(tmp).write_bytes(b"half")
        raise OSError(errno.EFBIG, os.strerror(errno.EFBIG))
    assert list(tmp_path.iterdir()) == []
    # Any other failure: the temporary file is removed too, the error not wrapped.
    with pytest.raises(ValueError, match="other"), outpaths.atomic_path("--plot", str(p)):
        raise ValueError("other")
    assert list(tmp_path.iterdir()) == []


def test_a_device_is_written_in_place_not_replaced(tmp_path: Path) -> None:
    assert outpaths.atomic_write_text("--out", "/dev/null", "x") == "/dev/null"
    assert Path("/dev/null").is_char_device()
    with pytest.raises(InputError, match="--out /dev/full: cannot write: No space left on device"):
        outpaths.atomic_write_text("--out", "/dev/full", "x")
    assert Path("/dev/full").is_char_device()


def test_writing_below_names_the_option_only_for_its_own_files(tmp_path: Path) -> None:
    says = re.escape(f"--out {tmp_path}: cannot write: Is a directory")
    with pytest.raises(InputError, match=says), outpaths.writing_below("--out", str(tmp_path)):
        open(tmp_path, "w").close()  # raises IsADirectoryError at once
    # A socket's error is not the option's fault: it goes on as it is.
    with pytest.raises(ConnectionRefusedError), outpaths.writing_below("--out", str(tmp_path)):
        raise ConnectionRefusedError(errno.ECONNREFUSED, "refused")

"""The two programs' command lines as a user on a board meets them (real entry-point scripts
in subprocesses): `--version` from the installed metadata, `gesture-daemon --help` with the
run flags, `gesture-daemon protocol path` and the `cantools decode` recipe it serves."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import cantools

BIN = Path(sys.executable).parent
RUN_FLAGS = (
    *("--config", "--transport", "--lcm-url", "--can-channel", "--source", "--profile"),
    *("--gain", "--models-dir", "--no-fetch", "--preview-port", "--check-config"),
)


def run(*argv: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / argv[0]), *argv[1:]], input=stdin, capture_output=True, text=True, timeout=120
    )


def test_version_of_both_programs_is_the_installed_distribution() -> None:
    for program in ("gesture-daemon", "gesture-sim"):
        result = run(program, "--version")
        assert result.returncode == 0, result.stderr
        assert result.stdout.strip() == f"{program} {version('gesture-teleop')} (gesture-teleop)"


def test_daemon_help_lists_the_subcommands_and_the_run_flags() -> None:
    result = run("gesture-daemon", "--help")
    assert result.returncode == 0, result.stderr
    text = result.stdout
    listed = {line.split()[0] for line in text.splitlines() if line.startswith("    ") and
              not line.startswith("     ")}  # fmt: skip
    assert {"run", "models", "record", "classify", "train", "calibrate", "protocol"} <= listed
    run_part = text[text.index("run options") :]
    for flag in RUN_FLAGS:
        assert flag in run_part, flag
    assert run("gesture-daemon", "-h").stdout == text
    # `run --help` is still the run parser's own help
    assert "--check-config" in run("gesture-daemon", "run", "--help").stdout


def test_protocol_path_points_at_the_installed_contract() -> None:
    both = run("gesture-daemon", "protocol", "path")
    assert both.returncode == 0, both.stderr
    labelled = dict(line.split(None, 1) for line in both.stdout.splitlines())
    dbc = Path(run("gesture-daemon", "protocol", "path", "--dbc").stdout.strip())
    lcm = Path(run("gesture-daemon", "protocol", "path", "--lcm").stdout.strip())
    assert labelled == {"dbc": str(dbc), "lcm": str(lcm)}
    assert dbc.name == "teleop.dbc" and dbc.is_file()
    assert len(cantools.database.load_file(str(dbc)).messages) >= 10
    assert sorted(p.name for p in lcm.glob("*.lcm"))  # the sources lcm-gen needs
    assert "header_t.lcm" in {p.name for p in lcm.glob("*.lcm")}
    bad = run("gesture-daemon", "protocol", "path", "--dbc", "--lcm")
    assert bad.returncode == 2 and "not allowed with" in bad.stderr


def test_candump_into_cantools_decode_with_the_printed_dbc() -> None:
    """`candump can0 | cantools decode $(gesture-daemon protocol path --dbc)`: a frame in
    candump's format, decoded by the cantools command line with the path the daemon prints."""
    dbc = run("gesture-daemon", "protocol", "path", "--dbc").stdout.strip()
    message = next(
        m for m in cantools.database.load_file(dbc).messages if m.name == "BASE_VELOCITY"
    )
    values = {s.name: 0 for s in message.signals} | {"V": 0.5}
    data = message.encode(values, strict=False)
    line = f"  can0  {message.frame_id:03X}   [{len(data)}]  {' '.join(f'{b:02X}' for b in data)}\n"
    result = run("cantools", "decode", dbc, stdin=line)
    assert result.returncode == 0, result.stderr
    assert "BASE_VELOCITY(" in result.stdout and "V: 0.5 m/s" in result.stdout, result.stdout

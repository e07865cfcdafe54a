"""The per-run job directory shared read-write with the guest, and the console markers.

The host writes ``run.sh`` (working directory, a clean environment, the command) into a
fresh directory that the guest mounts at ``/tmp/.ddr-vcan-vm``; the guest's init writes
the command's exit status to ``status`` there and also prints it as a marker line on the
serial console. Both carry a per-run nonce so output of the command cannot fake them.
"""
from __future__ import annotations

import os
import re
import secrets
import shlex
from dataclasses import dataclass, field
from pathlib import Path

#: Variables copied from the host environment into the guest when set there.
PASSTHROUGH = ("CI", "GITHUB_ACTIONS", "PYTEST_ADDOPTS", "HYPOTHESIS_PROFILE", "LANG", "LC_ALL")
#: Host-environment prefixes copied too (the project's own settings).
PASSTHROUGH_PREFIXES = ("DDR_",)
#: Status the guest init reports when its own setup (modules, mounts, vcan0) failed.
SETUP_FAILED = 125
GUEST_MPLCONFIGDIR = "/tmp/.matplotlib"
_MARKER = re.compile(r"@@DDR-VCAN-VM ([0-9a-f]+) (READY|STATUS) ([0-9.]+)@@")


def new_nonce() -> str:
    """A random hex token that ties the markers to this run [16 hex digits]."""
    return secrets.token_hex(8)


def guest_env(host_env: dict[str, str], venv: Path, extra: dict[str, str] | None = None) -> dict[str, str]:
    """The guest command's whole environment (it starts from nothing, never from PID 1's).

    ``DDR_CAN_BUS`` defaults to ``socketcan:vcan0``; ``extra`` (``--env``) wins over all.
    """
    env = {k: v for k, v in host_env.items()
           if k in PASSTHROUGH or k.startswith(PASSTHROUGH_PREFIXES)}
    env.setdefault("DDR_CAN_BUS", "socketcan:vcan0")
    env.setdefault("LANG", "C.UTF-8")
    env.update({
        "PATH": f"{venv}/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin",
        "HOME": "/tmp",
        "TMPDIR": "/tmp",
        "TERM": "dumb",  # the console is a tty: no colour escapes in the host's log
        "PYTHONDONTWRITEBYTECODE": "1",  # the repo is read-only in the guest
        "PYTHONUNBUFFERED": "1",
        "HYPOTHESIS_STORAGE_DIRECTORY": "/tmp/.hypothesis",
        "MPLBACKEND": "Agg",
        "MPLCONFIGDIR": GUEST_MPLCONFIGDIR,
        "DDR_VCAN_VM_GUEST": "1",
    })
    env.update(extra or {})
    return env


def run_script(cwd: Path, env: dict[str, str], command: list[str],
               seeds: list[tuple[Path, Path]] = ()) -> str:
    """The ``run.sh`` text: copy ``seeds`` (src, dst), cd, exec the command with exactly ``env``.

    Seeds are best effort (a cache the guest would otherwise rebuild slowly).
    """
    if not command:
        raise ValueError("empty command")
    assigns = " ".join(shlex.quote(f"{k}={v}") for k, v in sorted(env.items()))
    lines = ["#!/bin/sh",
             "# written by tools/vcan-vm for one run; executed by the guest init in the chroot"]
    for src, dst in seeds:
        lines.append(f"mkdir -p {shlex.quote(str(dst))} && cp -R {shlex.quote(str(src))}/. "
                     f"{shlex.quote(str(dst))} 2>/dev/null")
    lines += [f"cd {shlex.quote(str(cwd))} || exit {SETUP_FAILED}",
              f"exec /usr/bin/env -i {assigns} {shlex.join(command)}"]
    return "\n".join(lines) + "\n"


def matplotlib_seed(host_env: dict[str, str]) -> list[tuple[Path, Path]]:
    """The host's matplotlib cache -> the guest's MPLCONFIGDIR, if the host has one.

    Without it the guest builds the font cache on first import, slowly under tcg.
    """
    if "MPLCONFIGDIR" in host_env:
        src = Path(host_env["MPLCONFIGDIR"])
    else:
        base = host_env.get("XDG_CACHE_HOME") or os.path.join(host_env.get("HOME", "/root"), ".cache")
        src = Path(base) / "matplotlib"
    return [(src, Path(GUEST_MPLCONFIGDIR))] if src.is_dir() else []


def under_tmp(paths) -> list[str]:
    """The paths below ``/tmp`` (the guest covers /tmp with a tmpfs, so they must be re-shown)."""
    out = set()
    for p in paths:
        p = os.path.realpath(p)
        if p.startswith("/tmp/"):
            out.add(p)
    return sorted(out)


def write_job(job_dir: Path, cwd: Path, env: dict[str, str], command: list[str],
              seeds: list[tuple[Path, Path]] = (), keep_tmp: list[str] = ()) -> None:
    """Fill an empty job directory: ``run.sh`` and ``keep-tmp`` (one path a line)."""
    (job_dir / "run.sh").write_text(run_script(cwd, env, command, seeds))
    (job_dir / "keep-tmp").write_text("".join(f"{k}\n" for k in keep_tmp))
    os.chmod(job_dir / "run.sh", 0o755)


@dataclass
class ConsoleWatch:
    """Scans console lines for this run's markers.

    ``ready_uptime`` is the guest's uptime when the command started [s];
    ``status`` the command's exit status from the STATUS marker (None until seen).
    """

    nonce: str
    ready_uptime: float | None = None
    status: int | None = None
    _partial: str = field(default="", repr=False)

    def feed(self, text: str) -> None:
        """Take the next chunk of console text (chunks may split lines anywhere)."""
        lines = (self._partial + text).split("\n")
        self._partial = lines.pop()
        for line in lines:
            self._line(line)

    def close(self) -> None:
        """End of output: scan a last unterminated line."""
        if self._partial:
            self._line(self._partial)
            self._partial = ""

    def _line(self, line: str) -> None:
        m = _MARKER.search(line)
        if m is None or m.group(1) != self.nonce:
            return
        if m.group(2) == "READY":
            self.ready_uptime = float(m.group(3))
        elif self.status is None and m.group(3).isdigit():
            self.status = int(m.group(3))


def read_status(job_dir: Path) -> int | None:
    """The status the guest wrote to the job share, or None if missing or garbled."""
    try:
        text = (job_dir / "status").read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() and int(text) <= 255 else None

"""``tools/vcan-vm [options] [-- COMMAND ...]``: run COMMAND in a QEMU guest with vcan0 up.

Exit status: COMMAND's own status; 2 bad usage; 124 the guest timed out (killed);
125 the VM could not be prepared, did not boot, or its init failed before COMMAND ran.
Progress and timings go to stderr prefixed ``[vcan-vm]``; the guest console (kernel
warnings and COMMAND's output) streams to stdout.
"""
from __future__ import annotations

import argparse
import os
import re
import selectors
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from tools.vm import initramfs, job

ROOT = Path(__file__).resolve().parents[2]
INSTALL_DEPS = Path(__file__).with_name("install-deps.sh")
DEFAULT_COMMAND = ["python", "-m", "pytest", "-m", "vcan", "hil_tests", "-q", "-p", "no:cacheprovider"]
CHECK_COMMAND = ["ip", "-details", "link", "show", "vcan0"]
DEFAULT_TIMEOUT_S = 40 * 60
TIMED_OUT = 124
VM_FAILED = job.SETUP_FAILED
_ESCAPES = re.compile(rb"\x1b(\[[0-9;?]*[A-Za-z]|c)")


class VMError(RuntimeError):
    """The VM could not run the command: setup, qemu start, or no status came back."""


@dataclass
class RunResult:
    """What a guest run gave back. Times [s] on the host's monotonic clock."""

    status: int | None
    qemu_status: int | None
    boot_s: float | None  # qemu start -> READY marker (the command starts)
    total_s: float  # qemu start -> qemu exit
    timed_out: bool = False
    command_s: float | None = None  # READY -> STATUS marker


def log(msg: str) -> None:
    sys.stderr.write(f"[vcan-vm] {msg}\n")
    sys.stderr.flush()


def _positive(kind):
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (v > 0 and v < float("inf")):
            raise argparse.ArgumentTypeError(f"{text!r} must be positive and finite")
        return v
    return parse


def _env_pair(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not name or not name.replace("_", "a").isalnum() or name[0].isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=VALUE or NAME")
    if not sep:  # NAME alone: the host's value
        if name not in os.environ:
            raise argparse.ArgumentTypeError(f"{name} is not set on the host")
        value = os.environ[name]
    return name, value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tools/vcan-vm",
        usage="tools/vcan-vm [options] [-- COMMAND ...]",
        description="Boot a throwaway QEMU (tcg) guest whose root is the host's, read-only "
                    "over 9p, with SocketCAN vcan0 up; run COMMAND there from the repo "
                    "(default: the vcan suite) and exit with its status.",
        epilog="exit status: COMMAND's; 2 bad usage; 124 timeout; 125 VM failure.",
    )
    p.add_argument("--check", action="store_true",
                   help="boot, show vcan0 (ip -details link show vcan0), exit")
    p.add_argument("--timeout", type=_positive(float),  # a str default goes through type too
                   default=os.environ.get("DDR_VCAN_VM_TIMEOUT", str(DEFAULT_TIMEOUT_S)),
                   help="kill the guest after this long [s] (default 2400, env DDR_VCAN_VM_TIMEOUT)")
    p.add_argument("--memory", type=_positive(int), default=2048, help="guest RAM [MiB] (default 2048)")
    p.add_argument("--smp", type=_positive(int), default=2, help="guest CPUs (default 2)")
    p.add_argument("--cwd", type=Path, default=ROOT, help="working directory in the guest (default: repo)")
    p.add_argument("--env", type=_env_pair, action="append", default=[], metavar="NAME[=VALUE]",
                   help="set a variable in the guest (NAME alone copies the host's); repeatable")
    p.add_argument("--no-install", action="store_true",
                   help="do not run tools/vm/install-deps.sh (env DDR_VCAN_VM_NO_INSTALL=1)")
    p.add_argument("--keep-job", action="store_true", help="keep the job directory for debugging")
    p.add_argument("--auto", action="store_true",
                   help="run COMMAND on this host instead when it has SocketCAN vcan0 "
                        "(present, or created now with ip link); else in the VM")
    return p


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """(options, command). Everything after the first ``--`` is the command."""
    if "--" in argv:
        i = argv.index("--")
        opts, command = argv[:i], argv[i + 1:]
        if not command:
            parser().error("nothing after --")
    else:
        opts, command = argv, []
    args = parser().parse_args(opts)
    if args.check and command:
        parser().error("--check takes no COMMAND")
    if args.check:
        command = list(CHECK_COMMAND)
    return args, command or list(DEFAULT_COMMAND)


def venv_dir() -> Path:
    return Path(os.environ.get("DDR_VENV", ROOT / ".venv"))


def cache_dir() -> Path:
    return Path(os.environ.get("DDR_VCAN_VM_CACHE", ROOT / ".vm"))


def qemu_argv(kernel: Path, initrd: Path, job_dir: Path, nonce: str, memory_mib: int, smp: int) -> list[str]:
    """The qemu command line: tcg (KVM hung at boot on the reference host), no NIC, serial on stdio."""
    qemu = os.environ.get("DDR_VCAN_VM_QEMU", "qemu-system-x86_64")
    # mitigations=off: KPTI's page-table switch per syscall flushes tcg's soft TLB (slow).
    cmdline = (f"console=ttyS0 panic=-1 quiet loglevel=4 mitigations=off "
               f"{os.environ.get('DDR_VCAN_VM_APPEND', '')} ddrvm_nonce={nonce}")
    return [
        qemu, "-accel", "tcg", "-cpu", "max", "-m", str(memory_mib), "-smp", str(smp),
        "-nographic", "-no-reboot", "-nic", "none",
        "-kernel", str(kernel), "-initrd", str(initrd), "-append", cmdline,
        "-virtfs", "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap",
        "-virtfs", f"local,path={job_dir},mount_tag=ddrjob,security_model=none",
    ]


def install_deps() -> None:
    r = subprocess.run(["bash", str(INSTALL_DEPS)], stdout=sys.stderr)
    if r.returncode != 0:
        raise VMError(f"installing the VM's packages failed ({INSTALL_DEPS} exit {r.returncode})")


class ConsoleStream:
    """Forwards guest console bytes to ``out`` without ``\\r``.

    Up to the line holding ``ready`` (the READY marker: the command starts) it forwards
    whole lines with terminal escapes removed: SeaBIOS resets the terminal and turns off
    line wrap, and qemu hands that over a few bytes at a time, so escapes arrive split
    across reads. After it, bytes pass as they come.
    """

    def __init__(self, out, ready: bytes) -> None:
        self.out = out
        self.ready = ready
        self.pending = b""
        self.raw = False

    def write(self, chunk: bytes) -> None:
        chunk = chunk.replace(b"\r", b"")
        if not self.raw:
            self.pending += chunk
            chunk = b""
            while not self.raw:
                line, sep, rest = self.pending.partition(b"\n")
                if not sep:
                    break
                self.out.write(_strip(line + sep))
                self.pending = rest
                if self.ready in line:
                    self.raw, chunk, self.pending = True, rest, b""
        self.out.write(chunk)
        self.out.flush()

    def close(self) -> None:
        if self.pending:
            self.out.write(_strip(self.pending))
            self.pending = b""
        self.out.flush()


def _strip(text: bytes) -> bytes:
    return _ESCAPES.sub(b"", text.replace(b"\x1bc", b"\n"))  # a terminal reset starts a new line


def run_vm(argv: list[str], nonce: str, timeout_s: float, out=None) -> RunResult:
    """Start qemu, stream its console to ``out`` (bytes, ``\\r`` removed), watch for markers."""
    console = ConsoleStream(out or sys.stdout.buffer, f"@@DDR-VCAN-VM {nonce} READY".encode())
    watch = job.ConsoleWatch(nonce)
    t0 = time.monotonic()
    boot_s = command_s = None
    try:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT)
    except OSError as e:
        raise VMError(f"cannot start {argv[0]}: {e}") from None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    timed_out = False
    try:
        while True:
            left = t0 + timeout_s - time.monotonic()
            if left <= 0:
                timed_out = True
                break
            if not sel.select(min(left, 1.0)):
                continue
            chunk = os.read(proc.stdout.fileno(), 65536)
            if not chunk:
                break
            console.write(chunk)
            watch.feed(chunk.decode("utf-8", "replace"))
            if boot_s is None and watch.ready_uptime is not None:
                boot_s = time.monotonic() - t0
            if command_s is None and boot_s is not None and watch.status is not None:
                command_s = time.monotonic() - t0 - boot_s
    finally:
        sel.close()
        if proc.poll() is None:
            _stop(proc, grace_s=0 if timed_out else 30)
        proc.stdout.close()
    console.close()
    watch.close()
    return RunResult(watch.status, proc.wait(), boot_s, time.monotonic() - t0, timed_out, command_s)


def _stop(proc: subprocess.Popen, grace_s: float) -> None:
    try:
        proc.wait(grace_s)  # the guest powered off and qemu is exiting
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def main(argv: list[str] | None = None) -> int:
    try:
        args, command = parse_args(list(sys.argv[1:] if argv is None else argv))
    except SystemExit as e:
        return int(e.code or 0) if isinstance(e.code, int) else 2
    try:
        return _run(args, command)
    except (VMError, initramfs.VMSetupError, OSError) as e:
        log(f"error: {e}")
        return VM_FAILED
    except KeyboardInterrupt:
        log("interrupted")
        return 130


def host_has_vcan(sys_net: Path = Path("/sys/class/net"), channel: str = "vcan0") -> bool:
    """True if this kernel has ``channel`` up, bringing it up (or creating it) if it can."""
    steps = [["ip", "link", "set", channel, "up"]]
    if not (sys_net / channel).exists():
        steps.insert(0, ["ip", "link", "add", "dev", channel, "type", "vcan"])
    for step in steps:
        try:
            if subprocess.run(step, capture_output=True).returncode != 0:
                return False
        except OSError:  # no ip at all
            return False
    return True


def run_native(args: argparse.Namespace, command: list[str]) -> int:
    """COMMAND on this host with the guest's variables that matter (bus, venv on PATH)."""
    env = dict(os.environ)
    env.setdefault("DDR_CAN_BUS", "socketcan:vcan0")
    env["PATH"] = f"{venv_dir()}/bin:{env.get('PATH', '/usr/bin:/bin')}"
    env.update(dict(args.env))
    log(f"this host has SocketCAN vcan0: running natively: {' '.join(command)}")
    try:
        return subprocess.run(command, cwd=args.cwd, env=env, timeout=args.timeout).returncode
    except subprocess.TimeoutExpired:
        log(f"error: timed out after {args.timeout:.0f} s")
        return TIMED_OUT
    except FileNotFoundError as e:
        log(f"error: {e}")
        return 127


def _run(args: argparse.Namespace, command: list[str]) -> int:
    if args.auto and host_has_vcan():
        return run_native(args, command)
    if not (args.no_install or os.environ.get("DDR_VCAN_VM_NO_INSTALL") == "1"):
        install_deps()
    t = time.monotonic()
    kernel, kver = initramfs.find_kernel(version=os.environ.get("DDR_VCAN_VM_KVER"))
    initrd, built = initramfs.build(cache_dir(), kver)
    log(f"kernel {kernel}, initramfs {initrd} ({'built' if built else 'cached'}, "
        f"{time.monotonic() - t:.1f} s)")
    nonce = job.new_nonce()
    job_dir = Path(tempfile.mkdtemp(prefix="ddr-vcan-vm-"))
    try:
        env = job.guest_env(dict(os.environ), venv_dir(), dict(args.env))
        job.write_job(job_dir, args.cwd.resolve(), env, command, job.matplotlib_seed(dict(os.environ)),
                      job.under_tmp([args.cwd, ROOT, venv_dir()]))
        log(f"booting (tcg, {args.smp} cpu, {args.memory} MiB, timeout {args.timeout:.0f} s): "
            f"{' '.join(command)}")
        res = run_vm(qemu_argv(kernel, initrd, job_dir, nonce, args.memory, args.smp),
                     nonce, args.timeout)
        file_status = job.read_status(job_dir)
    finally:
        if args.keep_job:
            log(f"job directory kept: {job_dir}")
        else:
            shutil.rmtree(job_dir, ignore_errors=True)
    return report(res, file_status)


def report(res: RunResult, file_status: int | None) -> int:
    """Log the outcome and choose the exit status (the status file wins over the marker)."""
    boot = f"{res.boot_s:.1f} s" if res.boot_s is not None else "not reached"
    if res.timed_out:
        log(f"error: timed out after {res.total_s:.0f} s (boot {boot}); guest killed")
        return TIMED_OUT
    status = file_status if file_status is not None else res.status
    if status is None:
        log(f"error: the VM exited (qemu status {res.qemu_status}) without reporting a status "
            f"(boot {boot}); see the console output above")
        return VM_FAILED
    if res.boot_s is None:
        log(f"error: the guest's setup failed before the command ran (status {status})")
        return VM_FAILED if status == 0 else status
    command = f"{res.command_s:.1f} s" if res.command_s is not None else "?"
    log(f"boot {res.boot_s:.1f} s, command {command}, total {res.total_s:.1f} s, exit status {status}")
    return status

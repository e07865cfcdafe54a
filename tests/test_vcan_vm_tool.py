"""Host-side tests of tools/vcan-vm: everything except booting the real guest.

Argument handling, the guest environment and run script (executed here with /bin/sh),
console markers and exit-status plumbing (with a fake qemu), module ordering, the cpio
archive (read back with an independent reader), and the smoke suite's CI behaviour.
"""
from __future__ import annotations

import gzip
import io
import lzma
import os
import re
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tools.vm import initramfs, job, launcher

REPO = Path(__file__).resolve().parents[1]
ENTRY = REPO / "tools" / "vcan-vm"

# modules.dep of Debian's 6.1.0-58-amd64 for what the guest needs (kernel/… paths).
MODULES_DEP = """\
kernel/drivers/virtio/virtio_ring.ko:
kernel/drivers/virtio/virtio.ko: kernel/drivers/virtio/virtio_ring.ko
kernel/drivers/virtio/virtio_pci_modern_dev.ko:
kernel/drivers/virtio/virtio_pci_legacy_dev.ko:
kernel/drivers/virtio/virtio_pci.ko: kernel/drivers/virtio/virtio_pci_legacy_dev.ko kernel/drivers/virtio/virtio_pci_modern_dev.ko kernel/drivers/virtio/virtio.ko kernel/drivers/virtio/virtio_ring.ko
kernel/fs/netfs/netfs.ko:
kernel/fs/fscache/fscache.ko: kernel/fs/netfs/netfs.ko
kernel/net/9p/9pnet.ko:
kernel/net/9p/9pnet_virtio.ko: kernel/net/9p/9pnet.ko kernel/drivers/virtio/virtio.ko kernel/drivers/virtio/virtio_ring.ko
kernel/fs/9p/9p.ko: kernel/net/9p/9pnet.ko kernel/fs/fscache/fscache.ko kernel/fs/netfs/netfs.ko
kernel/net/can/can.ko:
kernel/net/can/can-raw.ko: kernel/net/can/can.ko
kernel/drivers/net/can/dev/can-dev.ko:
kernel/drivers/net/can/vcan.ko: kernel/drivers/net/can/dev/can-dev.ko
kernel/drivers/net/dummy.ko:
"""
GUEST_MODULES = {"virtio_ring", "virtio", "virtio_pci_modern_dev", "virtio_pci_legacy_dev", "virtio_pci",
                 "netfs", "fscache", "9pnet", "9pnet_virtio", "9p", "can", "can_raw", "can_dev", "vcan"}


def _elf(interp: bool) -> bytes:
    """A minimal ELF64 LE header with one program header: PT_INTERP (3) or PT_LOAD (1)."""
    head = bytearray(64)
    head[:6] = b"\x7fELF\x02\x01"
    struct.pack_into("<Q", head, 0x20, 64)          # e_phoff
    struct.pack_into("<HH", head, 0x36, 56, 1)      # e_phentsize, e_phnum
    ph = bytearray(56)
    struct.pack_into("<I", ph, 0, 3 if interp else 1)
    return bytes(head + ph)


@pytest.fixture
def kernel_tree(tmp_path):
    """A fake /lib/modules/<ver> (one module .ko.xz-compressed) and a static busybox."""
    ver = "6.1.0-58-amd64"
    mods = tmp_path / "modules" / ver
    for line in MODULES_DEP.splitlines():
        rel = line.split(":")[0]
        f = mods / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_bytes(f"module {rel}".encode())
    dep = MODULES_DEP
    vcan = mods / "kernel/drivers/net/can/vcan.ko"
    (mods / "kernel/drivers/net/can/vcan.ko.xz").write_bytes(lzma.compress(b"the vcan module"))
    vcan.unlink()
    (mods / "modules.dep").write_text(dep.replace("can/vcan.ko:", "can/vcan.ko.xz:"))
    busybox = tmp_path / "busybox"
    busybox.write_bytes(_elf(interp=False) + b"busybox body")
    busybox.chmod(0o755)
    return tmp_path / "modules", ver, busybox


def _read_newc(data: bytes) -> dict[str, tuple[int, tuple[int, int], bytes]]:
    """name -> (mode, (rdevmajor, rdevminor), data): an independent newc reader."""
    out, pos = {}, 0
    while True:
        assert data[pos:pos + 6] == b"070701", f"bad magic at {pos}"
        f = [int(data[pos + 6 + 8 * i: pos + 14 + 8 * i], 16) for i in range(13)]
        mode, size, rmaj, rmin, namesize = f[1], f[6], f[9], f[10], f[11]
        name = data[pos + 110: pos + 110 + namesize - 1].decode()
        pos = (pos + 110 + namesize + 3) & ~3
        if name == "TRAILER!!!":
            assert not data[pos:].strip(b"\0")
            return out
        out[name] = (mode, (rmaj, rmin), data[pos:pos + size])
        pos = (pos + size + 3) & ~3


# -- arguments ---------------------------------------------------------------------------

def test_no_arguments_runs_the_vcan_suite():
    args, command = launcher.parse_args([])
    assert command == ["python", "-m", "pytest", "-m", "vcan", "hil_tests", "-q", "-p", "no:cacheprovider"]
    assert args.timeout == 2400 and args.memory == 2048 and args.smp == 2 and not args.auto


def test_check_runs_ip_link_show_vcan0():
    _, command = launcher.parse_args(["--check"])
    assert command == ["ip", "-details", "link", "show", "vcan0"]


def test_everything_after_double_dash_is_the_command():
    args, command = launcher.parse_args(["--timeout", "5", "--", "sh", "-c", "exit 3", "--check"])
    assert command == ["sh", "-c", "exit 3", "--check"] and args.timeout == 5 and not args.check


@pytest.mark.parametrize("argv", [
    ["--check", "--", "ls"], ["--"], ["--timeout", "nan"], ["--timeout", "0"], ["--timeout", "-1"],
    ["--timeout", "inf"], ["--memory", "0"], ["--env", "1BAD=x"], ["--env", "=x"], ["--bogus"],
    ["--env", "DDR_SURELY_UNSET_XYZ"],
])
def test_bad_usage_exits_2_before_any_vm_work(argv, monkeypatch):
    monkeypatch.delenv("DDR_SURELY_UNSET_XYZ", raising=False)
    monkeypatch.setattr(launcher, "_run", lambda *a: pytest.fail("must not start"))
    assert launcher.main(argv) == 2


def test_timeout_default_comes_from_the_environment(monkeypatch):
    monkeypatch.setenv("DDR_VCAN_VM_TIMEOUT", "90")
    assert launcher.parse_args([])[0].timeout == 90.0
    monkeypatch.setenv("DDR_VCAN_VM_TIMEOUT", "soon")
    assert launcher.main([]) == 2


def test_env_option_takes_pairs_or_copies_the_host_value(monkeypatch):
    monkeypatch.setenv("DDR_X_COPY", "from host")
    args, _ = launcher.parse_args(["--env", "A=1=2", "--env", "DDR_X_COPY", "--env", "EMPTY="])
    assert dict(args.env) == {"A": "1=2", "DDR_X_COPY": "from host", "EMPTY": ""}


def test_entry_point_prints_help_and_rejects_bad_input():
    ok = subprocess.run([sys.executable, str(ENTRY), "--help"], capture_output=True, text=True)
    assert ok.returncode == 0 and "-- COMMAND" in ok.stdout
    bad = subprocess.run([sys.executable, str(ENTRY), "--timeout", "nan"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--timeout" in bad.stderr and bad.stdout == ""
    assert os.access(ENTRY, os.X_OK)


# -- guest environment and run script -------------------------------------------------------

def test_guest_env_passes_ci_and_project_settings_only():
    host = {"CI": "true", "DDR_FOO": "1", "SECRET_TOKEN": "x", "PATH": "/host", "HOME": "/root",
            "PYTHONPATH": "/elsewhere"}
    env = job.guest_env(host, Path("/work/main/.venv"))
    assert env["CI"] == "true" and env["DDR_FOO"] == "1"
    assert "SECRET_TOKEN" not in env and "PYTHONPATH" not in env
    assert env["DDR_CAN_BUS"] == "socketcan:vcan0"
    assert env["PYTHONDONTWRITEBYTECODE"] == "1" and env["HOME"] == "/tmp"
    assert env["PATH"].split(":")[0] == "/work/main/.venv/bin"


def test_guest_env_keeps_a_given_bus_and_extra_wins():
    env = job.guest_env({"DDR_CAN_BUS": "socketcan:vcan1"}, Path("/v"), {"HOME": "/x"})
    assert env["DDR_CAN_BUS"] == "socketcan:vcan1" and env["HOME"] == "/x"


def test_run_script_runs_the_command_with_exactly_the_env_and_its_status(tmp_path):
    env = {"PATH": os.environ["PATH"], "WEIRD": "a b'c\"$HOME`x`", "CI": "true"}
    command = ["sh", "-c", 'printf "%s|%s|%s\\n" "$WEIRD" "$1" "$(pwd)"; env | sort > env.txt; exit 7',
               "_", "arg with 'quotes' and $dollar"]
    job_dir = tmp_path / "job"
    job_dir.mkdir()
    job.write_job(job_dir, tmp_path, env, command)
    r = subprocess.run(["/bin/sh", str(job_dir / "run.sh")], capture_output=True, text=True,
                       env={"LEAK": "no"})
    assert r.returncode == 7
    assert r.stdout == f"a b'c\"$HOME`x`|arg with 'quotes' and $dollar|{tmp_path}\n"
    names = {line.split("=", 1)[0] for line in (tmp_path / "env.txt").read_text().splitlines()}
    assert "LEAK" not in names and {"WEIRD", "CI", "PATH"} <= names


def test_run_script_seeds_caches_and_fails_with_125_on_a_missing_cwd(tmp_path):
    src = tmp_path / "cache"
    src.mkdir()
    (src / "fontlist.json").write_text("{}")
    dst = tmp_path / "guest" / "mpl"
    script = job.run_script(tmp_path / "nowhere", {"PATH": "/usr/bin:/bin"}, ["true"], [(src, dst)])
    r = subprocess.run(["/bin/sh", "-c", script], capture_output=True)
    assert r.returncode == 125
    assert (dst / "fontlist.json").read_text() == "{}"


def test_paths_under_tmp_are_listed_for_the_guest_to_keep_visible(tmp_path):
    assert job.under_tmp(["/tmp/ci/repo", "/tmp/ci/repo", "/work/main", "/tmp", "/tmpfoo/x"]) == ["/tmp/ci/repo"]
    job.write_job(tmp_path, Path("/w"), {}, ["true"], keep_tmp=["/tmp/a b", "/tmp/c"])
    assert (tmp_path / "keep-tmp").read_text() == "/tmp/a b\n/tmp/c\n"
    job.write_job(tmp_path, Path("/w"), {}, ["true"])
    assert (tmp_path / "keep-tmp").read_text() == ""  # the guest init reads it in any case


def test_matplotlib_seed_only_when_the_host_has_a_cache(tmp_path):
    assert job.matplotlib_seed({"MPLCONFIGDIR": str(tmp_path / "none")}) == []
    assert job.matplotlib_seed({"XDG_CACHE_HOME": str(tmp_path)}) == []
    (tmp_path / "matplotlib").mkdir()
    assert job.matplotlib_seed({"XDG_CACHE_HOME": str(tmp_path)}) == [
        (tmp_path / "matplotlib", Path(job.GUEST_MPLCONFIGDIR))]


# -- markers and exit status -------------------------------------------------------------------

def test_console_watch_reads_markers_split_anywhere_and_ignores_other_runs():
    w = job.ConsoleWatch("abc123")
    text = ("boot noise\n@@DDR-VCAN-VM ffff00 STATUS 0@@\n@@DDR-VCAN-VM abc123 READY 4.33@@\n"
            "test output @@DDR-VCAN-VM abc123 STATUS 9\n@@DDR-VCAN-VM abc123 STATUS 3@@\n"
            "@@DDR-VCAN-VM abc123 STATUS 0@@")
    for i in range(0, len(text), 5):
        w.feed(text[i:i + 5])
    assert w.status == 3 and w.ready_uptime == 4.33
    w.close()
    assert w.status == 3  # the first full marker counts


def test_guest_init_markers_match_the_watch():
    init = initramfs.INIT_SCRIPT.read_text()
    ready = re.search(r'echo "(@@DDR-VCAN-VM \$NONCE READY [^"]*)"', init).group(1)
    status = re.search(r'echo "(@@DDR-VCAN-VM \$NONCE STATUS \$1@@)"', init).group(1)
    w = job.ConsoleWatch("0a1b")
    w.feed(ready.replace("$NONCE", "0a1b").replace("$(cut -d' ' -f1 /proc/uptime)", "7.5") + "\n")
    w.feed(status.replace("$NONCE", "0a1b").replace("$1", "42") + "\n")
    assert (w.ready_uptime, w.status) == (7.5, 42)


def test_read_status_accepts_only_a_byte_sized_integer(tmp_path):
    assert job.read_status(tmp_path) is None
    for text, want in (("7\n", 7), ("0", 0), ("255", 255), ("256", None), ("x", None), ("-1", None)):
        (tmp_path / "status").write_text(text)
        assert job.read_status(tmp_path) == want


@pytest.mark.parametrize("res, file_status, want", [
    (launcher.RunResult(3, 0, 10.0, 20.0, command_s=9.0), None, 3),     # marker only
    (launcher.RunResult(3, 0, 10.0, 20.0), 4, 4),                        # status file wins
    (launcher.RunResult(0, 0, 10.0, 20.0), None, 0),
    (launcher.RunResult(None, 0, 10.0, 20.0), None, 125),                # no status at all
    (launcher.RunResult(None, 1, None, 2.0), None, 125),                 # qemu died
    (launcher.RunResult(125, 0, None, 9.0), 125, 125),                   # guest setup failed
    (launcher.RunResult(0, 0, None, 9.0), None, 125),                    # status without READY
    (launcher.RunResult(None, -9, 5.0, 60.0, timed_out=True), None, 124),
])
def test_report_chooses_the_exit_status(res, file_status, want):
    assert launcher.report(res, file_status) == want


def _fake(tmp_path: Path, body: str) -> list[str]:
    script = tmp_path / "fake_qemu.py"
    script.write_text(textwrap.dedent(body))
    return [sys.executable, str(script)]


def test_run_vm_streams_output_and_reads_the_status(tmp_path):
    argv = _fake(tmp_path, r"""
        import sys
        w = sys.stdout.buffer.write
        w(b"\x1b"); sys.stdout.flush(); w(b"c\x1b[?7l\x1b[2JSeaBIOS\r\n")
        w(b"@@DDR-VCAN-VM a1 READY 3.5@@\r\n")
        w(b"\x1b[1mbold\x1b[0m from the command\r\n@@DDR-VCAN-VM a1 STATUS 6@@\r\n")
    """)
    out = io.BytesIO()
    res = launcher.run_vm(argv, "a1", timeout_s=120, out=out)
    assert (res.status, res.qemu_status, res.timed_out) == (6, 0, False)
    assert res.boot_s is not None and res.command_s is not None
    assert out.getvalue() == (b"\nSeaBIOS\n@@DDR-VCAN-VM a1 READY 3.5@@\n"
                              b"\x1b[1mbold\x1b[0m from the command\n@@DDR-VCAN-VM a1 STATUS 6@@\n")


def test_run_vm_kills_a_hung_guest_at_the_timeout(tmp_path):
    argv = _fake(tmp_path, """
        import sys, time
        print("@@DDR-VCAN-VM a2 READY 1.0@@", flush=True)
        time.sleep(600)
    """)
    res = launcher.run_vm(argv, "a2", timeout_s=1.0, out=io.BytesIO())
    assert res.timed_out and res.status is None and res.qemu_status != 0
    assert launcher.report(res, None) == 124


def test_run_vm_reports_a_missing_qemu(tmp_path):
    with pytest.raises(launcher.VMError, match="cannot start"):
        launcher.run_vm([str(tmp_path / "no-qemu")], "n3", 10, io.BytesIO())


FAKE_QEMU = r"""
    # Stands in for qemu + guest init: runs the job's run.sh on the host, reports like init.
    import re, subprocess, sys
    args = sys.argv[1:]
    nonce = re.search(r"ddrvm_nonce=(\w+)", args[args.index("-append") + 1]).group(1)
    shares = [a for a in args if a.startswith("local,")]
    job = re.search(r"path=([^,]+),mount_tag=ddrjob", " ".join(shares)).group(1)
    assert any("mount_tag=hostroot" in s and "readonly=on" in s for s in shares)
    assert "-no-reboot" in args and args[args.index("-accel") + 1] == "tcg"
    print(f"@@DDR-VCAN-VM {nonce} READY 2.0@@", flush=True)
    rc = subprocess.run(["/bin/sh", f"{job}/run.sh"]).returncode
    open(f"{job}/status", "w").write(f"{rc}\n")
    print(f"@@DDR-VCAN-VM {nonce} STATUS {rc}@@", flush=True)
"""


@pytest.fixture
def fake_vm(tmp_path, monkeypatch):
    """tools/vcan-vm's main() wired to FAKE_QEMU, no apt, no real kernel or initramfs."""
    script = tmp_path / "qemu"
    script.write_text(f"#!{sys.executable}\n" + textwrap.dedent(FAKE_QEMU))
    script.chmod(0o755)
    monkeypatch.setenv("DDR_VCAN_VM_QEMU", str(script))
    monkeypatch.setattr(launcher.initramfs, "find_kernel", lambda version=None: (Path("/k"), "v"))
    monkeypatch.setattr(launcher.initramfs, "build", lambda cache, kver: (Path("/i"), False))
    monkeypatch.setattr(launcher.job, "matplotlib_seed", lambda env: [])  # run.sh runs on this host
    return tmp_path


@pytest.mark.parametrize("code", [0, 1, 9, 124, 255])
def test_main_exits_with_the_guest_commands_status(fake_vm, code):
    assert launcher.main(["--no-install", "--", "sh", "-c", f"exit {code}"]) == code


def test_main_runs_in_the_repo_with_the_bus_variable(fake_vm, monkeypatch):
    monkeypatch.setenv("CI", "true")
    out = fake_vm / "seen.txt"
    cmd = f'echo "$(pwd) $DDR_CAN_BUS $CI $HOME $PYTHONDONTWRITEBYTECODE" > {out}'
    assert launcher.main(["--no-install", "--", "sh", "-c", cmd]) == 0
    assert out.read_text().split() == [str(REPO), "socketcan:vcan0", "true", "/tmp", "1"]


def test_main_fails_with_125_when_apt_install_fails(monkeypatch):
    monkeypatch.delenv("DDR_VCAN_VM_NO_INSTALL", raising=False)
    monkeypatch.setattr(launcher, "INSTALL_DEPS", Path("/nonexistent/install-deps.sh"))
    assert launcher.main(["--check"]) == 125


def test_auto_runs_natively_when_the_host_has_vcan(monkeypatch, tmp_path):
    monkeypatch.setattr(launcher, "host_has_vcan", lambda: True)
    monkeypatch.setattr(launcher, "install_deps", lambda: pytest.fail("no VM wanted"))
    monkeypatch.delenv("DDR_CAN_BUS", raising=False)
    out = tmp_path / "bus.txt"
    assert launcher.main(["--auto", "--", "sh", "-c", f'echo "$DDR_CAN_BUS" > {out}; exit 4']) == 4
    assert out.read_text() == "socketcan:vcan0\n"


def test_host_has_vcan_is_false_without_the_interface_or_ip(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no ip: cannot create it
    assert launcher.host_has_vcan(tmp_path) is False


# -- kernel, modules, initramfs ------------------------------------------------------------

def test_modules_load_after_their_dependencies(kernel_tree):
    root, ver, _ = kernel_tree
    order = [initramfs.module_name(p) for p in initramfs.resolve_modules(root / ver)]
    assert set(order) == GUEST_MODULES and len(order) == len(GUEST_MODULES)
    deps = {initramfs.module_name(a): [initramfs.module_name(d) for d in b.split()]
            for a, _, b in (line.partition(":") for line in MODULES_DEP.splitlines())}
    for i, m in enumerate(order):
        assert all(order.index(d) < i for d in deps[m]), (m, order)


def test_builtin_modules_are_not_loaded_and_missing_ones_are_an_error(kernel_tree):
    root, ver, _ = kernel_tree
    (root / ver / "modules.builtin").write_text("kernel/drivers/virtio/virtio.ko\nkernel/net/can/can.ko\n")
    order = [initramfs.module_name(p) for p in initramfs.resolve_modules(root / ver)]
    assert "virtio" not in order and "can" not in order and "can_raw" in order
    with pytest.raises(initramfs.VMSetupError, match="slcan"):
        initramfs.resolve_modules(root / ver, targets=("vcan", "slcan"))


def test_find_kernel_picks_the_newest_with_vcan(tmp_path):
    boot, mods = tmp_path / "boot", tmp_path / "modules"
    boot.mkdir()
    for ver, has_vcan in (("6.1.0-9-amd64", True), ("6.1.0-58-amd64", True), ("6.18.44-fc", False)):
        (boot / f"vmlinuz-{ver}").write_bytes(b"k")
        (mods / ver).mkdir(parents=True)
        (mods / ver / "modules.dep").write_text("kernel/drivers/net/can/vcan.ko:\n" if has_vcan else "")
    assert initramfs.find_kernel(boot, mods) == (boot / "vmlinuz-6.1.0-58-amd64", "6.1.0-58-amd64")
    assert initramfs.find_kernel(boot, mods, "6.1.0-9-amd64")[1] == "6.1.0-9-amd64"
    with pytest.raises(initramfs.VMSetupError, match="linux-image-amd64"):
        initramfs.find_kernel(boot, mods, "6.18.44-fc")


def test_static_elf_detection():
    assert initramfs.is_static_elf(_elf(interp=False))
    assert not initramfs.is_static_elf(_elf(interp=True))
    assert not initramfs.is_static_elf(b"#!/bin/sh\n" + bytes(100))


def test_dynamic_busybox_is_refused(tmp_path):
    bb = tmp_path / "busybox"
    bb.write_bytes(_elf(interp=True))
    bb.chmod(0o755)
    with pytest.raises(initramfs.VMSetupError, match="busybox-static"):
        initramfs.find_busybox([str(bb)])


def test_initramfs_holds_init_console_busybox_and_decompressed_modules(kernel_tree, tmp_path):
    root, ver, busybox = kernel_tree
    path, built = initramfs.build(tmp_path / "cache", ver, root, busybox)
    assert built and path.parent == tmp_path / "cache"
    files = _read_newc(gzip.decompress(path.read_bytes()))
    assert files["init"][2] == initramfs.INIT_SCRIPT.read_bytes() and files["init"][0] == 0o100755
    assert files["dev/console"][:2] == (0o020600, (5, 1))
    assert files["bin/busybox"][2] == busybox.read_bytes()
    for d in ("proc", "sys", "dev", "host", "tmp", "bin"):
        assert files[d][0] == 0o040755
    order = files["lib/modules/load.order"][2].decode().split()
    assert {n[:-3].replace("-", "_") for n in order} == GUEST_MODULES
    assert all(f"lib/modules/{n}" in files for n in order)
    assert files["lib/modules/vcan.ko"][2] == b"the vcan module"  # .ko.xz was decompressed
    assert files["lib/modules/can-raw.ko"][2] == b"module kernel/net/can/can-raw.ko"


def test_initramfs_is_reused_until_an_input_changes(kernel_tree, tmp_path):
    root, ver, busybox = kernel_tree
    init = tmp_path / "init.sh"
    init.write_text("#!/bin/busybox sh\n")
    first, built = initramfs.build(tmp_path / "c", ver, root, busybox, init)
    again, rebuilt = initramfs.build(tmp_path / "c", ver, root, busybox, init)
    assert built and not rebuilt and again == first
    init.write_text("#!/bin/busybox sh\necho changed\n")
    third, built3 = initramfs.build(tmp_path / "c", ver, root, busybox, init)
    assert built3 and third != first
    assert sorted((tmp_path / "c").iterdir()) == [third]  # the stale one is gone


def test_scripts_parse():
    assert subprocess.run(["sh", "-n", str(initramfs.INIT_SCRIPT)]).returncode == 0
    assert subprocess.run(["bash", "-n", str(launcher.INSTALL_DEPS)]).returncode == 0
    init = initramfs.INIT_SCRIPT.read_text()
    for tag in ("hostroot", "ddrjob"):  # the share names qemu_argv exports
        assert tag in init and any(tag in a for a in launcher.qemu_argv(
            Path("/k"), Path("/i"), Path("/j"), "n", 512, 1))


def test_install_deps_is_a_no_op_when_everything_is_installed(tmp_path):
    bin_ = tmp_path / "bin"
    bin_.mkdir()
    (bin_ / "dpkg-query").write_text("#!/bin/sh\necho 'install ok installed'\n")
    (bin_ / "apt-get").write_text(f"#!/bin/sh\ntouch {tmp_path}/apt-ran\n")
    (bin_ / "id").write_text("#!/bin/sh\necho 0\n")  # as root, whoever runs the tests
    for f in bin_.iterdir():
        f.chmod(0o755)
    env = {"PATH": f"{bin_}:/usr/bin:/bin"}
    assert subprocess.run(["bash", str(launcher.INSTALL_DEPS)], env=env).returncode == 0
    assert not (tmp_path / "apt-ran").exists()
    (bin_ / "dpkg-query").write_text("#!/bin/sh\nexit 1\n")  # nothing installed: apt runs
    r = subprocess.run(["bash", str(launcher.INSTALL_DEPS)], env=env, capture_output=True, text=True)
    assert (tmp_path / "apt-ran").exists() and "qemu-system-x86" in r.stderr


def test_qemu_command_line_is_tcg_headless_and_read_only():
    argv = launcher.qemu_argv(Path("/boot/vmlinuz-x"), Path("/c/i.gz"), Path("/tmp/j"), "feed", 3072, 2)
    joined = " ".join(argv)
    for part in ("-accel tcg", "-m 3072", "-smp 2", "-nographic", "-no-reboot", "-nic none",
                 "-kernel /boot/vmlinuz-x", "-initrd /c/i.gz", "ddrvm_nonce=feed", "console=ttyS0",
                 "local,path=/,mount_tag=hostroot,security_model=none,readonly=on",
                 "local,path=/tmp/j,mount_tag=ddrjob"):
        assert part in joined
    assert "kvm" not in joined


# -- the smoke suite without vcan0 ---------------------------------------------------------------

def _smoke(env_extra: dict[str, str]) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "DDR_CAN_BUS")}
    env.update(env_extra, DDR_CAN_BUS="socketcan:ddrnone0", PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "vcan",
                           str(REPO / "hil_tests" / "test_vcan_smoke.py")],
                          capture_output=True, text=True, env=env, cwd=REPO)


def test_smoke_suite_fails_under_ci_without_the_interface():
    r = _smoke({"CI": "true"})
    assert r.returncode == 1, r.stdout
    assert "CI=true and the vcan suite cannot run: no network interface ddrnone0" in r.stdout
    assert "skipped" not in r.stdout.splitlines()[-1]


def test_smoke_suite_skips_with_the_reason_outside_ci():
    r = _smoke({})
    assert r.returncode == 0, r.stdout
    assert re.search(r"\d+ skipped", r.stdout.splitlines()[-1]) and "run tools/vcan-vm" in r.stdout

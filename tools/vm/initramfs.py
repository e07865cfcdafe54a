"""Pick a guest kernel that has SocketCAN modules and build the busybox initramfs for it.

The initramfs holds only what PID 1 needs before it can chroot into the host's root
over virtio-9p: a static busybox, ``/init`` (``guest_init.sh``), ``/dev/console`` and the
kernel modules for virtio-pci, 9p and CAN (raw + vcan), decompressed, with a
``load.order`` file listing them dependencies first. Archives are cached by a key over
their inputs, so a rebuild happens only when the kernel, busybox or init script change.
"""
from __future__ import annotations

import gzip
import hashlib
import lzma
import os
import re
import struct
import subprocess
from dataclasses import dataclass
from pathlib import Path

#: Modules the guest needs; their dependencies are added from ``modules.dep``.
MODULE_TARGETS = ("virtio_pci", "9pnet_virtio", "9p", "can-raw", "vcan")
#: Bump when the archive layout changes so old cache entries are not reused.
FORMAT_VERSION = "1"
INIT_SCRIPT = Path(__file__).with_name("guest_init.sh")
BUSYBOX_CANDIDATES = ("/bin/busybox", "/usr/bin/busybox")
_KO_SUFFIXES = (".ko.xz", ".ko.zst", ".ko.gz", ".ko")


class VMSetupError(RuntimeError):
    """The VM cannot be prepared: no suitable kernel, a module missing, busybox dynamic.

    The message says what is missing and which package or setting provides it.
    """


@dataclass(frozen=True)
class Member:
    """One cpio entry: ``mode`` includes the file type bits; ``data`` only for files."""

    name: str
    mode: int
    data: bytes = b""
    rdev: tuple[int, int] = (0, 0)


def module_name(path: str) -> str:
    """Canonical module name of a ``modules.dep`` path (``-`` and ``_`` are the same)."""
    base = path.rsplit("/", 1)[-1]
    for suffix in _KO_SUFFIXES:
        if base.endswith(suffix):
            base = base[: -len(suffix)]
            break
    return base.replace("-", "_")


def resolve_modules(modules_dir: Path, targets=MODULE_TARGETS) -> list[str]:
    """Module paths (relative to ``modules_dir``) to insmod, every one after its deps.

    Targets built into the kernel (``modules.builtin``) need no file and are left out.
    Raises :class:`VMSetupError` if a target is neither a module nor built in.
    """
    deps: dict[str, tuple[str, list[str]]] = {}
    for line in (modules_dir / "modules.dep").read_text().splitlines():
        if ":" not in line:
            continue
        mod, _, rest = line.partition(":")
        deps[module_name(mod)] = (mod.strip(), rest.split())
    builtin_file = modules_dir / "modules.builtin"
    builtin = (
        {module_name(p) for p in builtin_file.read_text().split()} if builtin_file.exists() else set()
    )
    order: list[str] = []
    state: dict[str, str] = {}

    def visit(name: str) -> None:
        if state.get(name) == "done" or name in builtin:
            return
        if state.get(name) == "visiting":
            raise VMSetupError(f"module dependency cycle at {name} in {modules_dir}/modules.dep")
        if name not in deps:
            raise VMSetupError(
                f"kernel modules in {modules_dir} have no {name!r} (needs CONFIG_VIRTIO_PCI, "
                "CONFIG_NET_9P_VIRTIO, CONFIG_9P_FS, CONFIG_CAN_RAW, CONFIG_CAN_VCAN as =m or =y)"
            )
        state[name] = "visiting"
        path, needs = deps[name]
        # modules.dep lists dependencies so that the last one loads first.
        for dep in reversed(needs):
            visit(module_name(dep))
        state[name] = "done"
        order.append(path)

    for target in targets:
        visit(module_name(target))
    return order


def find_kernel(boot_dir: Path = Path("/boot"), modules_root: Path = Path("/lib/modules"),
                version: str | None = None) -> tuple[Path, str]:
    """(vmlinuz path, version) of the newest installed kernel that has the vcan module.

    ``version`` pins one (``DDR_VCAN_VM_KVER``). The running host kernel is not required
    to be that one (the host here has no CAN at all).
    """
    candidates = []
    for image in boot_dir.glob("vmlinuz-*"):
        ver = image.name[len("vmlinuz-"):]
        if version is not None and ver != version:
            continue
        dep = modules_root / ver / "modules.dep"
        if dep.exists() and re.search(r"/vcan\.ko", dep.read_text()):
            candidates.append((_version_key(ver), image, ver))
    if not candidates:
        what = f"version {version}" if version else "any version"
        raise VMSetupError(
            f"no kernel in {boot_dir} ({what}) with the vcan module under {modules_root}; "
            "install linux-image-amd64 (tools/vm/install-deps.sh)"
        )
    _, image, ver = max(candidates)
    return image, ver


def _version_key(ver: str) -> tuple:
    return tuple(int(p) if p.isdigit() else -1 for p in re.split(r"[.\-+]", ver))


def find_busybox(candidates=BUSYBOX_CANDIDATES) -> Path:
    """Path of a statically linked busybox (it must run before any library is mounted)."""
    for c in candidates:
        p = Path(c)
        if p.is_file() and os.access(p, os.X_OK):
            if not is_static_elf(p.read_bytes()):
                raise VMSetupError(f"{p} is dynamically linked; install busybox-static")
            return p
    raise VMSetupError(f"no busybox in {', '.join(candidates)}; install busybox-static")


def is_static_elf(data: bytes) -> bool:
    """True if ``data`` is a 64-bit little-endian ELF without a PT_INTERP (loader) header."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return False
    phoff, = struct.unpack_from("<Q", data, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    for i in range(phnum):
        p_type, = struct.unpack_from("<I", data, phoff + i * phentsize)
        if p_type == 3:  # PT_INTERP
            return False
    return True


def read_module(path: Path) -> bytes:
    """Bytes of a kernel module, decompressed (busybox insmod cannot read .xz/.zst)."""
    raw = path.read_bytes()
    if path.name.endswith(".ko.xz"):
        return lzma.decompress(raw)
    if path.name.endswith(".ko.gz"):
        return gzip.decompress(raw)
    if path.name.endswith(".ko.zst"):
        return subprocess.run(["zstd", "-dc", str(path)], check=True, capture_output=True).stdout
    return raw


def members(modules_dir: Path, module_paths: list[str], busybox: Path,
            init_script: Path = INIT_SCRIPT) -> list[Member]:
    """The initramfs entries, in archive order (directories before their contents)."""
    out = [Member(d, 0o040755) for d in ("bin", "dev", "proc", "sys", "host", "tmp", "lib",
                                         "lib/modules")]
    # The kernel opens /dev/console for PID 1 before /init runs; without it init has no stdout.
    out.append(Member("dev/console", 0o020600, rdev=(5, 1)))
    out.append(Member("bin/busybox", 0o100755, busybox.read_bytes()))
    out.append(Member("init", 0o100755, init_script.read_bytes()))
    names = []
    for rel in module_paths:
        name = rel.rsplit("/", 1)[-1]
        for suffix in _KO_SUFFIXES:
            if name.endswith(suffix):
                name = name[: -len(suffix)] + ".ko"
                break
        names.append(name)
        out.append(Member(f"lib/modules/{name}", 0o100644, read_module(modules_dir / rel)))
    out.append(Member("lib/modules/load.order", 0o100644, ("\n".join(names) + "\n").encode()))
    return out


def cpio_newc(entries: list[Member]) -> bytes:
    """A cpio archive in the "newc" format the kernel unpacks (``070701`` headers)."""
    chunks = []
    for ino, m in enumerate(entries + [Member("TRAILER!!!", 0)], start=1):
        name = m.name.encode() + b"\0"
        fields = (ino, m.mode, 0, 0, 2 if m.mode & 0o040000 else 1, 0, len(m.data),
                  0, 0, m.rdev[0], m.rdev[1], len(name), 0)
        header = b"070701" + b"".join(b"%08X" % f for f in fields) + name
        chunks += [header, b"\0" * (-len(header) % 4), m.data, b"\0" * (-len(m.data) % 4)]
    return b"".join(chunks)


def cache_key(kernel_version: str, inputs: list[Path]) -> str:
    """Hash over the kernel version, the format version and each input's size and mtime."""
    h = hashlib.sha256(f"{FORMAT_VERSION}\0{kernel_version}".encode())
    for p in inputs:
        st = p.stat()
        h.update(f"\0{p}\0{st.st_size}\0{st.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def build(cache_dir: Path, kernel_version: str, modules_root: Path = Path("/lib/modules"),
          busybox: Path | None = None, init_script: Path = INIT_SCRIPT) -> tuple[Path, bool]:
    """(path of the gzipped initramfs, True if it was built now rather than reused)."""
    modules_dir = modules_root / kernel_version
    busybox = busybox or find_busybox()
    paths = resolve_modules(modules_dir)
    key = cache_key(kernel_version, [busybox, init_script] + [modules_dir / p for p in paths])
    out = cache_dir / f"initramfs-{kernel_version}-{key}.cpio.gz"
    if out.exists():
        return out, False
    cache_dir.mkdir(parents=True, exist_ok=True)
    data = gzip.compress(cpio_newc(members(modules_dir, paths, busybox, init_script)), 6, mtime=0)
    tmp = out.with_name(f".{out.name}.{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, out)  # atomic: a concurrent run sees the old or the whole new file
    for stale in cache_dir.glob(f"initramfs-{kernel_version}-*.cpio.gz"):
        if stale != out:  # qemu has read its initrd at start: safe to drop
            stale.unlink(missing_ok=True)
    return out, True

#!/usr/bin/env bash
# Install what tools/vcan-vm needs (Debian/Ubuntu, apt). Idempotent: when every
# package is already installed it only asks dpkg and exits 0. Exit 1 with a
# one-line reason when it cannot install (no apt-get, not root and no sudo).
# DDR_VCAN_VM_KERNEL_PACKAGE overrides the kernel package (Ubuntu: linux-image-generic
# plus linux-modules-extra-* for vcan).
set -euo pipefail
PACKAGES=(qemu-system-x86 "${DDR_VCAN_VM_KERNEL_PACKAGE:-linux-image-amd64}" busybox-static can-utils iproute2)
missing=()
for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}\n' "$p" 2>/dev/null | grep -q '^install ok installed$' \
        || missing+=("$p")
done
[ "${#missing[@]}" -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
    echo "install-deps: no apt-get here; install ${missing[*]} by hand" >&2
    exit 1
fi
SUDO=()
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null; then SUDO=(sudo -n); else
        echo "install-deps: need root (or sudo) to install ${missing[*]}" >&2
        exit 1
    fi
fi
echo "[vcan-vm] installing ${missing[*]} (once)" >&2
# No recommends: the guest needs no GUI or firmware. INITRD=No: the kernel package's own
# initrd is never used (tools/vm builds one), so skip generating it.
"${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -q >&2
"${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive INITRD=No \
    apt-get install -y -q --no-install-recommends "${missing[@]}" >&2

#!/bin/busybox sh
# PID 1 of the tools/vcan-vm guest (busybox, in the initramfs).
# Loads the virtio/9p/CAN modules, mounts the host's root read-only over 9p, gives
# it a writable /tmp, /run, /dev, /proc, /sys, creates vcan0 and runs the job
# script the host wrote into the job share, chrooted into the host root (so the
# repo path and the venv's python are the host's). Every outcome ends with ONE
# marker line "@@DDR-VCAN-VM <nonce> STATUS <n>@@" on the console plus the status
# file in the job share, then power off (qemu runs with -no-reboot).
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
NONCE=$(sed -n 's/.*ddrvm_nonce=\([0-9a-f]*\).*/\1/p' /proc/cmdline)
JOB=/host/tmp/.ddr-vcan-vm
HOSTPATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
NINEP=trans=virtio,version=9p2000.L,msize=262144

finish() {
    echo "$1" > /job/status 2>/dev/null  # fails quietly if the share never mounted
    sync
    echo "@@DDR-VCAN-VM $NONCE STATUS $1@@"
    umount "$JOB" /job 2>/dev/null
    poweroff -f
    echo o > /proc/sysrq-trigger  # poweroff failed: ask the kernel directly
    sleep 10
}
fail() { echo "ddr-vcan-vm: guest setup failed: $*"; finish 125; }

for m in $(cat /lib/modules/load.order); do
    insmod "/lib/modules/$m" || fail "insmod $m"
done

mkdir -p /job /hosttmp
mount -t 9p -o "$NINEP" ddrjob /job || fail "mount the job share over 9p"
# The host root stays read-only; cache=loose because nothing in the guest writes it.
mount -t 9p -o "$NINEP,ro,cache=loose" hostroot /host || fail "mount host root over 9p"
mount -o bind /host/tmp /hosttmp || fail "keep the host's /tmp"
mount -t proc proc /host/proc || fail "mount /proc"
mount -t sysfs sysfs /host/sys || fail "mount /sys"
mount -t devtmpfs devtmpfs /host/dev || fail "mount /dev"
mkdir -p /host/dev/shm /host/dev/pts
mount -t tmpfs -o mode=1777 shm /host/dev/shm || fail "mount /dev/shm"
mount -t devpts devpts /host/dev/pts || fail "mount /dev/pts"
mount -t tmpfs -o mode=1777 tmp /host/tmp || fail "mount /tmp"
mount -t tmpfs -o mode=755 run /host/run || fail "mount /run"
mkdir -p "$JOB"
mount -o bind /job "$JOB" || fail "bind the job share"
# Host paths under /tmp the job needs (a repo or venv there), read-only as the rest.
while read -r keep; do
    mkdir -p "/host$keep" && mount -o bind "/hosttmp${keep#/tmp}" "/host$keep" \
        || fail "keep $keep visible"
done < /job/keep-tmp

ip link set lo up || fail "loopback up"
# The host's iproute2 (what the tests' own "ip" calls use); busybox 1.35's ip can
# create a vcan link too (verified), so it is the fallback when iproute2 is absent.
chroot /host /usr/bin/env -i PATH=$HOSTPATH sh -c \
    'ip link add dev vcan0 type vcan && ip link set vcan0 up' \
    || { ip link add dev vcan0 type vcan && ip link set vcan0 up; } || fail "create vcan0"

echo "@@DDR-VCAN-VM $NONCE READY $(cut -d' ' -f1 /proc/uptime)@@"
chroot /host /bin/sh /tmp/.ddr-vcan-vm/run.sh
finish $?

"""``tools/vcan-vm``: a throwaway QEMU guest with SocketCAN vcan0 for the vcan suite.

Stdlib only (it runs before and outside the venv as well as in it):

* :mod:`tools.vm.initramfs` -- pick a kernel with CAN modules, build the busybox initramfs
* :mod:`tools.vm.job` -- the per-run job directory (guest run script, status file, markers)
* :mod:`tools.vm.launcher` -- command line, qemu invocation, output streaming, exit status
"""

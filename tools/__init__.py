"""The workshop: benchmarks, numerical studies, the QEMU vcan launcher, fresh-clone wrappers (checkout only, not in the wheel)."""

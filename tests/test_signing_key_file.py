"""Issue 15, item 10: the signing key file: a regular file, mode 600, in one of two exact formats."""
import os
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddr_pursuit.bridge.mavlink.signing import load_key
from ddr_pursuit.controller.errors import ParameterError

KEY = bytes(range(100, 132))


def _write(tmp_path, data, mode=0o600, name="key"):
    p = tmp_path / name
    p.write_bytes(data)
    os.chmod(p, mode)
    return str(p)


@pytest.mark.parametrize("data", [KEY, KEY.hex().encode(), KEY.hex().upper().encode() + b"\n",
                                  KEY.hex().encode() + b"\r\n"])
def test_the_accepted_formats(tmp_path, data):
    assert load_key(_write(tmp_path, data)) == KEY


@pytest.mark.parametrize("data", [
    KEY.hex()[:32].encode(),            # 32 hex digits: a 16-byte key, not 32 raw bytes
    KEY.hex()[:32].encode() + b"\n",
    KEY.hex().encode() + b"\n\n",       # two newlines
    b" " + KEY.hex().encode(),          # leading blank
    KEY.hex()[:-1].encode() + b"g",     # not hex
    KEY + b"\n",                        # 33 bytes
    KEY[:31], b"", bytes(1000),
])
def test_everything_else_is_refused(tmp_path, data):
    with pytest.raises(ParameterError, match="signing key file"):
        load_key(_write(tmp_path, data))


def test_a_fifo_is_refused_without_blocking(tmp_path):
    path = str(tmp_path / "fifo")
    os.mkfifo(path, 0o600)
    out = []

    def load():
        try:
            load_key(path)
        except ParameterError as e:
            out.append(str(e))
    t = threading.Thread(target=load, daemon=True)
    t.start()
    t.join(5.0)
    assert not t.is_alive(), "load_key blocked on a FIFO"
    assert out and "not a regular file" in out[0]


def test_a_directory_and_a_device_are_refused(tmp_path):
    d = tmp_path / "dir"
    d.mkdir(mode=0o700)
    for p in (str(d), "/dev/null"):
        with pytest.raises(ParameterError):
            load_key(p)


def test_a_symlink_to_a_good_key_file_is_followed(tmp_path):
    target = _write(tmp_path, KEY)
    link = tmp_path / "link"
    link.symlink_to(target)
    assert load_key(str(link)) == KEY


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=80))
def test_any_content_is_a_key_or_a_parameter_error(tmp_path_factory, data):
    path = _write(tmp_path_factory.mktemp("k"), data)
    try:
        key = load_key(path)
    except ParameterError:
        return
    assert len(key) == 32

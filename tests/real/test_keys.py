"""Key files: the server makes its own pair on first start, clients are allowed one by one, nothing is overwritten."""
from __future__ import annotations

import subprocess
import sys

import pytest

from real.keys import KeyFileError, allow, client_keys, main, make_client, server_keys

from .twin_servers import ROOT, write_configs, free_port


def test_the_server_creates_its_keys_with_an_empty_allow_list_and_says_how_to_allow_a_client(tmp_path):
    cfg = write_configs(tmp_path, free_port(), realtime=False)
    proc = subprocess.Popen([sys.executable, "-m", "real.server", "--config", str(cfg)], cwd=ROOT,
                            stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        for line in proc.stderr:
            lines.append(line)
            if "serving the sim driver" in line:
                break
    finally:
        proc.terminate()
        proc.wait(20)
    text = "".join(lines)
    keys = tmp_path / "server_keys"
    assert (keys / "server.key").is_file() and (keys / "server.key_secret").is_file()
    assert list((keys / "allowed_clients").iterdir()) == []
    assert "no client is allowed yet" in text and "python -m real.keys client" in text
    assert (keys / "server.key_secret").stat().st_mode & 0o077 == 0  # the secret is private to its owner


def test_client_keys_are_made_allowed_and_never_overwritten(tmp_path):
    assert main(["client", "--out", str(tmp_path / "c"), "--server-keys", str(tmp_path / "s")]) == 0
    public, secret, server_public = client_keys(tmp_path / "c")
    assert server_public == server_keys(tmp_path / "s")[0]
    assert (tmp_path / "s" / "allowed_clients" / "c.key").is_file()
    with pytest.raises(KeyFileError, match="refusing to overwrite"):
        make_client(tmp_path / "c")
    with pytest.raises(KeyFileError, match="secret key"):
        allow(tmp_path / "s", tmp_path / "c" / "client.key_secret")
    (tmp_path / "junk.key").write_text("not a certificate")
    with pytest.raises(KeyFileError, match="not a ZeroMQ certificate"):
        allow(tmp_path / "s", tmp_path / "junk.key")
    assert main(["allow", "--server-keys", str(tmp_path / "s"), str(tmp_path / "missing.key")]) == 2


def test_a_client_without_keys_must_ask_for_plain_tcp(tmp_path):
    from real.client import BridgeClient, BridgeError
    with pytest.raises(BridgeError, match="--insecure"):
        BridgeClient("tcp://127.0.0.1:1")
    with pytest.raises(KeyFileError, match="client.key_secret"):
        BridgeClient("tcp://127.0.0.1:1", tmp_path)

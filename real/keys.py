"""CURVE key files for the bridge: the server's own pair, client pairs, and the server's allow-list.

Layout (ZeroMQ's certificate files, ``zmq.auth``):

    SERVER_KEYS/server.key, server.key_secret     created by the server on its first start
    SERVER_KEYS/allowed_clients/NAME.key           public keys of the clients it accepts
    CLIENT_KEYS/client.key, client.key_secret      a client's pair
    CLIENT_KEYS/server.key                         the server's public key, which the client checks

As sshd does with host keys, the server makes its pair when there is none and starts
with an empty allow-list. ``python -m real.keys client --out DIR`` makes a client pair;
``python -m real.keys allow --server-keys DIR CLIENT.key`` puts a client on the list (on
one machine, ``client --server-keys`` does both and copies the server's public key).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path

import zmq.auth

SERVER_NAME, CLIENT_NAME, ALLOWED = "server", "client", "allowed_clients"


class KeyFileError(ValueError):
    """A key file is missing or is not what it should be; the message names the file."""


def _load(path: Path, secret: bool) -> tuple[bytes, bytes | None]:
    """(public, secret) from a certificate file; ``secret`` demands the secret half be there."""
    kind = "secret" if secret else "public"
    if not path.is_file():
        raise KeyFileError(f"{kind} key file {path} does not exist")
    try:
        public, secret_key = zmq.auth.load_certificate(path)
    except (ValueError, OSError) as exc:
        raise KeyFileError(f"{path} is not a ZeroMQ certificate file ({exc})") from None
    if secret and secret_key is None:
        raise KeyFileError(f"{path} holds no secret key (it is a public key file)")
    return public, secret_key


def _create(directory: Path, name: str) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    _, secret_file = zmq.auth.create_certificates(directory, name)
    os.chmod(secret_file, 0o600)


def server_keys(directory: str | Path) -> tuple[bytes, bytes, Path, bool]:
    """(public, secret, allow-list folder, created): the server's pair, made on first use."""
    d = Path(directory).expanduser()
    created = not (d / f"{SERVER_NAME}.key_secret").exists()
    if created:
        _create(d, SERVER_NAME)
    (d / ALLOWED).mkdir(parents=True, exist_ok=True)
    public, secret = _load(d / f"{SERVER_NAME}.key_secret", secret=True)
    return public, secret, d / ALLOWED, created


def client_keys(directory: str | Path) -> tuple[bytes, bytes, bytes]:
    """(client public, client secret, server public) from a client's key folder."""
    d = Path(directory).expanduser()
    public, secret = _load(d / f"{CLIENT_NAME}.key_secret", secret=True)
    return public, secret, _load(d / f"{SERVER_NAME}.key", secret=False)[0]


def make_client(out: str | Path) -> Path:
    d = Path(out).expanduser()
    if (d / f"{CLIENT_NAME}.key_secret").exists():
        raise KeyFileError(f"{d} already holds a client key pair; refusing to overwrite it")
    _create(d, CLIENT_NAME)
    return d / f"{CLIENT_NAME}.key"


def allow(server_dir: str | Path, client_public: str | Path, name: str | None = None) -> Path:
    """Put a client's public key on the server's allow-list (the server picks it up within a second)."""
    src = Path(client_public).expanduser()
    _load(src, secret=False)
    if src.name.endswith(".key_secret"):
        raise KeyFileError(f"{src} is a secret key; give the client's public .key file")
    allowed = Path(server_dir).expanduser() / ALLOWED
    allowed.mkdir(parents=True, exist_ok=True)
    dst = allowed / f"{name or src.parent.name or 'client'}.key"
    tmp = dst.with_suffix(".key.tmp")  # the authenticator only reads *.key: never a half-copied file
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)
    return dst


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m real.keys", description="CURVE keys for the ZeroMQ bridge")
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("client", help="make a client key pair")
    c.add_argument("--out", required=True, help="client key folder")
    c.add_argument("--server-keys", help="the server's key folder on this machine: also copy its public key "
                                         "into --out and allow the new client")
    a = sub.add_parser("allow", help="put a client's public key on the server's allow-list")
    a.add_argument("--server-keys", required=True)
    a.add_argument("client_key", help="the client's public key file (client.key)")
    a.add_argument("--name", help="name on the allow-list (default: the client folder's name)")
    args = ap.parse_args(argv)
    try:
        if args.command == "client":
            public = make_client(args.out)
            print(f"client key pair written to {Path(args.out).expanduser()}")
            if args.server_keys:
                server_public = Path(args.server_keys).expanduser() / f"{SERVER_NAME}.key"
                server_keys(args.server_keys)
                shutil.copyfile(server_public, Path(args.out).expanduser() / f"{SERVER_NAME}.key")
                print(f"allowed as {allow(args.server_keys, public)}; the server's public key is in {args.out}")
            else:
                print(f"next: on the server, python -m real.keys allow --server-keys DIR {public}\n"
                      f"      and copy the server's server.key into {args.out}")
        else:
            print(f"allowed: {allow(args.server_keys, args.client_key, args.name)}")
    except KeyFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())

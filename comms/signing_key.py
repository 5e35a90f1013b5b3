"""The fleet's signing key: where a process finds it, and how one is made.

A key is 32 bytes, written as 64 hex digits (surrounding whitespace ignored;
a key file may also hold the line ``FLEET_SIGNING_KEY=<hex>``, an env file).
A process takes the first of:

1. ``--signing-key-file FILE`` (a file holding the hex digits);
2. the environment variable ``FLEET_SIGNING_KEY_FILE`` (the same, by path);
3. the environment variable ``FLEET_SIGNING_KEY`` (the hex digits themselves).

With signing on (``--signing``, the default) and none of them set, the process
stops with :class:`SigningConfigError`; ``--no-signing`` needs no key. A key
from a passphrase is SHA-256 of its UTF-8 bytes, the convention of pymavlink's
tools (MAVProxy's ``signing setup``), so the same passphrase gives the same
key there. Error messages name the source and the length, never the key;
:class:`SigningKey` does not show its bytes in ``repr``.

    python -m comms.signing_key keygen FILE              # a fresh random key, file mode 0600
    python -m comms.signing_key keygen FILE --env        # as FLEET_SIGNING_KEY=<hex>, for docker compose's env_file
    python -m comms.signing_key keygen FILE --passphrase # SHA-256 of a passphrase read from the terminal or stdin
"""

from __future__ import annotations

import argparse
import getpass
import hashlib
import os
import secrets
import sys
from collections.abc import Mapping
from pathlib import Path

from comms.network import NetworkConfigError

__all__ = ["ENV_KEY", "ENV_KEY_FILE", "KEY_LEN", "SigningConfigError", "SigningKey", "configured_key",
           "signing_key", "write_key_file"]

KEY_LEN = 32
ENV_KEY_FILE = "FLEET_SIGNING_KEY_FILE"
ENV_KEY = "FLEET_SIGNING_KEY"
_MAX_FILE_BYTES = 4096
_NO_KEY = (f"signing is on and no key is given: use --signing-key-file FILE, {ENV_KEY_FILE} or {ENV_KEY} "
           "(or --no-signing, for a fleet that does not sign)")


class SigningConfigError(NetworkConfigError):
    """No usable signing key; the message is one line and never holds key material."""


class SigningKey:
    """A 32-byte secret and where it came from; ``repr`` shows only a key id."""

    __slots__ = ("_secret", "source")

    def __init__(self, secret: bytes, source: str) -> None:
        if len(secret) != KEY_LEN:
            raise SigningConfigError(f"{source}: a signing key is {KEY_LEN} bytes, not {len(secret)}")
        self._secret = bytes(secret)
        self.source = source

    @classmethod
    def generate(cls) -> SigningKey:
        return cls(secrets.token_bytes(KEY_LEN), "generated")

    @classmethod
    def from_passphrase(cls, passphrase: str) -> SigningKey:
        if not passphrase:
            raise SigningConfigError("empty passphrase")
        return cls(hashlib.sha256(passphrase.encode("utf-8")).digest(), "passphrase")

    @classmethod
    def from_hex(cls, text: str, source: str) -> SigningKey:
        digits = text.strip()
        if len(digits) != 2 * KEY_LEN:
            raise SigningConfigError(f"{source}: expected {2 * KEY_LEN} hex digits (a {KEY_LEN}-byte key), "
                                     f"got {len(digits)} characters")
        try:
            return cls(bytes.fromhex(digits), source)
        except ValueError:
            raise SigningConfigError(f"{source}: expected {2 * KEY_LEN} hex digits, found other characters") from None

    @classmethod
    def from_file(cls, path: str | os.PathLike[str], source: str) -> SigningKey:
        where = f"{source} {str(path)!r}"
        try:
            with open(path, "rb") as f:
                raw = f.read(_MAX_FILE_BYTES + 1)
        except OSError as exc:
            raise SigningConfigError(f"{where}: cannot read it: {exc.strerror or type(exc).__name__}") from None
        if len(raw) > _MAX_FILE_BYTES:
            raise SigningConfigError(f"{where}: longer than {_MAX_FILE_BYTES} bytes, not a key file")
        try:
            text = raw.decode("ascii")
        except UnicodeDecodeError:
            raise SigningConfigError(f"{where}: expected {2 * KEY_LEN} hex digits, found other bytes") from None
        text = text.strip()
        return cls.from_hex(text.removeprefix(f"{ENV_KEY}="), where)

    @property
    def secret(self) -> bytes:
        return self._secret

    @property
    def key_id(self) -> str:
        """8 hex digits that tell keys apart without revealing them (a hash of the key)."""
        return hashlib.sha256(b"uavusv-fleet signing key id\x00" + self._secret).hexdigest()[:8]

    def __repr__(self) -> str:
        return f"SigningKey(id={self.key_id}, source={self.source!r})"


def configured_key(key_file: str | os.PathLike[str] | None,
                   environ: Mapping[str, str] = os.environ) -> SigningKey | None:
    """The key the flag or the environment names (in the order of the module docstring), or None."""
    if key_file is not None:
        return SigningKey.from_file(key_file, "--signing-key-file")
    if environ.get(ENV_KEY_FILE):
        return SigningKey.from_file(environ[ENV_KEY_FILE], ENV_KEY_FILE)
    if environ.get(ENV_KEY):
        return SigningKey.from_hex(environ[ENV_KEY], ENV_KEY)
    return None


def signing_key(args: argparse.Namespace, environ: Mapping[str, str] = os.environ) -> SigningKey | None:
    """The key of a process's parsed flags (``--signing``, ``--signing-key-file``): None with ``--no-signing``.

    A namespace without the flags counts as signing on with no key file given.
    """
    if not getattr(args, "signing", True):
        return None
    key = configured_key(getattr(args, "signing_key_file", None), environ)
    if key is None:
        raise SigningConfigError(_NO_KEY)
    return key


def write_key_file(path: Path, key: SigningKey, *, as_env: bool = False) -> None:
    """Write ``key`` as hex (or ``FLEET_SIGNING_KEY=<hex>``), the file mode 0600 even if it existed."""
    text = f"{ENV_KEY}={key.secret.hex()}\n" if as_env else f"{key.secret.hex()}\n"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, text.encode("ascii"))
    finally:
        os.close(fd)


def _read_passphrase() -> str:
    if sys.stdin.isatty():
        first = getpass.getpass("passphrase: ")
        if getpass.getpass("again: ") != first:
            raise SigningConfigError("the two passphrases differ")
        return first
    return sys.stdin.readline().rstrip("\r\n")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m comms.signing_key",
                                     description="Make the fleet's MAVLink 2 signing key (never printed).")
    sub = parser.add_subparsers(dest="command", required=True)
    keygen = sub.add_parser("keygen", help="write a key file, mode 0600")
    keygen.add_argument("file", type=Path, help="where to write it (kept out of git)")
    keygen.add_argument("--env", action="store_true", help=f"write {ENV_KEY}=<hex>, for docker compose's env_file")
    keygen.add_argument("--passphrase", action="store_true",
                        help="SHA-256 of a passphrase (terminal prompt, or a line on stdin) instead of random bytes")
    args = parser.parse_args(argv)
    try:
        key = SigningKey.from_passphrase(_read_passphrase()) if args.passphrase else SigningKey.generate()
        write_key_file(args.file, key, as_env=args.env)
    except (SigningConfigError, OSError) as exc:
        print(f"signing_key: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote key {key.key_id} to {args.file}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The result store of a sweep: a directory that is a Parquet dataset and loses nothing.

Layout of ``DIR``:

* ``_manifest.json`` — the spec (as data), its digest, the digest of the expanded
  parameter table and the scenario count. It ties the directory to one sweep: opening it
  for another spec is refused. (Names starting with ``_`` or ``.`` are skipped by Parquet
  readers, so ``pandas.read_parquet(DIR)`` sees only the chunks.)
* ``chunk-<first id>-<last id>.parquet`` — one file per finished chunk, written to a hidden
  temporary name and renamed into place, so a file either exists whole or not at all.
* ``_ledger.jsonl`` — one line per stored chunk, appended after its rename: the file name,
  its size, the SHA-256 of its bytes, its row count and id range. Only chunks the ledger
  vouches for count; a reader checks each against its line (size, checksum, then ids:
  within the sweep, unique, disjoint from every other chunk), so a damaged, truncated,
  copied or foreign chunk is never counted, and no row is ever counted twice.
* ``_lock`` — held (``flock``) by the one process writing the store: a second writer is
  refused. The operating system releases it when the writer ends, however it ends.
* ``_rejected/`` — where a writer moves the chunks that failed the check (saying which);
  their scenarios are computed again.

A chunk holds any set of scenario ids; what is done is read back from the verified chunks,
so a resumed run computes exactly the missing scenarios, with any chunk size.

Nothing outside the directory is ever written, moved or read through it: every file of the
store is opened without following a symbolic link (``O_NOFOLLOW``) nor waiting on a FIFO
(``O_NONBLOCK``), a link or special file where a store file belongs is refused in one line
(so is a control file the store writes that has another hard link), and no read goes past
a file's size, a chunk's past the one its ledger line records, the ledger's and manifest's
past what their role can hold.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import stat
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _interrupt
from .._files import TEMPORARY_PREFIX, replaced
from .._values import ValueEquality
from .._version import __version__
from ..errors import InvalidValueError
from .spec import SweepSpec

__all__ = ["ResultStore", "read_results", "stored_count", "StoreWarning", "MANIFEST", "LEDGER"]

MANIFEST = "_manifest.json"
LEDGER = "_ledger.jsonl"
_LOCK = "_lock"
_REJECTED = "_rejected"
_FORMAT = "raclab-sweep/3"
# a store file is opened without following a link, waiting on a FIFO, or passing it on
_OPEN_FLAGS = os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
# the most bytes read of the small files: a ledger line is about 200 bytes, at most one per
# scenario; a manifest holds the spec
_LEDGER_BYTES_PER_SCENARIO = 1024
_MANIFEST_BYTES = 256 * 2 ** 20


class StoreWarning(UserWarning):
    """A stored chunk that is not counted (damaged, unrecorded, or overlapping another)."""


@dataclass(frozen=True, eq=False)
class _Chunk(ValueEquality):
    """A ledger line: a chunk file the store vouches for."""

    file: str
    bytes: int
    sha256: str
    rows: int
    first_id: int
    last_id: int


class ResultStore:
    """A sweep's result directory, opened for writing one spec (created when missing).

    Holds the store's lock until :meth:`close` (or the end of a ``with`` block, or of the
    process). On opening it removes what a killed writer left (temporary files, a torn last
    ledger line) and moves every chunk that fails the check into ``_rejected/``, with one
    :class:`StoreWarning` naming them.

    Parameters
    ----------
    directory : str or path-like
        The result directory.
    spec : SweepSpec
        The sweep it holds; a directory written for another spec is refused.

    Raises
    ------
    InvalidValueError
        A path that is not a directory, a directory with Parquet files and no manifest, a
        manifest of another spec, or a store locked by another writer.
    """

    def __init__(self, directory, spec: SweepSpec):
        self.directory = Path(directory)
        self.spec = spec
        parameters = spec.scenarios()
        table_digest = hashlib.sha256(
            parameters.to_csv(index=False, float_format="%.17g").encode()).hexdigest()
        if str(directory) == "":
            raise InvalidValueError("--out: expected a directory path, received ''")
        if self.directory.exists() and not self.directory.is_dir():
            raise InvalidValueError(f"--out {self.directory}: expected a directory, received a file")
        path = self.directory / MANIFEST
        new = not _existing(path)
        if new:
            if self.directory.exists() and any(self.directory.glob("*.parquet")):
                raise InvalidValueError(f"{self.directory}: holds Parquet files but no "
                                        f"{MANIFEST}; use an empty or new directory")
            self.directory.mkdir(parents=True, exist_ok=True)
        self._lock = _acquire_lock(self.directory)
        try:
            if new:
                manifest = {"format": _FORMAT, "spec_digest": spec.digest,
                            "parameters_digest": table_digest,
                            "scenario_count": len(parameters), "raclab_version": __version__,
                            "spec": spec.to_dict()}
                with replaced(path) as file:
                    file.write(json.dumps(manifest, indent=2, allow_nan=True).encode())
            else:
                _check_manifest(self.directory, spec, table_digest)
            for leftover in self.directory.glob(f"{TEMPORARY_PREFIX}*"):
                leftover.unlink(missing_ok=True)  # a file killed while being written
            self._repair(len(parameters))
        except BaseException:
            self.close()
            raise
        self.parameters = parameters

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Release the lock (idempotent)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def _repair(self, scenario_count: int) -> None:
        ledger = self.directory / LEDGER
        _truncate_torn_line(ledger, _ledger_limit(scenario_count))
        chunks, ids, problems = _verified(self.directory, scenario_count)
        if problems:
            rejected = _rejected_directory(self.directory)
            try:
                for name, _ in problems:
                    # into the directory opened, whatever its path names meanwhile
                    with contextlib.suppress(FileNotFoundError):
                        os.replace(self.directory / name, f"{uuid.uuid4().hex[:8]}-{name}",
                                   dst_dir_fd=rejected)
            finally:
                os.close(rejected)
            with replaced(ledger) as file:
                file.write(b"".join(_line(chunk) for chunk in chunks))
            warnings.warn(StoreWarning(
                f"{self.directory}: recomputing {len(problems)} chunk(s) that failed the check "
                f"(their files kept in {_REJECTED}/): "
                + "; ".join(f"{name} ({why})" for name, why in problems)), stacklevel=3)
        self._done = ids

    def done_ids(self) -> np.ndarray:
        """Scenario ids stored in verified chunks, sorted."""
        return np.sort(self._done)

    def missing(self):
        """The parameter rows not yet stored, in scenario order."""
        return self.parameters[~np.isin(self.parameters["scenario_id"].to_numpy(), self._done)]

    def write(self, frame) -> Path:
        """Store one finished chunk atomically and record it in the ledger; return its path.

        Refuses a chunk whose ids are not missing scenarios of this sweep (a result that
        does not belong here, e.g. from an untrusted worker) before writing anything."""
        if self._lock is None:
            raise InvalidValueError(f"{self.directory}: the store is closed")
        ids = frame["scenario_id"].to_numpy()
        expected = self.parameters["scenario_id"].to_numpy()
        if (ids.size == 0 or np.unique(ids).size != ids.size or not np.isin(ids, expected).all()
                or np.isin(ids, self._done).any()):
            raise InvalidValueError(f"{self.directory}: a chunk whose scenario ids are not "
                                    "distinct missing scenarios of this sweep; nothing written")
        name = f"chunk-{ids.min():09d}-{ids.max():09d}.parquet"
        temporary = self.directory / f"{TEMPORARY_PREFIX}{uuid.uuid4().hex}.parquet"
        try:
            with _interrupt.removed_if_interrupted(temporary):
                frame.to_parquet(temporary, index=False)
                size, digest = _fsync_and_hash(temporary)
            chunk = _Chunk(name, size, digest, int(ids.size), int(ids.min()), int(ids.max()))
            with _interrupt.deferred():  # a Ctrl-C here waits for the ledger line
                os.replace(temporary, self.directory / name)
                with _opened(self.directory / LEDGER, os.O_WRONLY | os.O_APPEND | os.O_CREAT,
                             "ab") as ledger:
                    ledger.write(_line(chunk))
                    ledger.flush()
                    os.fsync(ledger.fileno())
        except OSError as error:  # a full disk, a lost mount: say where, keep what is stored
            temporary.unlink(missing_ok=True)
            reason = error.strerror or str(error).split("Detail: ")[-1]
            raise OSError(error.errno, f"cannot store the chunk {name} ({reason}); the chunks "
                          "stored before it are kept, rerun to resume", str(self.directory)
                          ) from None
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise
        self._done = np.concatenate([self._done, ids.astype(np.int64)])
        return self.directory / name


def read_results(directory):
    """Every verified row of a sweep directory, sorted by ``scenario_id``, and its manifest.

    A chunk that fails its check is left out with one :class:`StoreWarning` naming it (the
    next ``raclab sweep`` into the directory recomputes it)."""
    import pandas

    directory = Path(directory)
    manifest = _read_manifest(directory)
    tables = []
    _, _, problems = _verified(directory, int(manifest["scenario_count"]), tables)
    if problems:
        warnings.warn(StoreWarning(
            f"{directory}: {len(problems)} chunk(s) not counted (rerun the sweep to recompute "
            "them): " + "; ".join(f"{name} ({why})" for name, why in problems)), stacklevel=2)
    if not tables:
        frame = pandas.DataFrame({"scenario_id": np.zeros(0, dtype=np.int64)})
    else:
        frame = pandas.concat([table.to_pandas() for table in tables], ignore_index=True)
        frame = frame.sort_values("scenario_id", kind="stable").reset_index(drop=True)
    return frame, manifest


def stored_count(directory) -> int:
    """How many scenarios the ledger of ``directory`` records (cheap: no chunk is read)."""
    directory = Path(directory)
    if not directory.is_dir() or not _existing(directory / MANIFEST):
        return 0  # a store holds nothing before its manifest is written
    scenario_count = int(_read_manifest(directory)["scenario_count"])
    return sum(chunk.rows for chunk in _ledger(directory, scenario_count).values())


def _verified(directory: Path, scenario_count: int, tables: list | None = None):
    """The ledger's chunks that pass the check, their ids, and (file, reason) for the rest;
    with ``tables``, each passing chunk's whole table is appended to it (read from the bytes
    checked: a file changed since is never read)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    chunks, parts, problems, seen = [], [], [], np.zeros(scenario_count, dtype=bool)
    recorded = _ledger(directory, scenario_count)
    for chunk in recorded.values():
        data = _read(directory / chunk.file, chunk.bytes)
        if data is None:
            problems.append((chunk.file, "missing"))
            continue
        if len(data) != chunk.bytes:
            problems.append((chunk.file, f"size other than the ledger's {chunk.bytes:,} bytes"))
            continue
        if hashlib.sha256(data).hexdigest() != chunk.sha256:
            problems.append((chunk.file, "checksum mismatch"))
            continue
        try:
            table = pq.read_table(pa.BufferReader(data),
                                  columns=None if tables is not None else ["scenario_id"])
            ids = table.column("scenario_id").to_numpy()
        except Exception as error:  # noqa: BLE001 - pyarrow raises several types
            problems.append((chunk.file, f"unreadable: {str(error).splitlines()[0]}"))
            continue
        if (ids.size != chunk.rows or ids.size == 0 or ids.min() != chunk.first_id
                or ids.max() != chunk.last_id or ids.min() < 0 or ids.max() >= scenario_count):
            problems.append((chunk.file, "ids do not match the ledger"))
            continue
        if np.unique(ids).size != ids.size or seen[ids].any():
            problems.append((chunk.file, "scenario ids stored twice"))
            continue
        seen[ids] = True
        chunks.append(chunk)
        parts.append(ids.astype(np.int64))
        if tables is not None:
            tables.append(table)
    for path in sorted(directory.glob("chunk-*.parquet")):
        if path.name not in recorded:
            _existing(path)
            problems.append((path.name, "not in the ledger"))
    ids = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    return chunks, ids, problems


def _ledger_limit(scenario_count: int) -> int:
    return _LEDGER_BYTES_PER_SCENARIO * max(scenario_count, 1)


def _ledger(directory: Path, scenario_count: int) -> dict:
    """File name -> its last whole ledger line (a torn or garbled line is skipped)."""
    data = _small(directory / LEDGER, _ledger_limit(scenario_count))
    if data is None:
        return {}
    recorded = {}
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            item = json.loads(line)
            chunk = _Chunk(str(item["file"]), int(item["bytes"]), str(item["sha256"]),
                           int(item["rows"]), int(item["first_id"]), int(item["last_id"]))
        except (ValueError, KeyError, TypeError):
            continue
        if chunk.bytes < 0 or chunk.rows < 1:  # garbled: a read is bounded by ``bytes``
            continue
        if chunk.file.startswith("chunk-") and "/" not in chunk.file:
            recorded[chunk.file] = chunk
    return recorded


def _line(chunk: _Chunk) -> bytes:
    return (json.dumps(chunk.__dict__, separators=(",", ":")) + "\n").encode()


def _truncate_torn_line(path: Path, limit: int) -> None:
    """Cut a last line a killed writer left unfinished, so the next append starts clean."""
    with _opened(path, os.O_RDWR, "rb+") as file:
        if file is None:
            return
        data = file.read(limit + 1)
        if len(data) > limit:
            raise _too_large(path, limit)
        if data and not data.endswith(b"\n"):
            file.truncate(data.rfind(b"\n") + 1)


def _acquire_lock(directory: Path) -> int:
    descriptor = _descriptor(directory / _LOCK, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as error:
        holder = os.pread(descriptor, 32, 0).decode(errors="replace").strip()
        os.close(descriptor)
        if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise InvalidValueError(
                f"{directory}: another raclab sweep is writing this directory"
                + (f" (pid {holder})" if holder else "")
                + "; wait for it to finish or use another --out") from None
        raise
    os.ftruncate(descriptor, 0)
    os.pwrite(descriptor, str(os.getpid()).encode(), 0)
    return descriptor


def _check_manifest(directory: Path, spec: SweepSpec, table_digest: str) -> None:
    stored = _read_manifest(directory)
    if stored.get("spec_digest") != spec.digest:
        raise InvalidValueError(
            f"{directory}: holds the results of a different sweep spec (digest "
            f"{str(stored.get('spec_digest'))[:12]}, this spec {spec.digest[:12]}); "
            "use another output directory or remove this one")
    if stored.get("parameters_digest") != table_digest:
        raise InvalidValueError(
            f"{directory}: the spec now expands to other parameter values than the stored "
            "rows (a different scipy Latin hypercube?); use another output directory")


def _read_manifest(directory: Path) -> dict:
    path = directory / MANIFEST
    if not directory.is_dir():
        raise InvalidValueError(f"{directory}: no such sweep directory")
    data = _small(path, _MANIFEST_BYTES)
    if data is None:
        raise InvalidValueError(f"{directory}: not a sweep directory (no {MANIFEST})")
    try:
        manifest = json.loads(data.decode("utf-8"))
    except ValueError as error:
        raise InvalidValueError(f"{path}: unreadable manifest ({error})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != _FORMAT:
        received = manifest.get("format") if isinstance(manifest, dict) else manifest
        raise InvalidValueError(f"{path}: expected format {_FORMAT!r}, received {received!r}"
                                + (" (a store of an older raclab, whose ledger records less "
                                   "of each chunk: run the sweep into a new directory)"
                                   if received in ("raclab-sweep/1", "raclab-sweep/2") else ""))
    if not isinstance(manifest.get("scenario_count"), int) or manifest["scenario_count"] < 0:
        raise InvalidValueError(f"{path}: expected a scenario_count >= 0, received "
                                f"{manifest.get('scenario_count')!r}")
    return manifest


def _fsync_and_hash(path: Path):
    """Flush ``path`` to disk; return its size and the SHA-256 of its bytes."""
    with open(path, "rb+") as file:
        os.fsync(file.fileno())
        file.seek(0)
        return os.fstat(file.fileno()).st_size, hashlib.file_digest(file, "sha256").hexdigest()


# -- opening the store's files: never through a link, never waiting on a FIFO ---------------
def _descriptor(path: Path, flags: int) -> int | None:
    """A descriptor of the store's regular file ``path`` (None when it is missing and
    ``flags`` do not create it); anything else there is refused."""
    try:
        descriptor = os.open(path, flags | _OPEN_FLAGS, 0o644)
    except FileNotFoundError:
        if flags & os.O_CREAT:
            raise
        return None
    except OSError as error:
        # ELOOP: a link (O_NOFOLLOW); EISDIR: a directory opened to write; ENXIO: a FIFO
        # opened to write that no one reads
        if error.errno in (errno.ELOOP, errno.EISDIR, errno.ENXIO):
            _existing(path)
        raise
    status = os.fstat(descriptor)
    if not stat.S_ISREG(status.st_mode):
        os.close(descriptor)
        raise _not_regular(path, status.st_mode)
    if flags & (os.O_WRONLY | os.O_RDWR) and status.st_nlink > 1:
        # a hard link: writing it would change the same file under another name
        os.close(descriptor)
        raise InvalidValueError(f"{path}: expected a file of the store alone, received one "
                                f"with {status.st_nlink - 1} other hard link(s) (a sweep store "
                                "never writes a file it shares; remove it)")
    return descriptor


@contextlib.contextmanager
def _opened(path: Path, flags: int, mode: str):
    """:func:`_descriptor` as a file object of ``mode`` (None when missing)."""
    descriptor = _descriptor(path, flags)
    if descriptor is None:
        yield None
        return
    with os.fdopen(descriptor, mode) as file:
        yield file


def _read(path: Path, limit: int) -> bytes | None:
    """The bytes of the store's regular file ``path``, None when missing: at most its size
    when opened, and at most ``limit`` + 1 (so that a longer file shows as one)."""
    with _opened(path, os.O_RDONLY, "rb") as file:
        if file is None:
            return None
        return file.read(min(os.fstat(file.fileno()).st_size, limit + 1))


def _small(path: Path, limit: int) -> bytes | None:
    """:func:`_read` of a control file, refused when larger than ``limit`` (what its role
    can hold): it is never read past that."""
    data = _read(path, limit)
    if data is not None and len(data) > limit:
        raise _too_large(path, limit)
    return data


def _too_large(path: Path, limit: int) -> InvalidValueError:
    return InvalidValueError(f"{path}: expected at most {limit:,} bytes, received more (not "
                             "a file a sweep wrote; remove it)")


def _existing(path: Path) -> bool:
    """Whether the store's regular file ``path`` exists; anything else there (a link
    included, not followed) is refused."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(mode):
        raise _not_regular(path, mode)
    return True


def _rejected_directory(directory: Path) -> int:
    """A descriptor of ``_rejected/`` (made when missing), refused if it is not a directory."""
    path = directory / _REJECTED
    with contextlib.suppress(FileExistsError):
        os.mkdir(path)
    try:
        return os.open(path, os.O_RDONLY | os.O_DIRECTORY | _OPEN_FLAGS)
    except OSError as error:
        if error.errno in (errno.ELOOP, errno.ENOTDIR):
            raise _not_regular(path, os.lstat(path).st_mode, "a directory") from None
        raise


_KINDS = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a directory"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
          (stat.S_ISCHR, "a device"), (stat.S_ISBLK, "a device"))


def _not_regular(path: Path, mode: int, expected: str = "a regular file") -> InvalidValueError:
    received = next((kind for test, kind in _KINDS if test(mode)), "a special file")
    return InvalidValueError(f"{path}: expected {expected}, received {received} (a sweep "
                             "store never follows a link nor reads a special file; remove it)")

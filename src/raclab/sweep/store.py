"""The result store of a sweep: a directory that is a Parquet dataset and loses nothing.

Layout of ``DIR``:

* ``_manifest.json`` — the spec (as data), its digest, the digest of the expanded
  parameter table and the scenario count. It ties the directory to one sweep: opening it
  for another spec is refused. (Names starting with ``_`` or ``.`` are skipped by Parquet
  readers, so ``pandas.read_parquet(DIR)`` sees only the chunks.)
* ``chunk-<first id>-<last id>.parquet`` — one file per finished chunk, written to a hidden
  temporary name and renamed into place, so a file either exists whole or not at all.

A chunk holds any set of scenario ids; what is done is read back from the files, so a
resumed run computes exactly the missing scenarios, with any chunk size, and never
duplicates or changes a row.
"""

from __future__ import annotations

import hashlib
import json
import os
import uuid
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InvalidValueError
from .spec import SweepSpec

__all__ = ["ResultStore", "read_results", "MANIFEST"]

MANIFEST = "_manifest.json"
_FORMAT = "raclab-sweep/1"


class ResultStore:
    """A sweep's result directory, opened for one spec (created when missing)."""

    def __init__(self, directory, spec: SweepSpec):
        self.directory = Path(directory)
        self.spec = spec
        parameters = spec.scenarios()
        table_digest = hashlib.sha256(
            parameters.to_csv(index=False, float_format="%.17g").encode()).hexdigest()
        manifest = {"format": _FORMAT, "spec_digest": spec.digest,
                    "parameters_digest": table_digest, "scenario_count": len(parameters),
                    "raclab_version": __version__, "spec": spec.to_dict()}
        path = self.directory / MANIFEST
        if self.directory.exists() and not self.directory.is_dir():
            raise InvalidValueError(f"--out {self.directory}: expected a directory, received a file")
        if path.exists():
            stored = _read_manifest(self.directory)
            if stored.get("spec_digest") != spec.digest:
                raise InvalidValueError(
                    f"{self.directory}: holds the results of a different sweep spec (digest "
                    f"{str(stored.get('spec_digest'))[:12]}, this spec {spec.digest[:12]}); "
                    "use another output directory or remove this one")
            if stored.get("parameters_digest") != table_digest:
                raise InvalidValueError(
                    f"{self.directory}: the spec now expands to other parameter values than "
                    "the stored rows (a different scipy Latin hypercube?); use another "
                    "output directory")
        else:
            if self.directory.exists() and any(self.directory.glob("*.parquet")):
                raise InvalidValueError(f"{self.directory}: holds Parquet files but no "
                                        f"{MANIFEST}; use an empty or new directory")
            self.directory.mkdir(parents=True, exist_ok=True)
            _write_atomic(path, json.dumps(manifest, indent=2, allow_nan=True).encode())
        for leftover in self.directory.glob(".tmp-*"):
            leftover.unlink(missing_ok=True)  # a chunk killed while being written
        self.parameters = parameters

    def done_ids(self) -> np.ndarray:
        """Scenario ids already stored, sorted."""
        import pyarrow.parquet as pq

        parts = [pq.read_table(file, columns=["scenario_id"]).column(0).to_numpy()
                 for file in sorted(self.directory.glob("chunk-*.parquet"))]
        return np.sort(np.concatenate(parts)) if parts else np.zeros(0, dtype=np.int64)

    def missing(self):
        """The parameter rows not yet stored, in scenario order."""
        done = self.done_ids()
        return self.parameters[~np.isin(self.parameters["scenario_id"].to_numpy(), done)]

    def write(self, frame) -> Path:
        """Store one finished chunk atomically; return its path."""
        ids = frame["scenario_id"].to_numpy()
        path = self.directory / f"chunk-{ids.min():09d}-{ids.max():09d}.parquet"
        temporary = self.directory / f".tmp-{uuid.uuid4().hex}.parquet"
        frame.to_parquet(temporary, index=False)
        _fsync(temporary)
        os.replace(temporary, path)
        return path


def read_results(directory):
    """Every stored row of a sweep directory, sorted by ``scenario_id``, and its manifest."""
    import pandas

    directory = Path(directory)
    manifest = _read_manifest(directory)
    files = sorted(directory.glob("chunk-*.parquet"))
    if not files:
        frame = pandas.DataFrame({"scenario_id": np.zeros(0, dtype=np.int64)})
    else:
        frame = pandas.concat([pandas.read_parquet(file) for file in files], ignore_index=True)
        frame = frame.sort_values("scenario_id", kind="stable").reset_index(drop=True)
    return frame, manifest


def _read_manifest(directory: Path) -> dict:
    path = directory / MANIFEST
    if not directory.is_dir():
        raise InvalidValueError(f"{directory}: no such sweep directory")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidValueError(f"{directory}: not a sweep directory (no {MANIFEST})") from None
    except (OSError, ValueError) as error:
        raise InvalidValueError(f"{path}: unreadable manifest ({error})") from None
    if manifest.get("format") != _FORMAT:
        raise InvalidValueError(f"{path}: expected format {_FORMAT!r}, received "
                                f"{manifest.get('format')!r}")
    return manifest


def _write_atomic(path: Path, data: bytes) -> None:
    temporary = path.parent / f".tmp-{uuid.uuid4().hex}"
    temporary.write_bytes(data)
    _fsync(temporary)
    os.replace(temporary, path)


def _fsync(path: Path) -> None:
    with open(path, "rb+") as file:
        os.fsync(file.fileno())

"""``.npy`` and ``.npz`` files holding pickled dicts (DexGraspNet, UniDexGrasp, BODex), read without running code.

numpy's own loader, asked to unpickle, runs whatever the file's pickle says, which can be any code. The
grasp datasets' files hold only dicts, lists, strings, numbers and numeric arrays, so they are read
by the standard library's :class:`pickle.Unpickler` with ``find_class`` restricted to numpy's own
array, dtype and scalar reconstruction: dicts, lists, tuples, strings and numbers are pickle
opcodes, not globals, so nothing else is needed, and any other global (``os.system``, a class of
the writer's code) is refused with the file and the name. Files without object arrays are read as the
plain arrays they are, no pickle involved.
"""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from ..errors import GripperError

ALLOWED_GLOBALS = frozenset({
    ("numpy", "ndarray"), ("numpy", "dtype"),
    ("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray", "_reconstruct"),
    ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
})
"""The only globals a grasp file's pickle may name: numpy's array, dtype and scalar reconstruction
(both module paths: numpy 2 writes ``numpy._core``, numpy 1 ``numpy.core``)."""


class _Restricted(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED_GLOBALS:
            raise pickle.UnpicklingError(f"names {module}.{name}, which a grasp file never needs")
        return super().find_class(module, name)


def read_numpy(path: str | Path) -> Any:
    """The content of a ``.npy`` (an array, or for an object array of one element its element: the
    dict DexGraspNet's ``np.save(path, dict)`` wrote) or a ``.npz`` (a dict of its arrays, each read
    the same way); pickled content through the restricted unpickler (module docstring)."""
    path = Path(path)
    try:
        if zipfile.is_zipfile(path):
            with zipfile.ZipFile(path) as archive:
                return {Path(name).stem: _unwrap(_read_npy(archive.open(name), path, name))
                        for name in archive.namelist() if name.endswith(".npy")}
        with path.open("rb") as f:
            return _unwrap(_read_npy(f, path))
    except OSError as exc:
        raise GripperError(f"cannot be read ({exc.strerror or exc})", file=path) from None
    except zipfile.BadZipFile as exc:
        raise GripperError(f"is not a readable .npz archive ({exc})", file=path) from None


def _read_npy(f: BinaryIO, path: Path, member: str | None = None) -> np.ndarray:
    where = f"{path}{'' if member is None else f' (member {member})'}"
    try:
        version = np.lib.format.read_magic(f)
        header = {(1, 0): np.lib.format.read_array_header_1_0,
                  (2, 0): np.lib.format.read_array_header_2_0}.get(version)
        if header is None:
            raise ValueError(f"format version {version[0]}.{version[1]}, where 1.0 or 2.0 were expected")
        shape, fortran, dtype = header(f)
        if not dtype.hasobject:
            count = int(np.prod(shape, dtype=np.int64))
            array = np.frombuffer(f.read(count * dtype.itemsize), dtype=dtype, count=count)
            return array.reshape(shape, order="F" if fortran else "C").copy()
        return _Restricted(f, encoding="ASCII").load()  # numpy writes the whole object array as one pickle
    except pickle.UnpicklingError as exc:
        raise GripperError(f"holds a pickle that {exc}: refused, nothing in it was run (grasp files hold only "
                           f"dicts, lists, strings, numbers and arrays)", file=where) from None
    except (ValueError, EOFError, TypeError, AttributeError, IndexError, KeyError) as exc:
        raise GripperError(f"is not a readable .npy array ({exc})", file=where) from None


def _unwrap(value: Any) -> Any:
    """``np.save(path, {...})`` stores the dict as a 0-d object array: its element, as ``.item()`` gives."""
    if isinstance(value, np.ndarray) and value.dtype.hasobject and value.shape == ():
        return value.item()
    return value


def save_numpy(path: str | Path, records: list) -> None:
    """Write ``records`` (plain dicts of strings and numbers: answers this project made) as the object array
    DexGraspNet's layout is, read back by :func:`read_numpy`. The one place this package writes a pickle,
    and only of plain data: a record holding any other object is refused before anything is written, so
    a file written here names no global at all; nothing here loads a pickle."""
    other = [i for i, record in enumerate(records) if not _plain(record)]
    if other:
        raise TypeError(f"save_numpy writes dicts, lists, strings and numbers only; records {other[:5]} hold other objects")
    array = np.empty(len(records), dtype=object)
    array[:] = records
    np.save(path, array, allow_pickle=True)  # a write of plain data (checked above): numpy needs the flag to pickle it


def _plain(value: Any) -> bool:
    """Whether ``value`` is dicts (string keys), lists, tuples, strings, numbers and None all the way down."""
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, (str, int, float))

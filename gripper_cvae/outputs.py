"""Writing outputs safely: never over an input, each file whole or not at all, a replacement said.

Every file the framework writes for a user (predictions, exports, recordings, tables,
figures, starter manifests, inference checkpoints) goes through :func:`staged`:

* an output that is one of the command's inputs (the same file, by path or by
  ``os.path.samefile``: symlinks and hard links included) is refused before anything runs,
  and so is an output path that is an existing folder;
* each file is written to a temporary file beside it and renamed into place
  (``os.replace``, atomic on one file system) only when the whole command succeeded, so a
  failed or killed command leaves what was there before;
* an existing file that is replaced is named in one line.

Hand-written on ``tempfile`` and ``os.replace`` rather than a library: the one that did this
(``atomicwrites``) was archived by its author, and the standard library's two calls are the
whole mechanism.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from .errors import GripperError


def check_outputs(outputs: Iterable[str | Path], inputs: Iterable[str | Path | None] = ()) -> None:
    """Raise :class:`GripperError` for an output that is an input or an existing folder."""
    inputs = [Path(i) for i in inputs if i is not None]
    for output in map(Path, outputs):
        if output.is_dir():
            raise GripperError("is a folder; expected the path of a file to write", file=output)
        for given in inputs:
            same = output.resolve() == given.resolve() or (
                output.exists() and given.exists() and os.path.samefile(output, given))
            if same:
                raise GripperError(f"is one of this command's inputs ({given}); an output never replaces an input: "
                                   f"choose another output path", file=output)


def output_folder(folder: str | Path, inputs: Iterable[str | Path | None] = ()) -> Path:
    """``folder`` as a folder to write into: refused when it is an existing file or one of the inputs."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise GripperError("is a file; expected a folder to write into (it is created if missing)", file=folder)
    for given in (Path(i) for i in inputs if i is not None):
        if given.exists() and folder.exists() and os.path.samefile(folder, given):
            raise GripperError(f"is one of this command's inputs ({given}); choose another output folder", file=folder)
    return folder


@contextmanager
def staged(outputs: Sequence[str | Path], inputs: Iterable[str | Path | None] = (), log=print) -> Iterator[list[Path]]:
    """Temporary paths for ``outputs``, renamed onto them together when the block succeeds.

    >>> import tempfile; folder = Path(tempfile.mkdtemp())
    >>> with staged([folder / "a.txt"], log=lambda *_: None) as (tmp,):
    ...     _ = tmp.write_text("new")
    >>> (folder / "a.txt").read_text()
    'new'
    >>> with staged([folder / "a.txt"], log=lambda *_: None) as (tmp,):
    ...     _ = tmp.write_text("half")
    ...     raise RuntimeError("failed midway")
    Traceback (most recent call last):
    ...
    RuntimeError: failed midway
    >>> (folder / "a.txt").read_text(), sorted(p.name for p in folder.iterdir())  # as before, no temporary left
    ('new', ['a.txt'])

    Each temporary keeps its output's suffix (``.a.npy.partial-XXXX.npy``), so writers that
    choose a format by suffix (``np.save``, ONNX, Rerun) write the right one.
    """
    outputs = [Path(p) for p in outputs]
    check_outputs(outputs, inputs)
    temps: list[Path] = []
    try:
        for output in outputs:
            output.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(dir=output.parent, prefix=f".{output.name}.partial-", suffix=output.suffix)
            os.close(fd)
            temps.append(Path(name))
        yield temps
        replaced = [p for p in outputs if p.exists()]
        mode = 0o666 & ~_umask()  # what open() would have given the file; mkstemp makes it 0600
        for temp, output in zip(temps, outputs):
            os.chmod(temp, mode)
            os.replace(temp, output)
        if replaced:
            log(f"gripper-cvae: replaced {', '.join(map(str, replaced))} (written before)")
    finally:
        for temp in temps:
            temp.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask

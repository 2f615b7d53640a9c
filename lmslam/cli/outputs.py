"""argparse types of the files and folders a command writes: checked when the command line is read, so a
path that cannot be written stops the command before its episodes run, not after (with one usage line)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

#: What ``--plot`` can write (matplotlib's Agg and vector backends).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".eps", ".jpg", ".jpeg")
#: How a figure option's help names them (the file's suffix picks the format).
FIGURE_KINDS = "/".join(s.removeprefix(".").upper() for s in FIGURE_SUFFIXES)


def _writable_place(path: Path, folder: bool) -> Path:
    """``path`` if it can be created or replaced; ArgumentTypeError saying why not."""
    if path.exists() and path.is_dir() != folder:
        kind = "a folder" if path.is_dir() else "a file"
        raise argparse.ArgumentTypeError(f"{path} is {kind}")
    parent = path if folder and path.exists() else path.parent
    while not parent.exists():  # the folders to be made: the nearest one that exists must take them
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write in {parent}")
    return path


def output_file(text: str) -> Path:
    """A file to (over)write; its missing folders are made when it is written. Not ``-``: a file of that
    name is rarely what was meant (only ``json_file`` takes it, for stdout)."""
    if text == "-":
        raise argparse.ArgumentTypeError("'-' (stdout) is not taken here: name a file")
    return _writable_place(Path(text), folder=False)


def json_file(text: str) -> str:
    """``output_file`` or ``-`` for stdout."""
    return text if text == "-" else str(output_file(text))


def figure_file(text: str) -> str:
    """``output_file`` with a suffix matplotlib can write."""
    path = output_file(text)
    if path.suffix.lower() not in FIGURE_SUFFIXES:
        raise argparse.ArgumentTypeError(f"{path}: a figure is one of {', '.join(FIGURE_SUFFIXES)}")
    return str(path)


def output_folder(text: str) -> Path:
    """A folder to write into (made if missing)."""
    return _writable_place(Path(text), folder=True)

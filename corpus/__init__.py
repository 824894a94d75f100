"""The saved counterexamples (model_check, fuzz and twins schedules), installed as the package `counterexample_corpus`."""

from importlib.resources import files
from pathlib import Path


def root() -> Path:
    """The corpus folder as installed (editable or not), found through the import system, not the working directory."""
    location = files(__name__)
    if not isinstance(location, Path):  # a zipped install: replays read schedules by path
        raise RuntimeError(f"the corpus {location} is not a folder on disk")
    return location

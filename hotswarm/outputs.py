"""Where commands write by default (under hotswarm-out/), names that tell runs apart, and no overwriting without --force."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from .exits import UsageError

OUTPUT_ROOT = Path("hotswarm-out")


def add_force_argument(parser: argparse.ArgumentParser, published: bool = False) -> None:
    """--force; `published`: the command saves through `publish` (keeps both) rather than refusing up front."""
    text = ("overwrite an existing counterexample file that differs (default: keep it, save the new one as NAME-2.json)"
            if published else "overwrite an existing output (default: refuse, exit 2, before running)")
    parser.add_argument("--force", action="store_true", help=text)


def refuse_to_overwrite(path: Path, force: bool, flag: str = "--out") -> Path:
    """`path`, unless it exists and --force was not given: then a UsageError before any work is done."""
    if path.exists() and not force:
        raise UsageError(f"{path} already exists: pass --force to overwrite it, or choose another {flag}")
    return path


def publish(saved: Path, target: Path, force: bool) -> tuple[Path, str]:
    """Move a freshly written file to `target`. An existing `target` with the same bytes (the same
    seeded run again) is simply replaced; a different one is kept unless --force, and the new file
    goes to the first free `NAME-2.json`, `NAME-3.json`, ... Returns the path and a note for the user."""
    note = ""
    if target.is_dir():
        raise UsageError(f"{target} is a directory: give --out a file name")
    if target.exists() and not force and target.read_bytes() != saved.read_bytes():
        free = next(candidate for index in range(2, 10_000)
                    if not (candidate := target.with_name(f"{target.stem}-{index}{target.suffix}")).exists())
        note = f" ({target.name} already holds a different counterexample; pass --force to overwrite it)"
        target = free
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(saved), str(target))
    return target, note


def varied(args: argparse.Namespace, defaults: dict[str, object], labels: dict[str, str]) -> list[str]:
    """Name parts for the flags in `labels` (dest -> short label) whose values differ from `defaults`,
    e.g. ['n7', 'grid40x40']: with the fixed parts, a default output name that tells runs apart."""
    parts = []
    for dest, label in labels.items():
        value = getattr(args, dest, None)
        if value is None or value is False or value == defaults.get(dest):
            continue
        if value is True:
            parts.append(label)
            continue
        if isinstance(value, (list, tuple)):
            value = ".".join(map(str, value))
        text = str(value).replace("/", "_").replace(":", "_").replace(",", ".").replace(" ", "")
        parts.append(f"{label}{text}")
    return parts


def add_corpus_arguments(parser: argparse.ArgumentParser, kind: str) -> None:
    """--out DIR (default hotswarm-out/KIND) or --save-to-corpus (the repository's corpus/KIND, which
    the tests and the audit replay: it changes only when asked)."""
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--out", default=None, metavar="DIR",
                       help=f"where a counterexample is saved (default {OUTPUT_ROOT / kind})")
    where.add_argument("--save-to-corpus", action="store_true",
                       help=f"save the counterexample into the installed corpus (corpus/{kind}/ of the repository), "
                            "which the tests and `hotswarm audit` replay")


def output_folder(args: argparse.Namespace, kind: str) -> Path:
    """The folder --out or --save-to-corpus chose for a counterexample of `kind` (fuzz, twins)."""
    if args.save_to_corpus:
        import counterexample_corpus

        return counterexample_corpus.root() / kind
    return Path(args.out) if args.out else OUTPUT_ROOT / kind

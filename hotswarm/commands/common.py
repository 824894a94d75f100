"""Argument helpers shared by subcommands: configuration, integers and executors from flags, errors as UsageError."""

from __future__ import annotations

import argparse
import contextlib

from hotstuff_spec import Config, ConfigError
from hotstuff_spec.memo import MEMOISED
from infrastructure.errors import InputError
from infrastructure.executors import executor_from_args
from infrastructure.json_files import write_json as write_json_file

from ..exits import UsageError


def add_config_arguments(parser: argparse.ArgumentParser, n: int = 4, f: int | None = None) -> None:
    parser.add_argument("--n", type=int, default=n, help=f"number of replicas (default {n})")
    parser.add_argument("--f", type=int, default=f, help="Byzantine replicas tolerated (default (n-1)//3)")


def config_from(args: argparse.Namespace, **extra) -> Config:
    f = (args.n - 1) // 3 if args.f is None else args.f
    try:
        return Config(n=args.n, f=f, validation=MEMOISED, **extra)  # the CLI's runs opt into the validation memos
    except ConfigError as error:
        raise UsageError(str(error)) from None


def positive(name: str, value: int) -> int:
    if value < 1:
        raise UsageError(f"{name} must be at least 1, got {value}")
    return value


def integers(text: str, separator: str, complaint: str, count: int | None = None) -> tuple[int, ...]:
    """`text` split at `separator` into integers (exactly `count` of them when given); UsageError
    with `complaint` otherwise."""
    parts = text.split(separator)
    if count is not None and len(parts) != count:
        raise UsageError(complaint)
    try:
        return tuple(int(part) for part in parts)
    except ValueError:  # int() of a flag's text: nothing else runs here
        raise UsageError(complaint) from None


@contextlib.contextmanager
def input_errors_as_usage():
    """Inside: the library's typed input errors (`InputError`: a bad scenario, schedule, executor
    request, ...) are reported as bad usage, exit 2. Any other exception is a bug and stays one."""
    try:
        yield
    except UsageError:
        raise
    except InputError as error:
        raise UsageError(str(error)) from None


def executor_of(args: argparse.Namespace):
    """The executor --jobs / --dask ask for (a context manager); a bad request is a UsageError."""
    with input_errors_as_usage():
        return executor_from_args(args)


def write_json(path: str, document: object) -> None:
    """Write a command's JSON report (whole or not at all); an unwritable path is bad input."""
    write_json_file(path, document, "JSON report", UsageError, indent=2, default=str)

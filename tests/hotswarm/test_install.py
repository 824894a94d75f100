"""A non-editable install ships the corpus: `hotswarm audit` run outside the repository runs the editable install's checks."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import counterexample_corpus

from model_check.audit import CORPUS_DIRECTORIES

REPOSITORY = Path(__file__).resolve().parents[2]
SETUPTOOLS = tomllib.loads((REPOSITORY / "pyproject.toml").read_text())["tool"]["setuptools"]
NOT_SHIPPED = {"tests", "benchmarks", "examples", "build", "dist"}  # folders of the repository that are not packages


def _folder(package: str) -> Path:
    top, _, rest = package.partition(".")
    return Path(SETUPTOOLS.get("package-dir", {}).get(top, top), *rest.split(".") if rest else ())


def _audit(command: list[str], folder: Path) -> dict:
    """Run `command audit --profile quick` with `folder` as working directory; its JSON report, once it has exited 0."""
    folder.mkdir()
    environment = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    run = subprocess.run([*command, "audit", "--profile", "quick", "--quiet", "--json", "audit.json", "--out", "audit-out"],
                         cwd=folder, env=environment, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return json.loads((folder / "audit.json").read_text())


def test_every_package_folder_is_listed_for_setuptools():
    """pyproject lists its packages (the corpus is renamed, which a package search cannot do): none may be missed."""
    folders = {
        path.parent.relative_to(REPOSITORY)
        for top in REPOSITORY.iterdir() if top.is_dir() and not top.name.startswith(".") and top.name not in NOT_SHIPPED
        for path in top.rglob("__init__.py")
    }
    assert folders == {_folder(package) for package in SETUPTOOLS["packages"]}


def test_the_editable_install_finds_the_corpus_in_the_repository():
    assert counterexample_corpus.root() == REPOSITORY / "corpus"


def test_a_wheel_install_runs_the_same_audit_as_the_editable_install_from_another_folder(tmp_path):
    # Build from a copy: an in-tree build would leave build/ and egg-info behind.
    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPOSITORY / name, source)
    for top in {_folder(package).parts[0] for package in SETUPTOOLS["packages"]}:
        shutil.copytree(REPOSITORY / top, source / top, ignore=shutil.ignore_patterns("__pycache__"))
    pip = [sys.executable, "-m", "pip", "--quiet", "--disable-pip-version-check"]
    subprocess.run([*pip, "wheel", "--no-deps", "--wheel-dir", str(tmp_path / "dist"), str(source)], check=True, timeout=600)
    [wheel] = (tmp_path / "dist").glob("hotswarm-*.whl")

    # A fresh venv with the wheel alone; the dependencies come from this interpreter's site-packages, whose
    # .pth files (the editable install's finder) a path line in a .pth does not run.
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)], check=True, timeout=600)
    installed_site = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                                         check=True, capture_output=True, text=True).stdout.strip())
    (installed_site / "dependencies.pth").write_text(sysconfig.get_path("purelib") + "\n")
    where = subprocess.run([python, "-c", "import counterexample_corpus, model_check; print(counterexample_corpus.root()); print(model_check.__file__)"],
                           cwd=tmp_path, check=True, capture_output=True, text=True).stdout.split()
    assert all(Path(path).is_relative_to(installed_site) for path in where), where

    installed = _audit([str(venv / "bin" / "hotswarm")], tmp_path / "installed-run")
    # The console script of the environment running the tests: the editable install, run outside the repository.
    editable = _audit([str(Path(sysconfig.get_path("scripts")) / "hotswarm")], tmp_path / "editable-run")
    assert installed["passed"] and editable["passed"]
    assert [c["key"] for c in installed["checks"]] == [c["key"] for c in editable["checks"]]
    replays = [c for c in installed["checks"] if c["group"] == "corpus"]
    assert len(replays) == sum(len(list((REPOSITORY / "corpus" / folder).glob("*.json"))) for folder in CORPUS_DIRECTORIES)

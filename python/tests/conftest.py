"""Shared fixtures: the repository, the command-line binary, and a recording made by it."""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def repo() -> pathlib.Path:
    return REPO


@pytest.fixture(scope="session")
def cli() -> str:
    """The neolung binary: $NEOLUNG_CLI, else the repository's release build."""
    path = os.environ.get("NEOLUNG_CLI") or str(REPO / "target" / "release" / "neolung")
    if not os.path.exists(path):
        pytest.skip(f"no neolung binary at {path} (build it with `cargo build --release` or set NEOLUNG_CLI)")
    return path


def run_json(cli: str, *args: str) -> object:
    out = subprocess.run([cli, *args, "--json"], check=True, capture_output=True, text=True, cwd=REPO)
    return json.loads(out.stdout)


@pytest.fixture(scope="session")
def recording(cli, tmp_path_factory) -> pathlib.Path:
    """A high-none recording made by the command line (nominal values, 2 % noise, seed 7)."""
    path = tmp_path_factory.mktemp("rec") / "high-none.csv"
    subprocess.run([cli, "simulate", "--scenario", "high-none", "--recording", str(path),
                    "--noise", "0.02", "--seed", "7"], check=True, capture_output=True, cwd=REPO)
    return path

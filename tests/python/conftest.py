"""Shared fixtures: the aptk executable (for equality with the CLI) and small datasets it makes."""
import os
import subprocess

import pytest

APTK = os.environ.get("APTK", "aptk")


def run(*args):
    """Runs the aptk CLI; returns its stdout (raises on a non-zero exit)."""
    return subprocess.run([APTK, *map(str, args)], check=True, capture_output=True, text=True).stdout


@pytest.fixture(scope="session")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("data")
    run("dataset", "svbrdf", "--width", 16, "--height", 12, "--lights", 10, "--views", 2, "--noise", 0, "-q",
        "-o", d / "svbrdf.h5")
    run("dataset", "scene", "--projector", "16x16", "--camera", "16x16", "-q", "-o", d / "scene.h5")
    run("dataset", "scene", "--colour", "--projector", "16x16", "--camera", "16x16", "-q", "-o", d / "scene-rgb.h5")
    run("dataset", "sphere", "--size", 24, "-q", "-o", d / "sphere.h5")
    return d

"""
What PyPI gets: a long description that renders there (every link absolute), and an sdist and a wheel that ship
the package and its data but none of the committed benchmark results.
"""

from __future__ import annotations

import configparser
import re
import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?[^)]*\)|(?:src|href)\s*=\s*[\"']([^\"']+)[\"']")


def metadata() -> configparser.SectionProxy:
    config = configparser.ConfigParser()
    config.read(ROOT / "setup.cfg", encoding="utf-8")
    return config["metadata"]


def long_description() -> str:
    source = metadata()["long_description"]
    assert source.startswith("file: "), source
    return (ROOT / source.removeprefix("file: ").strip()).read_text(encoding="utf-8")


def test_long_description_links_are_absolute():
    """PyPI shows the long description away from the repository: a relative link or image would break there."""
    text = long_description()
    links = [a or b for a, b in LINK.findall(text)]
    assert links, "the long description links to the paper at least"
    relative = [link for link in links if not re.match(r"https?://", link)]
    assert not relative, f"relative links in the long description: {relative}"
    assert "arXiv:1506.02438" in text and "shared/" not in text


def test_long_description_renders():
    """readme_renderer (what ``twine check`` and PyPI use) renders it as the declared content type."""
    import readme_renderer.markdown

    assert metadata()["long_description_content_type"] == "text/markdown"
    html = readme_renderer.markdown.render(long_description())
    assert html is not None and "<h1" in html and "https://arxiv.org/abs/1506.02438" in html


def build(out: Path) -> tuple[Path, Path]:
    """``python -m build``: the sdist, then the wheel built from that sdist (so the sdist must be complete)."""
    command = [sys.executable, "-m", "build", "--outdir", str(out), str(ROOT)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    (sdist,) = out.glob("*.tar.gz")
    (wheel,) = out.glob("*.whl")
    return sdist, wheel


@pytest.mark.slow
def test_sdist_and_wheel(tmp_path):
    """Both ship the package data and no benchmark results; ``twine check --strict`` passes on both."""
    sdist, wheel = build(tmp_path)
    with tarfile.open(sdist) as archive:
        in_sdist = [name.split("/", 1)[1] for name in archive.getnames() if "/" in name]
    with zipfile.ZipFile(wheel) as archive:
        in_wheel = archive.namelist()
    for names in (in_sdist, in_wheel):
        assert not [name for name in names if name.startswith("benchmarks/") or "/results/" in name]
    for data in ("gae_envs/assets/gae_humanoid.xml", "gae_envs/assets/gae_tars.xml", "sb3_gae/zoo_hyperparams/gae_trpo.yml"):
        assert data in in_wheel, data
    assert "envs/assets/gae_humanoid.xml" in in_sdist and "sb3_gae/py.typed" in in_sdist
    result = subprocess.run(
        [sys.executable, "-m", "twine", "check", "--strict", str(sdist), str(wheel)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.count("PASSED") == 2, result.stdout

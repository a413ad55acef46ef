"""The docs site builds with warnings as errors, its home page is the README and its API pages come from the
docstrings (issue 26)."""

import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_mkdocs_builds_strict_with_the_readme_and_the_api(tmp_path):
    pytest.importorskip("mkdocstrings", reason="the docs builder is in the `test` and `docs` extras")
    assert "strict: true" in (ROOT / "mkdocs.yml").read_text()
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "WARNING" not in r.stderr, r.stderr[-3000:]
    home = (site / "index.html").read_text()
    assert "What do you want to do?" in home and 'href="guide/my-vehicle/"' in home     # README links, rewritten
    api = (site / "api" / "index.html").read_text()
    assert "Run the Monte Carlo study through the generated batch function" in api        # run_montecarlo's docstring
    assert "A reference from segments written as in a reference file" in api             # Reference.from_segments
    assert (site / "file-formats" / "index.html").read_text().count("<table>") >= 15

"""MkDocs hook: the site's home page is the README, its links rewritten from the repository root to docs/."""

import pathlib
import re

from mkdocs.structure.files import File

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: The API pages' source folder (mkdocs.yml: paths): it holds `auvdepth`, a link to the repository root, since
#: the package is the root itself (setuptools package-dir), whose own name is the checkout's.
API_SOURCE = ROOT / "build" / "api-src"


def home_page_text() -> str:
    """README.md with ``](docs/X)`` links as ``](X)`` (the site's root is docs/)."""
    return re.sub(r"\]\(docs/", "](", README.read_text())


def on_files(files, config):
    """Add ``index.md`` (the README) to the site's files."""
    files.append(File.generated(config, "index.md", content=home_page_text()))
    return files


#: What the installed package holds (pyproject's package-dir): the API pages read only these.
PACKAGE_PARTS = ("__init__.py", "__main__.py", "errors.py", "files.py", "lazy.py", "model", "control", "codegen", "scripts")


def link_package_source() -> None:
    """Make ``build/api-src/auvdepth`` a folder of links to the package's parts, for mkdocstrings (griffe)."""
    package = API_SOURCE / "auvdepth"
    if package.is_symlink():
        package.unlink()
    package.mkdir(parents=True, exist_ok=True)
    for part in PACKAGE_PARTS:
        link, target = package / part, ROOT / part
        if not (link.is_symlink() and link.resolve() == target):
            tmp = package / f".{part}.tmp"
            tmp.unlink(missing_ok=True)
            tmp.symlink_to(target, target_is_directory=target.is_dir())
            tmp.replace(link)


# At import, while MkDocs reads the configuration: mkdocstrings checks its `paths` before any event runs.
link_package_source()

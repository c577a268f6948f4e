"""The project's structure: the import contract, the wheel's contents, the docs and their links."""

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

from spinup_mc.reporting import dictionary
from spinup_mc.reporting.markdown import generated_block

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _lint_imports(cwd):
    return subprocess.run(
        [str(BIN / "lint-imports"), "--no-cache"], cwd=cwd, capture_output=True, text=True, timeout=120
    )


def test_the_import_contract_holds():
    done = _lint_imports(ROOT)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "2 kept, 0 broken" in done.stdout


def test_the_import_contract_names_an_upward_import_and_a_cycle(tmp_path):
    shutil.copytree(ROOT / "spinup_mc", tmp_path / "spinup_mc", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    with open(tmp_path / "spinup_mc" / "model" / "columns.py", "a") as f:
        f.write("\nfrom ..montecarlo import chunks  # noqa\n")  # the model reaching up to the job
    with open(tmp_path / "spinup_mc" / "model" / "faddeeva.py", "a") as f:
        f.write("\nfrom . import fresnel  # noqa\n")  # fresnel imports faddeeva: a cycle inside one layer
    done = _lint_imports(tmp_path)
    assert done.returncode != 0
    assert "spinup_mc.model.columns -> spinup_mc.montecarlo.chunks" in done.stdout
    assert ".faddeeva -> .fresnel" in done.stdout or ".fresnel -> .faddeeva" in done.stdout


def test_the_wheel_holds_every_module(tmp_path):
    """Built from a copy of the sources: a checkout's ``build/`` (setuptools' staging, which keeps a module
    that was moved or deleted) does not count."""
    source = tmp_path / "source"
    shutil.copytree(ROOT / "spinup_mc", source / "spinup_mc", ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, source)
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-q", "-w", str(tmp_path)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("spinup_mc-*.whl")
    packaged = {n for n in zipfile.ZipFile(wheel).namelist() if n.endswith(".py")}
    tree = {p.relative_to(ROOT).as_posix() for p in (ROOT / "spinup_mc").rglob("*.py")}
    assert packaged == tree


def test_the_readme_is_an_entry_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) < 200
    assert "make run" in readme and "make test" in readme


def _links(page: Path):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # code blocks hold no links
    return re.findall(r"\]\(([^)\s]+)\)", text)


def test_every_relative_link_of_the_docs_resolves():
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    assert len(pages) >= 8
    checked = 0
    for page in pages:
        for link in _links(page):
            if re.match(r"[a-z]+://", link) or link.startswith("#"):
                continue
            target = (page.parent / link.split("#")[0]).resolve()
            assert target.exists(), f"{page.relative_to(ROOT)}: broken link {link}"
            checked += 1
    assert checked > 20
    for page in sorted((ROOT / "docs").glob("*.md")):  # every page is reachable from the README
        assert f"docs/{page.name}" in (ROOT / "README.md").read_text(), page.name


def test_the_data_dictionary_page_is_generated_from_the_code():
    page = (ROOT / "docs" / "data-dictionary.md").read_text()
    assert generated_block(page, "data-dictionary") == dictionary.markdown(), "run python pipelines/docs.py"

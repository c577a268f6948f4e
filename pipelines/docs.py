"""Regenerate the generated blocks of docs/ that come from the code: the data dictionary
(``spinup_mc.reporting.dictionary``). The paper and benchmark blocks are written by
``pipelines/validate.py`` and ``pipelines/bench.py`` when they write into results/.

    python pipelines/docs.py
"""

from pathlib import Path

from spinup_mc.reporting import dictionary
from spinup_mc.reporting.markdown import write_generated

DOCS = Path(__file__).resolve().parents[1] / "docs"


def main() -> None:
    write_generated(DOCS / "data-dictionary.md", "data-dictionary", dictionary.markdown())
    print(f"docs: regenerated {DOCS / 'data-dictionary.md'}")


if __name__ == "__main__":
    main()

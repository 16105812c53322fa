"""
``benchmark-results``: the committed results in ``benchmarks/results/``, quoted with the command that made
them, so the benchmarks page shows every result as soon as it is committed and never one that is not there.

- ``:kind: single`` — every ``<name>.txt`` with a ``<name>.json`` beside it that records its ``"command"``
  (``benchmarks/throughput.py`` writes both): the command, then the text output verbatim;
- ``:kind: sweeps`` — every folder with a ``summary.md`` (``sb3-gae sweep report`` writes it, with
  ``curves_<env>.png``): the commands for its grid ``benchmarks/grids/<name>.yml``, the table, the plots.

Works in myst pages; the generated Markdown is rendered in place.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
GRIDS = ROOT / "benchmarks" / "grids"


def single_results() -> list[tuple[Path, str]]:
    """(text output, command) of every result file pair with a recorded command."""
    found = []
    for text in sorted(RESULTS.glob("*.txt")):
        meta = text.with_suffix(".json")
        if not meta.exists():
            continue
        try:
            command = json.loads(meta.read_text(encoding="utf-8")).get("command")
        except (json.JSONDecodeError, AttributeError):
            continue
        if isinstance(command, str):
            found.append((text, command))
    return found


def sweep_results() -> list[Path]:
    return sorted(folder for folder in RESULTS.iterdir() if (folder / "summary.md").exists()) if RESULTS.exists() else []


class BenchmarkResultsDirective(SphinxDirective):
    has_content = False
    option_spec = {"kind": lambda value: directives.choice(value, ("single", "sweeps"))}  # noqa: RUF012

    def run(self) -> list:
        renderer = getattr(self.state, "_renderer", None)
        if renderer is None:
            raise self.error("benchmark-results works in myst (Markdown) pages only")
        page_dir = Path(self.env.doc2path(self.env.docname)).parent
        kind = self.options.get("kind", "single")
        chunks = []
        if kind == "single":
            for text, command in single_results():
                self.env.note_dependency(str(text))
                path = os.path.relpath(text, page_dir).replace(os.sep, "/")
                chunks.append(
                    f"#### `{text.relative_to(ROOT).as_posix()}`\n\n```bash\n{command}\n```\n\n"
                    f"```{{literalinclude}} {path}\n:language: text\n```\n"
                )
        else:
            for folder in sweep_results():
                name = folder.name
                rel_folder = folder.relative_to(ROOT).as_posix()
                grid = GRIDS / f"{name}.yml"
                chunks.append(f"#### `{name}`\n")
                if grid.exists():
                    grid_path = grid.relative_to(ROOT).as_posix()
                    chunks.append(
                        "```bash\n"
                        f"sb3-gae sweep run {grid_path} --out {rel_folder} --workers 2\n"
                        f"sb3-gae sweep report {grid_path} --out {rel_folder}\n```\n"
                    )
                summary = folder / "summary.md"
                self.env.note_dependency(str(summary))
                chunks.append(summary.read_text(encoding="utf-8") + "\n")
                for image in sorted(folder.glob("curves_*.png")):
                    path = os.path.relpath(image, page_dir).replace(os.sep, "/")
                    chunks.append(f"![{name}: {image.stem}]({path})\n")
        if not chunks:
            chunks.append("*None committed yet.*\n")
        renderer.nested_render_text("\n".join(chunks), self.lineno)
        return []


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("benchmark-results", BenchmarkResultsDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

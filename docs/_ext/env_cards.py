"""Env cards from the environments' class docstrings.

Gymnasium-style env docstrings (``## Description``, ``## Action Space``, Markdown tables) are Markdown, which
autodoc would read as reStructuredText. This extension renders them as what they are:

- the ``env-card`` directive (myst pages only) parses a class's docstring with myst, headings shifted down
  one level (``:heading-offset:``, default 1) so that the card's ``## Description`` sits under the page's
  ``## GaeHumanoid-v0``;
- an ``autodoc-process-docstring`` hook replaces such a Markdown docstring, wherever ``autoclass`` meets it,
  by one reST line pointing to the rendered card, so ``autoclass`` still shows the signature with its
  types and nothing is rendered twice.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective


def is_markdown_card(doc: str | None) -> bool:
    """A docstring is a Markdown env card if its first non-empty line is a ``## `` heading."""
    lines = [line.strip() for line in (doc or "").splitlines() if line.strip()]
    return bool(lines) and lines[0].startswith("## ")


def import_object(path: str) -> Any:
    """``"gae_envs.humanoid.GaeHumanoidEnv"`` -> the class."""
    module_name, _, attr = path.rpartition(".")
    return getattr(importlib.import_module(module_name), attr)


class EnvCardDirective(SphinxDirective):
    """``{env-card} gae_envs.humanoid.GaeHumanoidEnv``: the class docstring, rendered as Markdown."""

    required_arguments = 1
    has_content = False
    option_spec = {"heading-offset": directives.nonnegative_int}  # noqa: RUF012

    def run(self) -> list:
        renderer = getattr(self.state, "_renderer", None)
        if renderer is None:
            raise self.error("env-card works in myst (Markdown) pages only")
        path = self.arguments[0]
        try:
            obj = import_object(path)
        except (ImportError, AttributeError) as exc:
            raise self.error(f"env-card: cannot import {path}: {exc}") from exc
        doc = inspect.getdoc(obj)
        if not is_markdown_card(doc):
            raise self.error(f"env-card: the docstring of {path} is not a Markdown env card (no '## ' heading first)")
        module = inspect.getsourcefile(obj)
        if module:
            self.env.note_dependency(module)  # rebuild the page when the env's source changes
        renderer.nested_render_text(doc, self.lineno, heading_offset=self.options.get("heading-offset", 1))
        return []


def _shorten_markdown_card(app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    if what == "class" and is_markdown_card("\n".join(lines)):
        lines[:] = [
            "Its docstring is the environment's env card, written in Markdown and rendered on the",
            ":doc:`/env_cards` page.",
        ]


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("env-card", EnvCardDirective)
    app.connect("autodoc-process-docstring", _shorten_markdown_card)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

"""
``api-modules``: one API section per module of the packages, found by walking them, so a new module shows
up in the reference without anyone editing a page (and, the build being ``-W``, its docstrings must build).

Configuration (``conf.py``):

- ``api_packages``: the packages to walk;
- ``api_documented_elsewhere``: modules whose objects another page documents (skipped here, so no object
  is described twice);
- ``api_members``: the ``:members:`` option per module where not every public member should be listed
  (default: every member, in ``__all__`` when the module has one; ``None``: the module docstring only);
- ``api_extra_data``: module-level data outside ``__all__`` that docstrings refer to (``autodata``).

The directive works in myst pages: it writes a ``## `module``` heading and an ``{eval-rst}`` automodule
block per module and renders them in place.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

from sphinx.application import Sphinx
from sphinx.util.docutils import SphinxDirective


def walk_modules(packages: list[str]) -> list[str]:
    """The packages and every module below them, ``__main__`` modules excluded (importing one runs it)."""
    names = []
    for package_name in packages:
        package = importlib.import_module(package_name)
        names.append(package_name)
        for info in pkgutil.walk_packages(package.__path__, prefix=f"{package_name}."):
            if info.name.rsplit(".", 1)[-1] != "__main__":
                names.append(info.name)
    return names


class ApiModulesDirective(SphinxDirective):
    has_content = False

    def run(self) -> list:
        renderer = getattr(self.state, "_renderer", None)
        if renderer is None:
            raise self.error("api-modules works in myst (Markdown) pages only")
        config = self.env.config
        elsewhere = set(config.api_documented_elsewhere)
        chunks = []
        for name in walk_modules(list(config.api_packages)):
            if name in elsewhere:
                continue
            members = config.api_members.get(name, "")
            options = "" if members is None else f"   :members: {members}".rstrip()
            extra = "".join(f"\n.. autodata:: {name}.{data}\n" for data in config.api_extra_data.get(name, ()))
            chunks.append(f"## `{name}`\n\n```{{eval-rst}}\n.. automodule:: {name}\n{options}\n{extra}```\n")
            module = importlib.import_module(name)
            source = getattr(module, "__file__", None)
            if source:
                self.env.note_dependency(source)
        renderer.nested_render_text("\n".join(chunks), self.lineno)
        return []


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_config_value("api_packages", [], "env")
    app.add_config_value("api_documented_elsewhere", [], "env")
    app.add_config_value("api_members", {}, "env")
    app.add_config_value("api_extra_data", {}, "env")
    app.add_directive("api-modules", ApiModulesDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

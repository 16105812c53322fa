"""
The documentation (docs/, README.md) stays true: the site builds with warnings as errors, its internal
links resolve, every Python example runs, and the paper-to-code map names real functions and tests.

Convention for the examples: every ```python block of a page runs, in order, in one namespace (a page
reads as one script), in a temporary working directory. Training budgets are cut so the suite stays fast:
``.learn(<integer literal>`` and ``.learn(total_timesteps=<integer literal>`` become 256 steps (one
rollout of ``n_steps × n_envs`` transitions is still collected and trained on). Nothing else is changed.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import os
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
README = ROOT / "README.md"
SNIPPET_BUDGET = 256

FENCE = re.compile(
    r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})(?P<info>[^\n]*)\n(?P<body>.*?)^(?P=indent)(?P=fence)[ \t]*$", re.M | re.S
)
LEARN_BUDGET = re.compile(r"\.learn\(\s*(total_timesteps\s*=\s*)?\d[\d_]*")


def markdown_pages() -> list[Path]:
    """Every Markdown page of the docs (the build output excluded) and the README."""
    pages = sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)
    return [*pages, README]


def rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def code_blocks(text: str, language: str) -> list[tuple[int, str]]:
    """(line number, code) of the fenced blocks of ``language``; indented fences (in lists) included."""
    blocks = []
    for match in FENCE.finditer(text):
        if match.group("info").strip().split(" ")[0] == language:
            indent = match.group("indent")
            body = "".join(
                line[len(indent) :] if line.startswith(indent) else line for line in match.group("body").splitlines(True)
            )
            blocks.append((text.count("\n", 0, match.start()) + 2, body))
    return blocks


def prose(text: str) -> str:
    """The text with fenced blocks blanked out (links and names are looked for outside code)."""
    return FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)


# ----------------------------------------------------------------------------------------- examples


PAGES_WITH_PYTHON = [page for page in markdown_pages() if code_blocks(page.read_text(encoding="utf-8"), "python")]


def cut_budgets(code: str) -> str:
    return LEARN_BUDGET.sub(lambda m: f".learn({m.group(1) or ''}{SNIPPET_BUDGET}", code)


def test_budget_convention():
    assert cut_budgets("model.learn(1_000_000, progress_bar=True)") == "model.learn(256, progress_bar=True)"
    assert cut_budgets("model.learn(total_timesteps=10_000)") == "model.learn(total_timesteps=256)"
    assert cut_budgets("model.learn(n_steps)") == "model.learn(n_steps)"  # only literals


@pytest.fixture
def one_torch_thread():
    """The examples' networks are tiny: more threads only contend for the shared cores."""
    import torch as th

    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)


@pytest.mark.parametrize("page", PAGES_WITH_PYTHON, ids=rel)
def test_python_examples_run(page, tmp_path, monkeypatch, one_torch_thread):
    """Every ```python block of the page, in order, in one namespace, budgets cut (see the module docstring)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    namespace: dict = {"__name__": "__main__"}
    for line, code in code_blocks(page.read_text(encoding="utf-8"), "python"):
        compiled = compile(cut_budgets(code), f"{rel(page)}:{line}", "exec")
        exec(compiled, namespace)


# ----------------------------------------------------------------------------------------- the build


class _LinkCollector(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name == "id" or (tag == "a" and name == "name"):
                self.ids.add(value)
            elif (name == "href" and tag in ("a", "link")) or (name == "src" and tag in ("img", "script")):
                self.links.append(value)


def broken_internal_links(site: Path) -> list[str]:
    """Relative links and fragments of the built site that point nowhere."""
    parsed: dict[Path, _LinkCollector] = {}

    def parse(path: Path) -> _LinkCollector:
        if path not in parsed:
            collector = _LinkCollector()
            collector.feed(path.read_text(encoding="utf-8", errors="replace"))
            parsed[path] = collector
        return parsed[path]

    broken = []
    for page in sorted(site.rglob("*.html")):
        for link in parse(page).links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith("//"):
                continue  # external: not checked offline
            target = (page.parent / unquote(parts.path)).resolve() if parts.path else page
            if not target.exists():
                broken.append(f"{page.relative_to(site)}: {link} (no such file)")
                continue
            fragment = unquote(parts.fragment)
            if fragment and target.suffix == ".html" and fragment not in parse(target).ids:
                broken.append(f"{page.relative_to(site)}: {link} (no id {fragment!r})")
    return broken


@pytest.mark.slow  # about 15 s: the whole Sphinx build (`make docs` builds it too)
def test_docs_build_with_warnings_as_errors_and_links_resolve(tmp_path):
    try:
        import myst_parser  # noqa: F401
        import sphinx  # noqa: F401
        import sphinx_rtd_theme  # noqa: F401
    except ImportError as exc:  # the test extra includes the docs extra: a missing package is a broken install
        pytest.fail(f"{exc}: install the docs extra, pip install -e '.[docs]' (make test does)")
    site = tmp_path / "html"
    command = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html"]
    command += ["-d", str(tmp_path / "doctrees"), str(DOCS), str(site)]
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, f"sphinx failed:\n{result.stdout}\n{result.stderr}"
    assert (site / "index.html").exists()
    for page in DOCS.glob("*.md"):
        if not page.name.endswith("_readme_section.md") and page.name != "long_description.md":  # not site pages
            assert (site / page.with_suffix(".html").name).exists(), f"{rel(page)} was not built"
    broken = broken_internal_links(site)
    assert not broken, "broken internal links:\n" + "\n".join(broken)


# ----------------------------------------------------------------------------------------- links in the sources

MARKDOWN_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_LINK = re.compile(r"""(?:src|href)\s*=\s*["']([^"']+)["']""")


def link_base(page: Path) -> Path:
    """README sections drafted in docs/ are written relative to the repository root, like the README."""
    return ROOT if page.name.endswith("_readme_section.md") else page.parent


@pytest.mark.parametrize("page", markdown_pages(), ids=rel)
def test_relative_links_point_to_files(page):
    text = prose(page.read_text(encoding="utf-8"))
    text = re.sub(r"`[^`\n]+`", "", text)  # inline code is not a link
    broken = []
    for link in MARKDOWN_LINK.findall(text) + HTML_LINK.findall(text):
        parts = urlsplit(link)
        if parts.scheme or parts.netloc or not parts.path:
            continue  # external, or an anchor on the same page (checked by the build)
        if not (link_base(page) / unquote(parts.path)).exists():
            broken.append(link)
    assert not broken, f"{rel(page)} links to missing files: {broken}"


# ----------------------------------------------------------------------------------------- names

TEST_REFERENCE = re.compile(r"`(tests/[\w/]+\.py)::(\w+)`")
DOTTED_NAME = re.compile(r"`~?((?:sb3_gae|gae_envs)(?:\.\w+)+)`")


def resolve(dotted: str) -> object:
    """Import the longest importable module prefix of ``dotted`` and get the rest as attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


def test_functions(path: str) -> set[str]:
    tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
    return {node.name for node in tree.body if isinstance(node, ast.FunctionDef | ast.ClassDef)}


test_functions.__test__ = False  # type: ignore[attr-defined]  # a helper, not a test


@pytest.mark.parametrize("page", markdown_pages(), ids=rel)
def test_named_tests_and_objects_exist(page):
    """`tests/x.py::test_y` and dotted `sb3_gae.…` / `gae_envs.…` names in the prose must be real."""
    text = prose(page.read_text(encoding="utf-8"))
    missing = []
    for path, name in TEST_REFERENCE.findall(text):
        if not (ROOT / path).exists() or name not in test_functions(path):
            missing.append(f"{path}::{name}")
    for dotted in DOTTED_NAME.findall(text):
        try:
            resolve(dotted)
        except (ImportError, AttributeError):
            missing.append(dotted)
    assert not missing, f"{rel(page)} names what does not exist: {missing}"


def test_paper_map_covers_the_paper():
    """One row at least for each equation from 11 to 26 and each section the map promises."""
    text = (DOCS / "paper_map.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| ---")]
    first_cells = " ".join(row.split("|")[1] for row in rows)
    covered: set[int] = set()
    for first, last in re.findall(r"Eq\. (\d+)(?:–(\d+))?", first_cells):
        covered.update(range(int(first), int(last or first) + 1))
    missing = sorted(set(range(11, 27)) - covered)
    assert not missing, f"equations without a row in docs/paper_map.md: {missing}"
    for section in ("§3", "§4", "§5", "§6.1", "§6.2"):
        assert section in first_cells, f"{section} has no row in docs/paper_map.md"
    assert TEST_REFERENCE.search(text)


def test_parameter_table_matches_the_signature():
    """The defaults in gae_trpo.md's table of main parameters are GAETRPO's."""
    from sb3_gae import GAETRPO

    signature = inspect.signature(GAETRPO)
    text = (DOCS / "gae_trpo.md").read_text(encoding="utf-8")
    section = text.split("## Main parameters", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `(\w+)` \| `([^`]+)` \|", section, re.M)
    assert len(rows) >= 10
    for name, default in rows:
        assert name in signature.parameters, f"gae_trpo.md documents {name}, which GAETRPO does not take"
        assert default == repr(signature.parameters[name].default), f"{name}: docs say {default}"


def test_every_environment_has_a_card_and_a_preview():
    from gymnasium.envs.registration import registry

    import gae_envs

    text = (DOCS / "env_cards.md").read_text(encoding="utf-8")
    for env_id in gae_envs.ENV_IDS:
        entry_point = registry[env_id].entry_point
        assert isinstance(entry_point, str)
        assert f"```{{env-card}} {entry_point.replace(':', '.')}" in text, f"no env card for {env_id}"
        assert f"(_static/envs/{env_id}.png)" in text and (DOCS / "_static" / "envs" / f"{env_id}.png").exists()


def test_env_table_is_the_envs():
    """docs/envs.md's table of the two robots: sizes, coefficients, fall heights, control step and cap are the code's."""
    import gymnasium as gym

    import gae_envs

    text = (DOCS / "envs.md").read_text(encoding="utf-8")
    rows = {
        line.split(" | ")[0].strip("| "): line.strip("|").split(" | ")[1:]
        for line in text.splitlines()[:40]
        if line.startswith("| ")
    }
    ids = [cell.strip(" `|") for cell in rows[""]]
    assert ids == list(gae_envs.ENV_IDS)
    for column, env_id in enumerate(ids):
        env = gym.make(env_id)
        unwrapped = env.unwrapped
        kwargs = {k: p.default for k, p in inspect.signature(type(unwrapped).__init__).parameters.items()}
        cell = {name: values[column].strip(" |") for name, values in rows.items()}
        n_obs, nq, nv = map(
            int, re.match(r"`Box\(-inf, inf, \((\d+),\)\)` = qpos (\d+) \+ qvel (\d+)", cell["observation"]).groups()
        )
        assert (n_obs, nq, nv) == (env.observation_space.shape[0], unwrapped.model.nq, unwrapped.model.nv)
        n_act = int(re.match(r"`Box\(-1, 1, \((\d+),\)\)`", cell["action"]).group(1))
        assert n_act == env.action_space.shape[0] and env.action_space.low.min() == -1 and env.action_space.high.max() == 1
        weights = re.fullmatch(r"([\d.]+)·v − ([\de.-]+)‖τ‖² − ([\de.-]+) e² \+ ([\d.]+)", cell["reward defaults"]).groups()
        expected = ("forward_reward_weight", "ctrl_cost_weight", "impact_cost_weight", "alive_reward")
        assert tuple(map(float, weights)) == tuple(kwargs[name] for name in expected)
        assert float(re.match(r"([\d.]+) m", cell["falls when root z <"]).group(1)) == kwargs["fall_threshold"]
        assert cell["control step"].startswith(f"{unwrapped.dt:g} s")
        assert cell["episode cap"].startswith(f"{env.spec.max_episode_steps} steps")
        env.close()

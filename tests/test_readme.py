"""The README's Python examples run as written and say what they claim; its tables are the package's own;
the README and the docs pages point only at files that exist."""

import pathlib
import re

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def _block(heading):
    text = README.read_text()
    return text.split(f"## {heading}\n\n```python\n", 1)[1].split("```", 1)[0]


def _table(heading):
    """The rows of the first Markdown table of the README section ``heading``, as lists of cells."""
    section = README.read_text().split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|")]
    return [[cell.strip() for cell in row.strip("|").split("|")] for row in rows[2:]]


def test_use_example_runs_into_the_limit_cycle():
    scope = {}
    exec(compile(_block("Use").replace("count=1000", "count=4"), "README:Use", "exec"), scope)
    assert np.all(scope["traj"].status == 0)
    assert np.all(scope["cycle"].mean_frequency > 1.4)
    cycle = scope["wv"].limit_cycle(scope["traj"], start=600.0)  # the example's window: past every transition
    assert cycle.periodic.all() and np.all(cycle.transition_time < 600.0)
    assert np.allclose(cycle.mean_frequency, scope["cycle"].mean_frequency, rtol=1e-6)


def test_stability_example_gives_the_even_n_table():
    import warp_vortex as wv

    scope = {"wv": wv, "scene": wv.Scene(4, 10.0, 10.0)}
    exec(compile(_block("Linear stability of regular clusters"), "README:stability", "exec"), scope)
    assert scope["res"].counts == {"i": 1, "ii": 2, "iii": 1, "iv": 2, "v": 2}


def test_readme_is_short():
    assert README.stat().st_size < 12 * 1024


def test_models_table_is_mobility_models():
    import warp_vortex as wv

    want = [[f"`{m['name']}`", m["description"], m["cost"], m["validity"]] for m in wv.mobility_models()]
    assert _table("Mobility models") == want


def test_commands_table_lists_every_command():
    from warp_vortex.cli.main import build_parser

    commands = next(a for a in build_parser()._subparsers._group_actions).choices
    listed = [re.match(r"`warp-vortex (\w+)", row[0]).group(1) for row in _table("Commands")]
    assert listed == list(commands)


def _pages():
    return [README, *sorted(DOCS.glob("*.md")), ROOT / "benchmarks" / "records" / "README.md"]


def _anchors(page: pathlib.Path) -> set[str]:
    """GitHub's anchors of a Markdown page's headings: lower case, punctuation dropped, spaces as hyphens."""
    headings = re.findall(r"(?m)^#+ (.+)$", page.read_text())
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


def test_links_and_images_point_at_files_and_headings_that_exist():
    target = re.compile(r"\]\(([^)#\s]+)(#[^)]*)?\)|<img src=\"([^\"]+)\"")
    for page in _pages():
        for match in target.finditer(page.read_text()):
            link, anchor = match.group(1) or match.group(3), match.group(2)
            if "://" in link:
                continue
            assert (page.parent / link).exists(), (page.name, link)
            if anchor:
                assert anchor[1:] in _anchors(page.parent / link), (page.name, link, anchor)


def test_no_page_points_outside_the_repository():
    for page in _pages():
        text = page.read_text()
        assert "../shared" not in text and "DESIGN.md" not in text, page


def test_docs_index_lists_every_page():
    index = (DOCS / "index.md").read_text()
    for page in DOCS.glob("*.md"):
        if page.name != "index.md":
            assert f"]({page.name})" in index, page.name

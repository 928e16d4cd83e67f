"""The docs agree with the code, and the repository speaks only of itself.

The generated blocks of docs/environment.md (between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``) come from the declarations in the code; ``python tests/test_docs.py``
rewrites them.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV_DOC = ROOT / "docs" / "environment.md"
MODEL_DOC = ROOT / "docs" / "model.md"
REPRODUCTION_DOC = ROOT / "docs" / "reproduction.md"
README = ROOT / "README.md"


def generated_blocks(doc: Path = ENV_DOC) -> dict[str, str]:
    """The generated blocks of ``doc`` by name."""
    if doc == REPRODUCTION_DOC:
        from baselines import ladder

        rungs, faults = ladder.ladder(), ladder.fault_ladder()
        results = ladder.run("observer", rungs, 1) + ladder.run("no observer", rungs, 1)
        settings = ("reference", "reference-sync")
        fault_results = [r for s in settings for r in ladder.run(s, faults, 1)]
        return {
            "ladder-table": ladder.table(results),
            "fault-ladder-table": ladder.table(fault_results, settings),
        }
    if doc == MODEL_DOC:
        from usv_envs.model.conditions import conditions_table
        from usv_envs.model.sea_states import sea_states_table

        return {"conditions-table": conditions_table(), "sea-states-table": sea_states_table()}
    from usv_envs.envs.config import EnvConfig
    from usv_envs.terms import tables as terms

    cfg = EnvConfig()
    names = terms.observation_names(cfg)
    listing = ", ".join(f"`{n}`" for n in names) + f" ({len(names)} entries)\n"
    defaults = {row.weight: getattr(cfg, row.weight) for row in terms.REWARDS}
    from usv_envs.model.randomize import randomize_table

    return {
        "arguments": EnvConfig.arguments_table(),
        "randomize-table": randomize_table(),
        "observations": listing,
        "observation-table": terms.observation_table(),
        "reward-table": terms.reward_table(defaults),
        "termination-table": terms.termination_table(),
    }


def _block(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- {name}:start -->\n)(.*?)(<!-- {name}:end -->)", re.S)


def render(text: str, doc: Path = ENV_DOC) -> str:
    for name, body in generated_blocks(doc).items():
        text, count = _block(name).subn(lambda m, b=body: m[1] + b + m[3], text)
        assert count == 1, f"{doc.name} has no '{name}' block"
    return text


@pytest.mark.parametrize("doc", [ENV_DOC, MODEL_DOC, REPRODUCTION_DOC], ids=lambda p: p.name)
def test_generated_doc_tables_match_the_code(doc):
    text = doc.read_text()
    assert render(text, doc) == text, f"docs/{doc.name} is stale: run python tests/test_docs.py"


def test_every_argument_has_a_meaning():
    import dataclasses

    from usv_envs.envs.config import EnvConfig

    for field in dataclasses.fields(EnvConfig):
        assert field.metadata.get("doc"), field.name


def test_readme_is_short():
    assert len(README.read_text().splitlines()) <= 200


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(
        ["git", "ls-files", "README.md", "CHANGELOG.md", "docs", "*.py", "*.yaml", "*.toml"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [ROOT / p for p in out.stdout.split() if (ROOT / p).suffix in {".md", ".py", ".yaml"}]


HISTORY = re.compile(
    r"\bsessions? [0-9]|\b(commit|at) (?=[0-9]*[a-f])[0-9a-f]{7,40}\b|\.\./shared|SPEC Sec",
    re.I,
)


def test_no_development_history_or_outside_paths_in_the_tree():
    this = Path(__file__).resolve()
    hits = [
        f"{path.relative_to(ROOT)}:{i}: {line.strip()}"
        for path in _tracked_text_files()
        if path.resolve() != this
        for i, line in enumerate(path.read_text().splitlines(), 1)
        if HISTORY.search(line)
    ]
    assert not hits, "\n".join(hits[:10])


def test_model_doc_anchors_cited_in_code_exist():
    slugs = {
        re.sub(r"[^a-z0-9 -]", "", h.lower()).strip().replace(" ", "-")
        for h in re.findall(r"^#+ (.+)$", (ROOT / "docs" / "model.md").read_text(), re.M)
    }
    cited = set()
    for path in _tracked_text_files():
        cited |= set(re.findall(r"docs/model\.md#([a-z0-9-]+)", path.read_text()))
    assert cited, "no code cites docs/model.md"
    assert cited <= slugs, sorted(cited - slugs)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    for doc in (ENV_DOC, MODEL_DOC, REPRODUCTION_DOC):
        doc.write_text(render(doc.read_text(), doc))
        print(f"rewrote {doc.relative_to(ROOT)}")

"""The docs cannot drift and hold no history: no issue numbers, commit hashes or "earlier
versions" in the README, docs/, configs/ or the package; module docstrings of at most 15 lines;
every section of docs/MODEL.md that a docstring cites exists; nothing points outside the
repository."""

import ast
import re

import numpy as np
import pytest
from helpers import ROOT

TEXT = [ROOT / "README.md", *(ROOT / "docs").glob("*.md"), *(ROOT / "configs").glob("*.toml")]
CODE = sorted((ROOT / "wmrjax").rglob("*.py"))
HISTORY = [
    (re.compile(r"\b[Ii]ssues? #?\d+"), "an issue number"),
    (re.compile(r"(?<![\w.])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*\d)[0-9a-f]{7,40}(?![\w.+-])"), "a hash"),
    (re.compile(r"earlier versions?|previous versions?|used to (say|give|print)", re.I), "history"),
    (re.compile(r"\.\./shared|shared/MODEL"), "a path outside the repository"),
]


def test_no_history_in_docs_configs_or_code():
    found = []
    for path in TEXT + CODE:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for pattern, what in HISTORY:
                if m := pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{n}: {what}: {m.group(0)!r}")
    assert not found, "\n".join(found)


def test_module_docstrings_are_short():
    long = {}
    for path in CODE:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        if len(doc.splitlines()) > 15:
            long[str(path.relative_to(ROOT))] = len(doc.splitlines())
    assert not long, long


def test_every_model_section_cited_exists():
    heads = re.findall(r"^## (.+)$", (ROOT / "docs" / "MODEL.md").read_text(), re.M)
    bad, n = [], 0
    for path in CODE + sorted((ROOT / "tests").glob("test_*.py")):
        text = path.read_text(encoding="utf-8")
        for m in re.finditer(r"docs/MODEL\.md §", text):
            n += 1
            after = text[m.end() : m.end() + 40]
            if not any(after.startswith(h) for h in heads):
                bad.append(f"{path.relative_to(ROOT)}: §{after.split(chr(10))[0]}")
    assert n and not bad, bad


def test_the_findings_are_what_report_writes_from_its_data():
    """docs/FINDINGS.md and the README's findings block are `wmrjax report`'s rendering of the
    committed docs/findings.json (its numbers come from the run that wrote them)."""
    import json

    from wmrjax.studies import report

    data = json.loads((ROOT / "docs" / "findings.json").read_text(encoding="utf-8"))
    assert not data["quick"], "docs/ holds a --quick report: run wmrjax report --out docs"
    assert (ROOT / "docs" / "FINDINGS.md").read_text(encoding="utf-8") == report.markdown(data)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert report.with_findings(readme, data) == readme, (
        "run wmrjax report --out docs --readme README.md"
    )
    assert len(data["main"]) == 5 and data["claims"]
    cells = [c for line in report.markdown(data).splitlines() if line.startswith("|")
             for c in line.split(" | ")]  # fmt: skip
    assert max(map(len, cells)) <= 300, "a table cell a reader cannot take in at a glance"


@pytest.mark.slow
def test_the_readme_is_one_screen_of_guide_and_its_example_runs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    code = code.replace('["sim.duration=20"]', '["sim.duration=6", "network.warmup=50"]')
    printed = []
    exec(compile(code, "README.md", "exec"), {"print": lambda *a: printed.append(a)})
    (mse, mse_steady, K), (per_eta,) = printed
    assert float(mse) > 0 and float(mse_steady) > 0 and K.shape == (3,)
    assert per_eta.shape == (3,) and len(set(per_eta.tolist())) == 3  # one MSE per η


def test_the_findings_open_with_the_transfer_study_and_show_its_figures():
    """FINDINGS.md's first section answers whether adaptation beats the tuned fixed gains when
    things change, on each platform, with its table and its heat map (committed beside it)."""
    import json

    from wmrjax.studies import report

    data = json.loads((ROOT / "docs" / "findings.json").read_text(encoding="utf-8"))
    page = report.markdown(data)
    first = next(line for line in page.splitlines() if line.startswith("## "))
    assert first == "## Does adaptation beat the best fixed gains when things change?"
    from wmrjax.studies import transfer

    for plat, res in data["transfer"].items():
        assert res["answer"] == transfer.answer(res)  # the line is its data's, as written now
        assert f"**{res['answer']}**" in page
        assert (ROOT / "docs" / report.FIGURES[plat]).is_file()
        assert f"]({report.FIGURES[plat]})" in page
    for figures in (report.ETA_FIGURES, report.GAIN_FIGURES):  # PI against η, K(t)
        for name in figures.values():
            assert (ROOT / "docs" / name).is_file() and f"]({name})" in page


def test_report_refuses_a_readme_without_its_block_before_running(tmp_path, capsys):
    from wmrjax.cli import main

    (tmp_path / "R.md").write_text("# no block\n")
    assert main(["report", "--out", str(tmp_path / "o"), "--readme", str(tmp_path / "R.md")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected one block" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_report_quick_writes_the_page_from_its_data(tmp_path):
    import json

    from wmrjax.cli import main
    from wmrjax.studies import report

    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{report.START}\nold\n{report.END}\nrest\n")
    out = tmp_path / "docs"
    assert main(["report", "--quick", "--quiet", "--out", str(out), "--readme", str(readme)]) == 0
    data = json.loads((out / "findings.json").read_text())
    assert data["quick"] and len(data["main"]) == 5
    assert (out / "FINDINGS.md").read_text() == report.markdown(data)
    assert readme.read_text() == report.with_findings(readme.read_text(), data)
    assert "old" not in readme.read_text() and readme.read_text().endswith("rest\n")


def test_the_pages_compile_a_run_with_filter_jit():
    """`jax.jit(wmrjax.run)` traces the reference's static kind (every path is compiled) and
    fails on `log=False`: every page shows `eqx.filter_jit`, and that call works as shown."""
    for page in (ROOT / "README.md", ROOT / "docs" / "API.md"):
        text = page.read_text(encoding="utf-8")
        assert "jax.jit(wmrjax.run" not in text and "jax.jit(lambda p: wmrjax.run" not in text
        assert "eqx.filter_jit(wmrjax.run)" in text, page


@pytest.mark.slow
def test_the_api_page_runs():
    """docs/API.md's Python blocks, in order, as one script (shorter horizons)."""
    page = (ROOT / "docs" / "API.md").read_text(encoding="utf-8")
    code = "\n".join(b.split("```", 1)[0] for b in page.split("```python\n")[1:])
    code = code.replace("sim.duration=20", "sim.duration=6").replace(
        "sim.duration=10", "sim.duration=4"
    )
    code = code.replace('["sim.duration=6"]', '["sim.duration=6", "network.warmup=50"]')
    printed = []
    exec(compile(code, "docs/API.md", "exec"), {"print": lambda *a: printed.append(a)})
    assert len(printed) == 9
    (mse, mse_tr, mse_ss), (K, shape), (law, dK), (many,), (cos, rel), (grad,), (tuned, loss) = (
        printed[:7]
    )
    th = printed[7][0]
    same, run_mse = printed[8]
    assert same is True and run_mse > 0
    assert law == "Samson" and dK.shape == (2, 3)
    assert 0 < float(mse) and np.isfinite([float(mse_tr), float(mse_ss)]).all() and K.shape == (3,)
    assert many.shape == (4,) and np.isfinite(many).all() and len(set(many.tolist())) == 4
    assert -1 <= cos <= 1 and rel >= 0
    assert grad.shape == (3,) and np.isfinite(grad).all() and np.any(grad != 0)
    assert np.isfinite(loss) and "controller.gains" in tuned
    planted = np.asarray((0.26, 0.25, 0.0, 1.0, 0.0, 1.08))
    assert np.allclose(np.asarray(th)[[0, 1, 3, 5]], planted[[0, 1, 3, 5]], rtol=0.2)

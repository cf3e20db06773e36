"""The README's "Reading the results" snippets, run as an analyst would: from a folder that
holds out/results and out/tracks/heidelberg. Each must leave `answer`; all must agree.
Prints "N passed, N failed"; exits 1 when any failed."""

import re
import sys

import polars as pl

readme = open(sys.argv[1], encoding="utf-8").read()
section = readme.split("## Reading the results", 1)[1].split("\n## ", 1)[0]
snippets = re.findall(r"```python\n(.*?)```", section, re.S)
answers, passed, failed = {}, 0, 0
for code in snippets:
    name = code.splitlines()[0].lstrip("# ").strip()
    scope = {}
    try:
        exec(code, scope)
        a = scope["answer"]
        a = a if isinstance(a, pl.DataFrame) else pl.from_pandas(a.reset_index(drop=True))
        answers[name] = a.select("track", "line", "best", "best_lcc", "zero_emission", "zero_lcc", "premium_eur_per_km")
        passed += 1
    except Exception as e:  # noqa: BLE001
        failed += 1
        print(f"FAILED {name}: {e!r}")
print({k: v.height for k, v in answers.items()})
names = list(answers)
for other in names[1:]:
    a, b = answers[names[0]], answers[other]
    same = a.height == b.height and a.height > 0 and a.select("track", "best", "zero_emission").equals(b.select("track", "best", "zero_emission"))
    close = same and all(
        (a[c] - b[c]).abs().max() < 1e-12 for c in ["best_lcc", "zero_lcc", "premium_eur_per_km"]
    )
    if close:
        passed += 1
    else:
        failed += 1
        print(f"FAILED {names[0]} and {other} disagree:\n{a}\n{b}")
if len(snippets) < 3:
    failed += 1
    print(f"FAILED: {len(snippets)} snippets, expected polars, pandas and DuckDB")
print(answers[names[0]] if names else "")
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)

"""Validate Argo Workflows manifests against Argo's schema, as hera models it (generated from
Argo's OpenAPI): every field must parse with its type, and nothing may be lost on the way —
the model's dump must give back the manifest exactly, so a misspelt or unknown field (which
the models would ignore) is an error too. Prints "N passed, N failed"."""

import sys

import yaml
from hera.workflows import models

KINDS = {"CronWorkflow": models.CronWorkflow, "Workflow": models.Workflow, "WorkflowTemplate": models.WorkflowTemplate}
passed = failed = 0


def diff(a, b, path=""):
    """Where `a` (the manifest) has what `b` (the round-trip) lacks or holds otherwise."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in a:
            if k not in b:
                yield f"{path}.{k}: unknown to the schema"
            else:
                yield from diff(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            yield from diff(x, y, f"{path}[{i}]")
    elif str(a) != str(b):
        yield f"{path}: {a!r} became {b!r}"


for path in sys.argv[1:]:
    for doc in yaml.safe_load_all(open(path, encoding="utf-8")):
        kind = doc.get("kind")
        try:
            model = KINDS[kind].model_validate(doc)
            back = model.model_dump(by_alias=True, exclude_none=True, mode="json")
            problems = list(diff(doc, back))
        except Exception as e:  # noqa: BLE001 — a manifest that does not parse fails
            problems = [repr(e)]
        if problems:
            failed += 1
            print(f"FAILED {path} {kind} {doc['metadata']['name']}:", *problems, sep="\n  ")
        else:
            passed += 1
            print(f"ok {path} {kind} {doc['metadata']['name']}")
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)

"""The house rules of docs/architecture.md, checked by reading the imports: data flows one way
(no module imports a later stage, not even inside a function), no module imports another's
private names, and no file is a room too big to read."""
import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "gpumorph"
# Stages in the order data flows; a module may import its own stage and those before it.
# errors, arguments, signals, devices, kernels and shaders are for everyone.
STAGES = ["errors", "arguments", "pictures", "signals", "devices", "easing", "kernels", "shaders", "mesh", "topology", "gallery", "shapes", "solve", "morph",
          "render", "plots", "export", "farm", "cli"]
MAX_LINES = 400


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        yield path, parts


def stage_of(parts) -> str:
    return parts[0] if parts and parts[0] not in ("__init__", "__main__") else "package"


def imports(path):
    """(module imported, names imported from it or None, line) for every gpumorph import."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("gpumorph"):
            yield node.module, [alias.name for alias in node.names], node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("gpumorph"):
                    yield alias.name, None, node.lineno


def target_stage(module: str, names) -> list[str]:
    parts = module.split(".")[1:]
    if parts:
        return [parts[0]]
    return list(names or [])  # `from gpumorph import gallery` names the stage itself


def test_every_module_imports_only_earlier_stages():
    wrong = []
    for path, parts in modules():
        here = stage_of(parts)
        if here in ("package", "__main__"):
            continue
        for module, names, line in imports(path):
            for there in target_stage(module, names):
                if there not in STAGES:
                    continue
                if STAGES.index(there) > STAGES.index(here):
                    wrong.append(f"{path.relative_to(ROOT)}:{line} ({here}) imports {module} ({there})")
    assert not wrong, "\n".join(wrong)


def test_no_module_imports_a_private_name_of_another():
    wrong = []
    for path, parts in modules():
        for module, names, line in imports(path):
            private_module = any(p.startswith("_") and p != "__init__" for p in module.split("."))
            private_names = [n for n in names or [] if n.startswith("_") and not n.endswith("__")]
            if private_module or private_names:
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {module} {private_names}")
    assert not wrong, "\n".join(wrong)


def test_no_room_is_too_big_to_read():
    big = [f"{path.relative_to(ROOT)} ({n} lines)" for path, _ in modules()
           if (n := len(path.read_text().splitlines())) > MAX_LINES]
    assert not big, ", ".join(big)


def test_tests_and_benchmarks_use_public_names_of_gpumorph():
    wrong = []
    for folder in ("tests", "benchmarks", "examples"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for module, names, line in imports(path):
                if any(p.startswith("_") for p in module.split(".")) or \
                        any(n.startswith("_") and not n.endswith("__") for n in names or []):
                    wrong.append(f"{path.relative_to(ROOT)}:{line} imports {module} {names}")
    assert not wrong, "\n".join(wrong)

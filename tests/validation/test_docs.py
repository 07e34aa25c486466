"""The README's generated parts agree with the code (STYLE: tables generated from the registry)."""

from validation import docs


def test_readme_method_table_is_up_to_date():
    text = docs.README.read_text()
    assert docs.render(text) == text, "README method table is stale: run `python -m validation.docs`"


def test_method_table_lists_every_method():
    import integrators

    table = docs.method_table()
    for name in integrators.METHODS:
        assert f"| `{name}` |" in table


def _python_blocks():
    import re

    return re.findall(r"```python\n(.*?)```", docs.README.read_text(), re.S)


def test_readme_python_blocks_run_as_written():
    """Every ```python block of the README runs on its own, in a fresh namespace (a newcomer copies
    one block at a time)."""
    blocks = _python_blocks()
    assert len(blocks) >= 5
    for i, block in enumerate(blocks):
        exec(compile(block, f"README python block {i}", "exec"), {})


# -- the README's shell commands ----------------------------------------------------------------
TOOLS = ("liegauge", "python", "pytest", "make", "source", "bash", "time")


def _shell_commands():
    """Every command line of the README: the lines of its ```sh blocks (continuations joined,
    comments dropped) and the inline code spans that start with a tool of TOOLS and an argument."""
    import re

    text = docs.README.read_text()
    out = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #")[0].strip()
            if line and not line.startswith("#"):
                out.append(line)
    for span in re.findall(r"`([^`]+)`", re.sub(r"```.*?```", "", text, flags=re.S)):
        span = " ".join(span.split())
        words = span.split()
        if len(words) > 1 and words[0].removeprefix(".venv/bin/") in TOOLS:
            out.append(span)
    return out


def _check_command(line, root, parser, targets):
    """Raise AssertionError when ``line`` cannot work as written on this repository: an unknown make
    target, liegauge arguments its parser refuses, a ``python -m`` module that does not import, or a
    file the command names that does not exist."""
    import importlib.util
    import shlex

    if "|" in line or "[" in line:  # a grammar (`a | b [--opt]`): check the command and sub-command only
        line = " ".join(line.split()[:3])
    argv = shlex.split(line)
    if argv[0] == "time":
        argv = argv[1:]
    tool = argv[0].removeprefix(".venv/bin/")
    if argv[0].startswith(".venv/bin/") or tool in ("source", "bash"):
        assert tool in TOOLS, line
    if tool in ("source", "bash"):
        assert (root / argv[1]).exists() or argv[1] == ".venv/bin/activate", line  # .venv: made by `make venv`
        return
    if tool == "make":
        for t in argv[1:]:
            assert t in targets, f"{line!r}: no make target {t!r}"
        return
    if tool == "python" and argv[1:2] == ["-m"]:
        mod, argv = argv[2], argv[2:]
        assert importlib.util.find_spec(mod) is not None, f"{line!r}: no module {mod}"
        if mod != "pytest":
            return
        tool = "pytest"
    if tool == "pytest":
        for a in argv[1:]:
            if "/" in a or a.endswith(".py"):
                assert (root / a.split("::")[0]).exists(), f"{line!r}: no file {a}"
        return
    assert tool == "liegauge", line
    try:
        args = parser.parse_args(argv[1:])
    except SystemExit as e:  # argparse exits 0 after --help and 2 on an argument it refuses
        assert e.code == 0, f"{line!r}: liegauge refuses these arguments"
        return
    assert getattr(args, "func", None), f"{line!r}: names no liegauge sub-command"


def test_readme_shell_commands_work_on_this_repository():
    """Every shell command of the README names a real make target, module, file or liegauge
    sub-command with arguments that its parser accepts (parsed, not run: the stability example
    is 10⁸ steps).  The README says to activate .venv first, so the bare tool names are right."""
    import pathlib
    import re

    from validation.cli import build_parser

    root = pathlib.Path(docs.README).parent
    targets = set(re.findall(r"^([A-Za-z][\w-]*):", (root / "Makefile").read_text(), re.M))
    lines = _shell_commands()
    assert any(ln.startswith("liegauge stability") for ln in lines) and "make study" in lines
    assert "source .venv/bin/activate" in lines, "the README must say to activate .venv"
    parser = build_parser()
    for line in lines:
        _check_command(line, root, parser, targets)


def test_the_shell_command_check_refuses_what_does_not_work():
    """The check above can fail: each of these is wrong in one way."""
    import pathlib

    import pytest

    from validation.cli import build_parser

    root, parser = pathlib.Path(docs.README).parent, build_parser()
    for bad in ("make stduy", "liegauge stability --case rigid_asymmetric --h 0.01", "liegauge studdy",
                "python -m validation.no_such_module", "pytest tests/validation/test_nothing.py"):
        with pytest.raises(AssertionError):
            _check_command(bad, root, parser, {"study", "test"})

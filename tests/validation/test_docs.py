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

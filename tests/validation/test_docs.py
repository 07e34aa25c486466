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

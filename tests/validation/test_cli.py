"""The thin CLI layer: sub-commands exist and the demo prints conserved invariants."""

import re

import pytest

from validation import cli


def test_help_lists_subcommands(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for sub in ("study", "stability", "reference", "demo"):
        assert sub in out


def test_demo_runs_and_conserves(capsys):
    assert cli.main(["demo", "--t-end", "1"]) == 0
    out = capsys.readouterr().out
    # DOP853 at rtol 1e-12 over t = 1: every invariant's relative change is far below 1e-9
    rows = re.findall(r"^(energy|casimir_L|casimir_C|L_lab|kelvin)\s.*\s(\d\.\d+e[-+]\d+)\s*$", out, flags=re.M)
    changes = [float(v) for _, v in rows]
    assert len(changes) == 5 and max(changes) < 1e-9


@pytest.mark.fault('CLI', '`liegauge demo --t-end -1 / 0 / nan / inf`',
                   'refused: `--t-end must be a finite number > 0`')
@pytest.mark.parametrize("bad", ["-1", "0", "nan", "inf"])
def test_demo_refuses_a_t_end_it_cannot_run(bad, capsys):
    """--t-end must be finite and after t = 0 (backward or NaN runs are refused with the argument named)."""
    with pytest.raises(SystemExit, match="--t-end must be a finite number > 0"):
        cli.main(["demo", "--t-end", bad])

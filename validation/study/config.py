"""The study config (TOML): its schema, the validation of keys, types and names, and its hash.

Config schema
-------------
Top level::

    name = "quick"                 # str, required: the study's name
    description = "..."            # str
    max_steps = 10_000_000         # int > 0: step budget of one task (a step size needing more is refused)
    energy_targets = [1e-6, 1e-10] # floats in (0, 1): targets of the "fastest" table
    timing_repeats = 3             # int > 0: batches of back-to-back runs, each >= MIN_TIMING, fastest kept
    reference_fp = "real128"       # "double" | "real128": precision of a reference that must be built
    reference_samples = 1001       # int > 1: sample count of a reference that must be built
                                   # (default: the case's own, validation.cases)

    [[experiment]]                 # one or more
    kind = "convergence"           # "convergence" | "long", required
    case = "NAME"                  # str, required (validation.cases)
    methods = ["RKMK4", "heyoka"]  # list of str, required (integrators.METHODS and "heyoka")
    h = [0.1, 0.05, 0.025]         # positive floats: step sizes of the fixed-step methods
    tol = [1e-8, 1e-12]            # positive floats: rtol = atol of the adaptive methods and heyoka
    name = "..."                   # str, default "<case>:<kind>"
    t_end = 10.0                   # float > 0, default the case's t_end
    per_method = { heyoka = [1e-16] }  # method = [h or tol]: overrides h / tol for that method
    n_samples = 20                 # int >= 3: sample times per task
    t_min = 0.01                   # float > 0, long only: first sample time (default t_end/1e4)
    ensemble = 1                   # int >= 1, long only: RMS over this many perturbed initial states
    error = "auto"                 # convergence and longtime: key of reference.score used as the
                                   # global error ("auto": "xi" if present, else the max of R, L, axes)

Long-time work–precision (``kind = "longtime"``, validation.study.longtime) takes ``case``,
``methods``, ``h``, ``tol``, ``per_method``, ``name``, ``t_end``, ``t_min``, ``error`` and::

    chunk = 1000.0                 # float > 0: time units per chunk (the resume granularity; default t_end/10)
    samples_per_decade = 10        # int > 0: log-spaced error samples per decade of t
    ref_t_end = 100.0              # float > 0: span of the global-error run against the reference
                                   # (default: the reference's span, at most t_end)
    horizons = [1e6, 1e8]          # positive floats: horizons the errors are extrapolated to
    targets = [1e-3, 1e-6, 1e-10]  # floats in (0, 1): energy-error targets at the horizons
    min_batch = 0.2                # float > 0: seconds a timed batch must last (above the timer noise)

Unknown keys and wrong types are refused with the key named (``experiment[1].h``); so is a
method, step size or tolerance listed twice in one experiment (it would be counted twice).
"""

from __future__ import annotations

import copy
import math
import pathlib

from .. import engine

CONFIG_DIR = pathlib.Path(__file__).resolve().parent.parent / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "quick.toml"


class ConfigError(ValueError):
    """A study config that cannot be run; the message names the offending key."""


# -- config ------------------------------------------------------------------------------------
def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _str(v):
    return isinstance(v, str), "a string"


def _pos_int(v):
    return isinstance(v, int) and not isinstance(v, bool) and v > 0, "a positive integer"


def _pos_float(v):
    return _is_num(v) and math.isfinite(v) and v > 0, "a positive number"


def _pos_floats(v):
    ok = isinstance(v, list) and len(v) > 0 and all(_pos_float(x)[0] for x in v)
    return ok, "a non-empty list of positive numbers"


def _unit_floats(v):
    ok = isinstance(v, list) and len(v) > 0 and all(_is_num(x) and 0 < x < 1 for x in v)
    return ok, "a non-empty list of numbers in (0, 1)"


def _strs(v):
    return isinstance(v, list) and len(v) > 0 and all(isinstance(x, str) for x in v), "a non-empty list of strings"


def _choice(*options):
    def check(v):
        return v in options, " or ".join(repr(o) for o in options)

    return check


def _at_least(n):
    def check(v):
        return isinstance(v, int) and not isinstance(v, bool) and v >= n, f"an integer >= {n}"

    return check


_REQUIRED = object()
TOP_SCHEMA = {
    "name": (_str, _REQUIRED),
    "description": (_str, ""),
    "max_steps": (_pos_int, 10_000_000),
    "energy_targets": (_unit_floats, [1e-6, 1e-10]),
    "timing_repeats": (_pos_int, 3),
    "reference_fp": (_choice("double", "real128"), "real128"),
    "reference_samples": (_at_least(2), None),
    "experiment": (None, _REQUIRED),
}
EXPERIMENT_SCHEMA = {
    "kind": (_choice("convergence", "long", "longtime"), _REQUIRED),
    "case": (_str, _REQUIRED),
    "methods": (_strs, _REQUIRED),
    "h": (_pos_floats, None),
    "tol": (_pos_floats, None),
    "name": (_str, None),
    "t_end": (_pos_float, None),
    "n_samples": (_at_least(3), 20),
    "t_min": (_pos_float, None),
    "ensemble": (_pos_int, 1),
    "error": (_str, "auto"),
    "per_method": (None, None),
    "chunk": (_pos_float, None),
    "samples_per_decade": (_pos_int, 10),
    "ref_t_end": (_pos_float, None),
    "horizons": (_pos_floats, [1e6, 1e8]),
    "targets": (_unit_floats, [1e-3, 1e-6, 1e-10]),
    "min_batch": (_pos_float, 0.2),
}
LONG_ONLY = ("t_min", "ensemble")
CONVERGENCE_ONLY = ("error",)
#: keys of the long-time work–precision kind only (validation.study.longtime)
LONGTIME_ONLY = ("chunk", "samples_per_decade", "ref_t_end", "horizons", "targets", "min_batch")
#: the keys each kind takes (beyond these, a key of another kind is refused, naming it)
KIND_KEYS = {
    "convergence": set(EXPERIMENT_SCHEMA) - set(LONG_ONLY) - set(LONGTIME_ONLY),
    "long": set(EXPERIMENT_SCHEMA) - set(CONVERGENCE_ONLY) - set(LONGTIME_ONLY),
    "longtime": set(EXPERIMENT_SCHEMA) - {"ensemble", "n_samples"},
}


def _check_table(table, schema, where, source):
    out = {}
    for key in table:
        if key not in schema:
            raise ConfigError(
                f"{source}: unknown key {where}{key!r}; valid keys here: {', '.join(schema)}"
            )
    for key, (check, default) in schema.items():
        if key not in table:
            if default is _REQUIRED:
                raise ConfigError(f"{source}: missing required key {where}{key!r}")
            out[key] = copy.deepcopy(default)
            continue
        value = table[key]
        if check is not None:
            ok, what = check(value)
            if not ok:
                raise ConfigError(f"{source}: key {where}{key!r} must be {what}; got {value!r}")
        out[key] = value
    return out


def parse_config(data: dict, source="<config>") -> dict:
    """Check a study config (a dict as read from TOML) and fill in defaults; raise ConfigError."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a study config is a TOML table; got {type(data).__name__}")
    cfg = _check_table(data, TOP_SCHEMA, "", source)
    exps = cfg["experiment"]
    if not isinstance(exps, list) or not exps or not all(isinstance(e, dict) for e in exps):
        raise ConfigError(f"{source}: key 'experiment' must be one or more [[experiment]] tables; got {exps!r}")
    cfg["experiment"] = []
    for i, e in enumerate(exps):
        where = f"experiment[{i}]."
        ex = _check_table(e, EXPERIMENT_SCHEMA, where, source)
        for key in e:
            if key not in KIND_KEYS[ex["kind"]]:
                valid = ", ".join(k for k in EXPERIMENT_SCHEMA if k in KIND_KEYS[ex["kind"]])
                raise ConfigError(f"{source}: key {where}{key!r} does not apply to kind = {ex['kind']!r} "
                                  f"(its keys: {valid})")
        if ex["name"] is None:
            ex["name"] = f"{ex['case']}:{ex['kind']}"
        # a repeated method or setting would be run once but counted twice (in the fits and tables)
        for key in ("methods", "h", "tol"):
            vals = ex[key] or []
            twice = sorted({str(v) for v in vals if vals.count(v) > 1})
            if twice:
                raise ConfigError(
                    f"{source}: key {where}{key!r} of experiment {ex['name']!r} lists {', '.join(map(repr, twice))} "
                    f"more than once; list each {'method' if key == 'methods' else 'value'} once"
                )
        pm = ex["per_method"] if ex["per_method"] is not None else {}
        if not isinstance(pm, dict):
            raise ConfigError(f"{source}: key {where}'per_method' must be a table method = [settings]; got {pm!r}")
        for m, v in pm.items():
            ok, what = _pos_floats(v)
            if not ok:
                raise ConfigError(f"{source}: key {where}'per_method.{m}' must be {what}; got {v!r}")
            if m not in ex["methods"]:
                raise ConfigError(f"{source}: key {where}'per_method.{m}' names a method not in {where}'methods'")
        ex["per_method"] = {m: [float(x) for x in v] for m, v in pm.items()}
        if ex["h"]:
            ex["h"] = [float(x) for x in ex["h"]]
        if ex["tol"]:
            ex["tol"] = [float(x) for x in ex["tol"]]
        if ex["kind"] == "longtime":
            for key in ("horizons", "targets"):
                ex[key] = [float(x) for x in ex[key]]
        else:  # the other kinds keep the parsed form (and config hash) they had before the longtime kind
            for key in LONGTIME_ONLY:
                del ex[key]
        for key in ("t_end", "t_min", "chunk", "ref_t_end", "min_batch"):
            if ex.get(key) is not None:
                ex[key] = float(ex[key])
        cfg["experiment"].append(ex)
    names = [e["name"] for e in cfg["experiment"]]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f"{source}: experiment names must be unique (set 'name'); repeated: {', '.join(dup)}")
    cfg["energy_targets"] = [float(x) for x in cfg["energy_targets"]]
    return cfg


def load_config(path=None) -> dict:
    """Read and check a TOML study config (default: the quick study)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python < 3.11
        import tomli as tomllib
    path = pathlib.Path(path) if path is not None else DEFAULT_CONFIG
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from None
    return parse_config(data, source=str(path))


def config_hash(cfg: dict) -> str:
    return engine.task_key(cfg)

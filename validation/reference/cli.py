"""``liegauge reference list | build NAME | verify NAME | show NAME``."""

from __future__ import annotations

import sys
import time as _time

from .. import _io
from .. import cases as _cases
from .. import heyoka_models as hm
from .build import build
from .library import DATA_DIR, FP_NAMES, ReferenceError, cache_dir, list_references, show, verify



def add_parser(sub):
    p = sub.add_parser("reference", help="heyoka reference solutions: list | build NAME | verify NAME | show NAME")
    rs = p.add_subparsers(dest="reference_command", metavar="ACTION")
    pl = rs.add_parser("list", help="list the available references and the catalogued cases")
    pl.set_defaults(func=_cli_list)
    pb = rs.add_parser("build", help="integrate a catalogued case with heyoka and store the reference")
    pb.add_argument("name", help=f"case name ({', '.join(_cases.names())})")
    pb.add_argument("--fp", choices=FP_NAMES, default="double", help="floating-point type (default double)")
    pb.add_argument("--out", default=None,
                    help="output file, or a folder to build NAME.FP.h5 in (default: the cache folder); the build "
                    "holds OUT.lock until the file is in place, so a second build of the same file is refused")
    pb.add_argument("--n-samples", type=int, default=None, help="number of dense samples (default: the case's)")
    pb.add_argument("--t-end", type=float, default=None, help="final time (default: the case's)")
    pb.add_argument("--tol", default=None, help="Taylor tolerance (default 1e-16 / 1e-34)")
    pb.add_argument("--form", choices=hm.FORMS, default=None, help="heyoka form (default: Cartesian for ellipsoids)")
    pb.add_argument(
        "--constraint-damping",
        default="auto",
        help="Baumgarte rate of an incompressible model's volume constraint (default auto; 0 = none)",
    )
    pb.set_defaults(func=_cli_build)
    pv = rs.add_parser("verify", help="check hash and re-integrate a short stretch")
    pv.add_argument("name")
    pv.set_defaults(func=_cli_verify)
    ps = rs.add_parser("show", help="print provenance and invariant drifts")
    ps.add_argument("name")
    ps.set_defaults(func=_cli_show)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    return p


def _cli_list(args):
    emb = set(list_references("embedded"))
    cached = set(list_references("cache"))
    print(f"references (embedded: {DATA_DIR}; cache: {cache_dir()}):")
    for n in sorted(emb | cached):
        where = "+".join(w for w, s in (("embedded", emb), ("cache", cached)) if n in s)
        print(f"  {n:45s} {where}")
    print("cases: " + ", ".join(_cases.names()))
    return 0


def _cli_build(args):
    try:
        w0 = _time.perf_counter()
        ref = build(
            args.name,
            fp=args.fp,
            n_samples=args.n_samples,
            out=args.out,
            tol=args.tol,
            t_end=args.t_end,
            form=args.form,
            constraint_damping=args.constraint_damping,
        )
    except (ReferenceError, ValueError, _io.OutputError) as e:
        print(f"liegauge reference build: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, _io.Locked) else 1
    print(f"built {ref.name} in {_time.perf_counter() - w0:.1f} s -> {ref.path}")
    print(ref.summary())
    return 0


def _cli_verify(args):
    try:
        rep = verify(args.name)
    except ReferenceError as e:
        print(f"FAILED: {e}", file=sys.stderr)
        return 1
    print(f"{args.name}: OK " + ", ".join(f"{k} {v:.2e}" for k, v in rep.items()))
    return 0


def _cli_show(args):
    try:
        print(show(args.name))
    except ReferenceError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0

"""The options ``run`` and ``validate`` take for an SSP archive
(:func:`orchestrator.apps.ssp_import.read_ssp`), and the check that they are
given for an archive only."""

from __future__ import annotations

from pathlib import Path

#: option -> read_ssp keyword
_OPTIONS = {
    "step": "step",
    "stop": "stop",
    "scheme": "scheme",
    "parameter_set": "parameter_set",
    "role": "roles",
    "segments": "iso2631",
    "discard_initial": "iso2631",
    "record": "record",
    "coupling_iterations": "coupling_iterations",
}


def add_arguments(p):
    g = p.add_argument_group(
        "SSP archives (SCENARIO.ssp)",
        "override what the archive says or supply what it does not (docs/orchestrator.md)",
    )
    g.add_argument(
        "--step",
        type=float,
        default=None,
        metavar="SECONDS",
        help="communication step [s] (default: the archive's, OSP's baseStepSize, else 0.001)",
    )
    g.add_argument(
        "--stop",
        type=float,
        default=None,
        metavar="SECONDS",
        help="stop time [s] (default: ssd:DefaultExperiment stopTime)",
    )
    g.add_argument("--scheme", default=None, help="gauss-seidel or jacobi (default: the archive's, else gauss-seidel)")
    g.add_argument(
        "--parameter-set",
        default=None,
        metavar="NAME",
        help="the parameter set a component with several applies (by its name)",
    )
    g.add_argument(
        "--role",
        action="append",
        default=[],
        metavar="INSTANCE=ROLE",
        help="a component's role (road, vehicle, occupant, other) where its FMU does not say; repeatable",
    )
    g.add_argument(
        "--segments",
        default=None,
        metavar="LIST",
        help="ISO 2631-1: the occupant's segments evaluated, comma-separated (default: head,thorax,abdomen,pelvis)",
    )
    g.add_argument(
        "--discard-initial", type=float, default=None, metavar="SECONDS", help="ISO 2631-1: start-up not evaluated [s]"
    )
    g.add_argument(
        "--record",
        default=None,
        metavar="LIST",
        help="the variables recorded, comma-separated instance.variable of any type (default: the archive's, else "
        "every output connector)",
    )
    g.add_argument(
        "--coupling-iterations",
        type=int,
        default=None,
        metavar="N",
        help="passes per step at most (default: the archive's, else 1); connections on a loop are iterated",
    )


def is_ssp(name) -> bool:
    return name is not None and Path(str(name)).suffix.lower() == ".ssp"


def options(args, path) -> dict:
    """The :func:`~orchestrator.apps.ssp_import.read_ssp` keywords of the
    options given; for a TOML scenario (``path`` not an archive) an option
    given is a ``ValueError`` naming it and the TOML key that sets it."""
    given = [k for k in _OPTIONS if getattr(args, k, None) not in (None, [])]
    if not is_ssp(path):
        if given:
            flags = ", ".join("--" + k.replace("_", "-") for k in given)
            raise ValueError(
                f"{flags}: for SSP archives (SCENARIO.ssp); a TOML scenario sets these in its [experiment] and "
                "[iso2631] tables"
            )
        return {}
    keys = ("step", "stop", "scheme", "parameter_set", "coupling_iterations")
    out = {k: getattr(args, k) for k in keys if getattr(args, k) is not None}
    if args.record is not None:
        out["record"] = [r.strip() for r in args.record.split(",") if r.strip()]
        bad = [r for r in out["record"] if "." not in r]
        if bad or not out["record"]:
            raise ValueError(f"--record {args.record!r}: expected instance.variable[,instance.variable...]")
    roles = {}
    for item in args.role:
        inst, sep, role = item.partition("=")
        if not sep or not inst or not role:
            raise ValueError(f"--role {item!r}: expected INSTANCE=ROLE, e.g. --role passenger=occupant")
        roles[inst.strip()] = role.strip()
    if roles:
        out["roles"] = roles
    iso = {}
    if args.segments is not None:
        iso["segments"] = [s.strip() for s in args.segments.split(",") if s.strip()]
    if args.discard_initial is not None:
        iso["discard_initial"] = args.discard_initial
    if iso:
        out["iso2631"] = iso
    return out

"""Parameter studies (TOML): a base scenario and the values to vary, as a
full grid, a list of cases or random sampling (Monte-Carlo or Latin
hypercube).

A study::

    [study]
    title = "Head comfort over speed and road class"
    base = "class_c_72kmh"     # a shipped scenario name, or a path relative to this file
    # (or give the whole base scenario inline as a top-level [base] table)

    [study.set]                # changes applied to every case
    "experiment.stop" = 10.0

    [study.grid]               # every combination (the first key varies slowest)
    "road.speed_kmh" = [36, 54, 72, 90]
    "road.road_class" = ["B", "C", "D"]

or a list of cases::

    [[study.cases]]
    "road.speed_kmh" = 72
    "fmus.vehicle.fmu" = "quarter_car"

or random sampling::

    [study.random]
    method = "lhs"             # "lhs" (Latin hypercube, scipy.stats.qmc) or "monte-carlo"
    samples = 20
    seed = 7
    [study.random.parameters]
    "road.speed_kmh" = { uniform = [30.0, 110.0] }
    "road.seed" = { integers = [0, 9999] }           # inclusive
    "road.road_class" = { choice = ["B", "C", "D"] }
    "fmus.occupant.parameters.backrest_angle" = { normal = [24.0, 3.0] }
    "occupant_scale.mass" = { loguniform = [0.8, 1.25] }

    [[study.plots]]            # optional; sensible defaults otherwise
    kind = "line"              # a metric against one varied value
    file = "speed.png"         # optional: a plain file name in --out ending in .png, .svg or .pdf
    x = "road.speed_kmh"
    metric = "head.z.aw"       # a column of cases.csv
    group = "road.road_class"  # optional: one line per value
    [[study.plots]]
    kind = "map"               # a metric over two varied values, with comfort bands
    x = "road.speed_kmh"
    y = "road.road_class"
    metric = "head.z.aw"

Parameters are addressed by dotted paths into the scenario document
(``road.road_class``, ``road.speed_kmh``, ``road.seed``, ``experiment.stop``,
``fmus.<instance>.parameters.<name>``, ``fmus.<instance>.fmu``, ...). The
paths ``occupant_scale.mass``, ``occupant_scale.stiffness`` and
``occupant_scale.damping`` are not scenario keys: they scale every mass
[kg], every stiffness [N/m] or every damping [N.s/m] of the occupant's
parameter set; the scaled set is written where the case runs and handed
to the occupant FMU as its ``parameter_set``.

Every case is applied to the base document and checked with
:func:`orchestrator.apps.scenario.parse`; :func:`validate_file` also checks every
case against the FMUs' model descriptions. All problems are listed at once.

Results: :func:`write_table` writes ``cases.csv`` (one row per case: id,
status, every varied value, every ISO 2631-1 result flattened to
``<signal>.<axis>.<metric>`` columns, error), and :func:`plot_study` the
line and map plots.
"""

from __future__ import annotations

import collections
import copy
import csv
import hashlib
import io
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.apps import scenario as scn
from orchestrator.apps import shipped
from orchestrator.apps.common import PLOT_SUFFIXES
from orchestrator.apps.limits import MAX_STUDY_CASES
from ridecomfort_analysis.outputs import OutputPathError, check_output_name, output_file
from ridecomfort_core.errors import InputFileError
from ridecomfort_core.textfiles import read_toml_file

__all__ = [
    "DISTRIBUTIONS",
    "OCCUPANT_SCALE_KEYS",
    "Case",
    "Study",
    "StudyError",
    "apply_occupant_scale",
    "flatten_results",
    "load",
    "parse",
    "plot_study",
    "table_rows",
    "validate_file",
    "write_table",
]


#: virtual study parameters: scale factors [1] on the occupant parameter set
OCCUPANT_SCALE_KEYS = ("mass", "stiffness", "damping")
#: random distributions and their arguments
DISTRIBUTIONS = {
    "uniform": "[low, high] (floats)",
    "loguniform": "[low, high] (both > 0)",
    "integers": "[low, high] (inclusive integers)",
    "choice": "[value, value, ...]",
    "normal": "[mean, standard deviation]",
}
METHODS = ("lhs", "monte-carlo")

_TOP = {"study", "base"}
_STUDY = {"title", "description", "base", "set", "grid", "cases", "random", "plots", "ensemble"}
_RANDOM = {"method", "samples", "seed", "parameters"}
_PLOT = {"kind", "x", "y", "metric", "group", "title", "bands", "file"}


class StudyError(ValueError):
    """A study is invalid; ``problems`` lists every fault found."""

    def __init__(self, problems, where="study"):
        self.problems = list(problems)
        super().__init__(f"{where} has {len(self.problems)} problem(s):\n  " + "\n  ".join(self.problems))


@dataclass(frozen=True)
class Case:
    """One run of a study.

    ``values`` are the varied values as written in the study (path ->
    value); ``document`` is the base scenario document with every scenario
    path applied; ``derived`` holds the virtual ``occupant_scale.*`` values;
    ``fingerprint`` identifies what is computed (resume recomputes a case
    whose fingerprint changed); ``fmu_refs``: the FMU references of its
    scenario (built-in names or resolved paths), found when it was checked."""

    case_id: str
    index: int
    values: dict
    document: dict = field(repr=False)
    derived: dict
    fingerprint: str
    fmu_refs: tuple = field(default=(), compare=False)


@dataclass
class Study:
    path: Path | None
    title: str
    description: str
    base_path: Path | None  # file the base came from (relative FMU paths resolve from it)
    base: dict = field(repr=False)  # base scenario document (with [study.set] applied)
    mode: str = "grid"  # grid | cases | random
    parameters: list = field(default_factory=list)  # varied paths, in order
    cases: list = field(default_factory=list)
    plots: list = field(default_factory=list)
    raw: dict = field(repr=False, default_factory=dict)
    #: ``[study.ensemble]``: ``manifest``, ``occupant``, ``members`` (paths), ``key`` (the varied
    #: ``fmus.<occupant>.parameters.parameter_set``); None without one
    ensemble: dict | None = None

    @property
    def scenario_path(self):
        """The path relative scenario references resolve from."""
        return self.base_path if self.base_path is not None else self.path


# --- helpers -------------------------------------------------------------------------------------


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _canon(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def resolve_base(name, study_path):
    """A path relative to the study file (or the working directory), or a
    shipped scenario name."""
    rel = Path(study_path).parent if study_path is not None else None
    return shipped.scenario(name, relative_to=rel).resolve()


def _check_path(path, base: dict):
    """Problem with a dotted path against the base document, or None."""
    if not isinstance(path, str) or not path or any(not k for k in path.split(".")):
        return f"{path!r} is not a dotted path such as 'road.speed_kmh'"
    keys = path.split(".")
    if keys[0] == "occupant_scale":
        if len(keys) != 2 or keys[1] not in OCCUPANT_SCALE_KEYS:
            return (
                f"{path!r}: occupant_scale takes one of {', '.join('occupant_scale.' + k for k in OCCUPANT_SCALE_KEYS)}"
            )
        return None
    top = scn._TOP
    if keys[0] not in top:
        return (
            f"{path!r}: {keys[0]!r} is not a scenario key; valid first keys: "
            f"{', '.join(sorted(top | {'occupant_scale'}))}"
        )
    if keys[0] == "fmus":
        fmus = base.get("fmus") if isinstance(base.get("fmus"), dict) else {}
        if len(keys) < 3:
            return f"{path!r}: address a key of an FMU, e.g. 'fmus.<instance>.parameters.<name>'"
        if keys[1] not in fmus:
            return (
                f"{path!r}: the base scenario has no FMU instance {keys[1]!r}; instances: {', '.join(fmus) or 'none'}"
            )
        if keys[2] not in scn._FMU:
            return f"{path!r}: {keys[2]!r} is not a key of an FMU entry; valid: {', '.join(sorted(scn._FMU))}"
        if keys[2] == "parameters" and len(keys) != 4:
            return f"{path!r}: name one parameter, 'fmus.{keys[1]}.parameters.<name>'"
    node = base
    for i, k in enumerate(keys[:-1]):
        if not isinstance(node, dict):
            return f"{path!r}: {'.'.join(keys[:i])} is a value, not a table"
        node = node.get(k, {})
    if not isinstance(node, dict):
        return f"{path!r}: {'.'.join(keys[:-1])} is a value, not a table"
    return None


def set_path(doc: dict, path: str, value):
    """Set ``doc[a][b][c] = value`` for ``path = "a.b.c"``, creating tables."""
    keys = path.split(".")
    node = doc
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value


def _is_value(v):
    return isinstance(v, (str, bool, int, float)) and (not isinstance(v, float) or math.isfinite(v))


# --- random sampling ----------------------------------------------------------------------------


def _check_distribution(path, spec):
    P = []
    if not isinstance(spec, dict) or len(spec) != 1:
        return [
            (
                f"study.random.parameters.{path!r} must be one distribution, e.g. {{ uniform = [low, high] }}; "
                f"valid: {', '.join(f'{k} = {v}' for k, v in DISTRIBUTIONS.items())}"
            )
        ]
    ((kind, args),) = spec.items()
    where = f"study.random.parameters.{path!r}"
    if kind not in DISTRIBUTIONS:
        return [f"{where}: unknown distribution {kind!r}; valid: {', '.join(DISTRIBUTIONS)}"]
    if not isinstance(args, list):
        return [f"{where}: {kind} takes {DISTRIBUTIONS[kind]}, got {args!r}"]
    if kind == "choice":
        if not args or not all(_is_value(a) for a in args):
            P.append(f"{where}: choice takes a non-empty list of values, got {args!r}")
        return P
    if len(args) != 2 or not all(_num(a) for a in args):
        return [f"{where}: {kind} takes {DISTRIBUTIONS[kind]}, got {args!r}"]
    a, b = args
    if kind in ("uniform", "loguniform") and not a < b:
        P.append(f"{where}: {kind} needs low < high, got {args!r}")
    if kind == "loguniform" and a <= 0:
        P.append(f"{where}: loguniform needs low > 0, got {args!r}")
    if kind == "integers" and (not all(isinstance(x, int) for x in args) or a > b):
        P.append(f"{where}: integers takes [low, high] integers with low <= high, got {args!r}")
    if kind == "normal" and not b > 0:
        P.append(f"{where}: normal needs a standard deviation > 0, got {args!r}")
    return P


def _map_unit(kind, args, u):
    """A value of the distribution at the probability ``u`` in [0, 1)."""
    if kind == "uniform":
        return float(args[0] + u * (args[1] - args[0]))
    if kind == "loguniform":
        la, lb = math.log(args[0]), math.log(args[1])
        return float(math.exp(la + u * (lb - la)))
    if kind == "integers":
        lo, hi = args
        return int(min(hi, lo + math.floor(u * (hi - lo + 1))))
    if kind == "choice":
        return args[min(len(args) - 1, int(math.floor(u * len(args))))]
    if kind == "normal":
        from scipy.stats import norm

        return float(norm.ppf(min(max(u, 1e-12), 1 - 1e-12), loc=args[0], scale=args[1]))
    raise ValueError(kind)  # pragma: no cover - checked before


def sample_unit(method: str, n: int, d: int, seed: int):
    """``n`` points in the unit cube [0, 1)^d: Latin hypercube
    (``scipy.stats.qmc.LatinHypercube``: each of the n equal strata of every
    dimension holds exactly one point) or plain Monte-Carlo
    (``numpy.random.default_rng``)."""
    import numpy as np

    if method == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=d, seed=np.random.default_rng(seed)).random(n)
    return np.random.default_rng(seed).random((n, d))


# --- parsing -------------------------------------------------------------------------------------


def _parse_plots(plots, parameters, P):
    out = []
    if plots is None:
        return out
    if not isinstance(plots, list):
        P.append("study.plots must be a list of [[study.plots]] tables")
        return out
    for i, p in enumerate(plots):
        where = f"study.plots[{i}]"
        if not isinstance(p, dict):
            P.append(f"{where} must be a table")
            continue
        for k in sorted(set(p) - _PLOT):
            P.append(f"{where}: unknown key {k!r}; valid: {', '.join(sorted(_PLOT))}")
        kind = p.get("kind", "line")
        if kind not in ("line", "map"):
            P.append(f"{where}.kind must be 'line' or 'map', got {kind!r}")
            continue
        need = ("x", "metric") if kind == "line" else ("x", "y", "metric")
        for k in need:
            if not isinstance(p.get(k), str):
                P.append(f"{where}.{k} is missing (a {'column of cases.csv' if k == 'metric' else 'varied path'})")
        for k in ("x", "y", "group"):
            v = p.get(k)
            if isinstance(v, str) and v not in parameters:
                P.append(f"{where}.{k} = {v!r} is not a varied parameter; varied: {', '.join(parameters) or 'none'}")
        if "file" in p:
            try:
                check_output_name(p["file"], f"{where}.file", PLOT_SUFFIXES)
            except OutputPathError as exc:
                P.append(str(exc))
        out.append({"kind": kind, **p})
    return out


def _expand(mode, st, base, P):
    """``(parameters, rows)`` of one way of varying; problems go to ``P``."""
    rows = []  # list of {path: value}
    parameters = []
    if mode == "grid":
        g = st["grid"]
        if not isinstance(g, dict) or not g:
            P.append('study.grid must be a table of "dotted.path" = [values]')
        else:
            lengths = [len(v) if isinstance(v, list) else 1 for v in g.values()]
            size = math.prod(lengths)
            if size > MAX_STUDY_CASES:  # before any per-axis work: the count is known from the lengths alone
                P.append(
                    f"study.grid: {' x '.join(map(str, lengths))} = {size} cases, more than the "
                    f"{MAX_STUDY_CASES} allowed (MAX_STUDY_CASES); vary fewer values or sample at random"
                )
                return [str(k) for k in g], []
            axes = []
            for k, vals in g.items():
                prob = _check_path(k, base)
                if prob:
                    P.append(f"study.grid: {prob}")
                if not isinstance(vals, list) or not vals:
                    P.append(f"study.grid.{k!r} must be a non-empty list of values, got {vals!r}")
                    continue
                bad = [v for v in vals if not _is_value(v)]
                if bad:
                    P.append(f"study.grid.{k!r}: values must be numbers, strings or booleans, got {bad!r}")
                counts = collections.Counter(_canon(v) for v in vals)  # linear in the values, not quadratic
                dup = sorted(c for c, n in counts.items() if n > 1)
                if dup:
                    P.append(f"study.grid.{k!r}: repeated value(s) {', '.join(dup)}")
                axes.append((k, vals))
            parameters = [k for k, _ in axes]
            rows = [dict(zip(parameters, combo)) for combo in itertools.product(*[v for _, v in axes])]
    elif mode == "cases":
        cl = st["cases"]
        if not isinstance(cl, list) or not cl:
            P.append("study.cases must be a non-empty list of [[study.cases]] tables")
        elif len(cl) > MAX_STUDY_CASES:
            P.append(f"study.cases lists {len(cl)} cases, more than the {MAX_STUDY_CASES} allowed (MAX_STUDY_CASES)")
        else:
            for i, c in enumerate(cl):
                if not isinstance(c, dict):
                    P.append(f'study.cases[{i}] must be a table of "dotted.path" = value')
                    continue
                for k, v in c.items():
                    if k not in parameters:
                        prob = _check_path(k, base)
                        if prob:
                            P.append(f"study.cases[{i}]: {prob}")
                        parameters.append(k)
                    if not _is_value(v):
                        P.append(f"study.cases[{i}].{k!r}: a value must be a number, string or boolean, got {v!r}")
                rows.append(dict(c))
            seen = {}
            for i, r in enumerate(rows):
                key = _canon(r)
                if key in seen:
                    P.append(f"study.cases[{i}] repeats study.cases[{seen[key]}]")
                seen.setdefault(key, i)
    elif mode == "random":
        r = st["random"]
        if not isinstance(r, dict):
            P.append("study.random must be a table: method, samples, seed, [study.random.parameters]")
            r = {}
        for k in sorted(set(r) - _RANDOM):
            P.append(f"study.random: unknown key {k!r}; valid: {', '.join(sorted(_RANDOM))}")
        method = r.get("method", "lhs")
        if method not in METHODS:
            P.append(f"study.random.method must be one of {', '.join(METHODS)}, got {method!r}")
        n = r.get("samples")
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            P.append(f"study.random.samples must be a positive integer, got {n!r}")
        elif n > MAX_STUDY_CASES:
            P.append(f"study.random.samples = {n} is more than the {MAX_STUDY_CASES} cases allowed (MAX_STUDY_CASES)")
        seed = r.get("seed")
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            P.append(f"study.random.seed must be a non-negative integer (sampling is reproducible), got {seed!r}")
        dists = r.get("parameters")
        if not isinstance(dists, dict) or not dists:
            P.append('study.random.parameters must be a table of "dotted.path" = { distribution = [...] }')
            dists = {}
        ok = True
        for k, spec in dists.items():
            prob = _check_path(k, base)
            if prob:
                P.append(f"study.random: {prob}")
            probs = _check_distribution(k, spec)
            P += probs
            ok = ok and not probs and not prob
        parameters = list(dists)
        n_ok = isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= MAX_STUDY_CASES
        seed_ok = isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0
        if ok and dists and method in METHODS and n_ok and seed_ok:
            U = sample_unit(method, n, len(dists), seed)
            specs = [next(iter(s.items())) for s in dists.values()]
            rows = [
                {k: _map_unit(kind, args, float(U[i, j])) for j, (k, (kind, args)) in enumerate(zip(dists, specs))}
                for i in range(n)
            ]

    return parameters, rows


def parse(doc: dict, path=None) -> Study:
    """Check a study document and expand it into its cases; raises
    :class:`StudyError` listing every problem (including every case's
    scenario problems)."""
    P = []
    where = str(path) if path else "study"
    if not isinstance(doc, dict) or not isinstance(doc.get("study"), dict):
        raise StudyError(["expected a [study] table"], where)
    for k in sorted(set(doc) - _TOP):
        P.append(
            f"unknown top-level key {k!r}; valid: {', '.join(sorted(_TOP))} "
            "(the scenario itself goes in [base] or in study.base)"
        )
    st = doc["study"]
    for k in sorted(set(st) - _STUDY):
        P.append(f"study: unknown key {k!r}; valid: {', '.join(sorted(_STUDY))}")

    # base scenario
    base_path = None
    base = None
    if "base" in st and "base" in doc:
        P.append("give the base scenario either as study.base (a file) or as a [base] table, not both")
    elif isinstance(doc.get("base"), dict):
        base = copy.deepcopy(doc["base"])
    elif "base" in st:
        if not isinstance(st["base"], str):
            P.append(f"study.base must be a scenario path or shipped name, got {st['base']!r}")
        else:
            try:
                base_path = resolve_base(st["base"], path)
                base = read_toml_file(base_path, "base scenario")
            except (FileNotFoundError, InputFileError) as exc:
                P.append(f"study.base: {exc}")
    else:
        P.append("no base scenario: set study.base = 'scenario.toml' (or a shipped name) or give a [base] table")
    if base is None:
        raise StudyError(P, where)
    scen_path = base_path if base_path is not None else (Path(path) if path else None)

    # fixed changes
    sets = st.get("set", {})
    if not isinstance(sets, dict):
        P.append('study.set must be a table of "dotted.path" = value')
        sets = {}
    fixed_derived = {}
    for k, v in sets.items():
        prob = _check_path(k, base)
        if prob:
            P.append(f"study.set: {prob}")
        elif k.startswith("occupant_scale."):
            fixed_derived[k] = v
        else:
            set_path(base, k, v)
    try:
        scn.parse(copy.deepcopy(base), scen_path)
    except scn.ScenarioError as exc:
        P += [f"base scenario{' (after study.set)' if sets else ''}: {p}" for p in exc.problems]
        raise StudyError(P, where) from None

    # an ensemble of occupant parameter sets: every case once per member ([study.ensemble], or an occupant's
    # ensemble = ... in the base scenario, taken out of the base: each case sets the member as parameter_set)
    named = scn.ensemble_of(scn.parse(copy.deepcopy(base), scen_path))
    if named is not None and "ensemble" in st:
        P.append(
            f"study.ensemble: the base scenario names an ensemble too (fmus.{named[0]}.ensemble); give the "
            "ensemble in one place"
        )
    if named is not None:
        del base["fmus"][named[0]]["ensemble"]
        ensemble = _parse_ensemble({"manifest": named[1], "occupant": named[0]}, base, scen_path, None, P)
    else:
        ensemble = _parse_ensemble(st.get("ensemble"), base, scen_path, path, P) if "ensemble" in st else None

    # the values to vary
    modes = [m for m in ("grid", "cases", "random") if m in st]
    if ensemble is not None and not modes:
        modes = []
    elif len(modes) != 1:
        P.append(
            "a study needs exactly one of [study.grid], [[study.cases]] or [study.random]"
            + (f"; got {', '.join(modes)}" if modes else "")
        )
    mode = modes[0] if modes else None
    if mode is None and ensemble is not None:
        mode = "ensemble"
    parameters, rows = [], []
    for i, m in enumerate(modes):
        pr = _expand(m, st, base, P)
        if i == 0:
            parameters, rows = pr
    if ensemble is not None:
        if not modes:
            rows = [{}]
        if ensemble["key"] in parameters:
            P.append(f"study.ensemble varies {ensemble['key']}; the cases must not set it too")
        rows = [{**row, ensemble["key"]: m} for row in rows for m in ensemble["members"]]
        parameters = [*parameters, ensemble["key"]]
        if len(rows) > MAX_STUDY_CASES:
            P.append(
                f"cases x ensemble members = {len(rows)}, more than the {MAX_STUDY_CASES} allowed (MAX_STUDY_CASES)"
            )
    fixed_paths = [k for k in sets if k in parameters]
    if fixed_paths:
        P.append(f"study.set and the varied parameters both set {', '.join(fixed_paths)}")
    if any(k.startswith("occupant_scale.") for k in list(parameters) + list(fixed_derived)):
        b = scn.parse(copy.deepcopy(base), scen_path)
        if not b.role("occupant"):
            P.append("occupant_scale.* needs an FMU with role 'occupant' in the base scenario")
    for k, v in fixed_derived.items():
        if not _num(v) or v <= 0:
            P.append(f"study.set.{k!r} must be a positive scale factor, got {v!r}")

    # every case applied to the base and checked as a scenario
    width = max(4, len(str(max(len(rows) - 1, 0))))
    cases = []
    case_problems = {}
    kinds = {}  # one parsed case per kind of result table (what is evaluated and recorded): plot metrics
    for i, row in enumerate(rows):
        cid = f"c{i:0{width}d}"
        d = copy.deepcopy(base)
        derived = dict(fixed_derived)
        for k, v in row.items():
            if k.startswith("occupant_scale."):
                derived[k] = v
                if not _num(v) or v <= 0:
                    case_problems.setdefault(f"{k} must be a positive scale factor, got {v!r}", []).append(cid)
            elif _check_path(k, base) is None:
                set_path(d, k, v)
        refs = ()
        try:
            sc = scn.parse(copy.deepcopy(d), scen_path)
        except scn.ScenarioError as exc:
            for p in exc.problems:
                case_problems.setdefault(p, []).append(cid)
        else:
            refs = tuple(sorted({e.fmu for e in sc.fmus.values()}))
            roles = {n: (e.role, e.fmu, e.seat_point) for n, e in sc.fmus.items()}
            kinds.setdefault(_canon([sc.iso2631, sc.record, roles, sc.step, sc.record_every]), sc)
        fp = hashlib.sha256(_canon({"document": d, "derived": derived}).encode()).hexdigest()[:16]
        cases.append(Case(cid, i, dict(row), d, derived, fp, refs))
    for p, ids in case_problems.items():
        shown = ", ".join(ids[:5]) + (f" and {len(ids) - 5} more" if len(ids) > 5 else "")
        P.append(f"case {shown}: {p}")

    plots = _parse_plots(st.get("plots"), parameters, P)
    if plots and not P:
        P += plot_metric_problems(plots, list(kinds.values()))
    title = st.get("title", Path(path).stem if path else "study")
    if not isinstance(title, str):
        P.append(f"study.title must be a string, got {title!r}")
    if P:
        raise StudyError(P, where)
    return Study(
        path=Path(path) if path else None,
        title=str(title),
        description=str(st.get("description", "")),
        base_path=base_path,
        base=base,
        mode=mode,
        parameters=parameters,
        cases=cases,
        plots=plots,
        raw=doc,
        ensemble=ensemble,
    )


#: the length of the synthetic record :func:`case_columns` evaluates, after the discarded start-up [s]
_SYNTHETIC_RECORD_S = 4.0
#: at most this many kinds of case (different evaluations or records) are evaluated for the plot check
_MAX_KINDS_CHECKED = 8


def case_columns(sc: scn.Scenario) -> set | None:
    """The result columns ``cases.csv`` gets for a case of scenario ``sc``
    (ISO 2631-1, seats, several occupants): the columns :func:`table_rows`
    takes from the record :func:`orchestrator.apps.run.case_evaluation` makes of
    a synthetic result (every variable the case records, independent noise
    over the discarded start-up plus :data:`_SYNTHETIC_RECORD_S` at its
    recording interval). ``None`` when that cannot be evaluated here (the
    check is then left to the run)."""
    import numpy as np

    from orchestrator.apps.run import case_evaluation
    from orchestrator.engine.master import Result

    h = sc.step * sc.record_every
    t = sc.start + h * np.arange(int(round((sc.iso2631["discard_initial"] + _SYNTHETIC_RECORD_S) / h)) + 1)
    rng = np.random.default_rng(0)
    columns = {name: 0.1 * rng.standard_normal(t.size) for name in sc.record}
    res = Result(time=t, columns=columns, units={}, complete=True, steps=t.size - 1, wall_time=0.0)
    try:
        rec = case_evaluation(sc, res)
    except Exception:  # noqa: BLE001 - what the run itself would report; no refusal on a guess
        return None
    return set(_iso_columns(rec)) | set(_occupant_columns(rec)) | set(_seat_columns(rec))


def plot_metric_problems(plots: list, scenarios: list) -> list:
    """One problem per plot whose ``metric`` is a column no case of the study
    gets (it was left out of the plots without a word), with the nearest
    column names; ``scenarios``: one case of each kind of result table. Not
    checked where a kind cannot be evaluated here (:func:`case_columns`)."""
    import difflib

    known = set()
    for sc in scenarios[:_MAX_KINDS_CHECKED]:
        cols = case_columns(sc)
        if cols is None:
            return []
        known |= cols
    if not known or len(scenarios) > _MAX_KINDS_CHECKED:
        return []
    out = []
    for i, p in enumerate(plots):
        metric = p.get("metric")
        if isinstance(metric, str) and metric not in known:
            near = difflib.get_close_matches(metric, sorted(known), n=4, cutoff=0.6)
            aw = sorted(c for c in known if c.endswith(".aw"))[:4]
            out.append(
                f"study.plots[{i}].metric = {metric!r} is not a column of cases.csv"
                + (f"; did you mean {', '.join(near)}?" if near else f"; e.g. {', '.join(aw)}")
                + " (columns: <signal>.<axis>.<result> for each evaluated signal, cases.csv of a run lists them)"
            )
    return out


def _parse_ensemble(spec, base, scen_path, path, P) -> dict | None:
    """``[study.ensemble]``: ``manifest`` (a shipped ensemble's name, or a
    manifest.json or its folder, relative to the study file) and
    ``occupant`` (the instance; default the base scenario's one occupant)."""
    from ridecomfort_analysis.ensembles import EnsembleError, load_ensemble, resolve_ensemble

    if not isinstance(spec, dict) or not isinstance(spec.get("manifest"), str) or set(spec) - {"manifest", "occupant"}:
        P.append(
            "study.ensemble must be a table with manifest = 'path/to/manifest.json' and optionally occupant = NAME"
        )
        return None
    try:
        m = resolve_ensemble(spec["manifest"], relative_to=Path(path).parent if path is not None else None)
        man, members = load_ensemble(m)
    except EnsembleError as exc:
        P.append(f"study.ensemble: {exc}")
        return None
    occ = scn.parse(copy.deepcopy(base), scen_path).role("occupant")
    name = spec.get("occupant")
    if name is None and len(occ) != 1:
        P.append(
            f"study.ensemble: the base scenario has {len(occ)} occupants ({', '.join(occ)}); name one: occupant = NAME"
        )
        return None
    if name is not None and name not in occ:
        P.append(
            f"study.ensemble.occupant = {name!r} is not an occupant of the base scenario; occupants: {', '.join(occ)}"
        )
        return None
    name = name or occ[0]
    return {
        "manifest": str(m),
        "occupant": name,
        "members": [str(x) for x in members],
        "key": f"fmus.{name}.parameters.parameter_set",
        "method": man.get("method", ""),
        "of": man.get("of"),
    }


def load(path) -> Study:
    from orchestrator.apps.common import read_toml

    path = Path(path)
    return parse(read_toml(path, StudyError, "study file"), path)


def case_scenario(study: Study, case: Case) -> scn.Scenario:
    """The case's scenario (virtual occupant scales not applied)."""
    return scn.parse(copy.deepcopy(case.document), study.scenario_path)


def validate_file(path, fmus: bool = True, warnings=None) -> list:
    """Every problem with a study: its own structure, every case as a
    scenario and, with ``fmus``, every case against the FMUs' model
    descriptions (built-in FMUs are built if missing). Empty if valid."""
    try:
        st = load(path)
    except StudyError as exc:
        return exc.problems
    except FileNotFoundError as exc:
        return [str(exc)]
    if not fmus:
        return []
    from orchestrator.apps.run import resolve_fmus

    problems = {}
    seen_warnings = {}
    resolved = {}
    for case in st.cases:
        sc = case_scenario(st, case)
        key = _canon({n: e.fmu for n, e in sc.fmus.items()})
        if key not in resolved:
            try:
                resolved[key] = resolve_fmus(sc)
            except Exception as exc:  # noqa: BLE001 - a build failure is a problem to list
                return [f"cannot build the FMUs of case {case.case_id}: {exc}"]
        case_warnings = []
        for p in scn.validate(sc, resolved[key], warnings=case_warnings):
            problems.setdefault(p, []).append(case.case_id)
        for w in case_warnings:
            seen_warnings.setdefault(w, []).append(case.case_id)
    out = []
    for p, ids in problems.items():
        shown = ", ".join(ids[:5]) + (f" and {len(ids) - 5} more" if len(ids) > 5 else "")
        out.append(f"case {shown}: {p}")
    if warnings is not None:
        for w, ids in seen_warnings.items():
            shown = ", ".join(ids[:5]) + (f" and {len(ids) - 5} more" if len(ids) > 5 else "")
            warnings.append(f"case {shown}: {w}")
    return out


# --- occupant parameter scaling (runs where the case runs) --------------------------------------


def occupant_scale_factors(derived: dict) -> dict:
    """``{mass|stiffness|damping: factor}`` of a case's derived
    ``occupant_scale.*`` values; empty when every factor is 1 (nothing to
    scale, no parameter set written)."""
    factors = {k.split(".", 1)[1]: float(v) for k, v in derived.items() if k.startswith("occupant_scale.")}
    return {} if all(v == 1.0 for v in factors.values()) else factors


def apply_occupant_scale(sc: scn.Scenario, derived: dict, folder) -> Path | None:
    """Write the occupant parameter set scaled by ``derived``
    (``occupant_scale.mass|stiffness|damping`` -> factor [1]) into
    ``folder`` and point the occupant FMU's ``parameter_set`` at it.
    Returns the file written, or None when there is nothing to scale."""
    factors = occupant_scale_factors(derived)
    if not factors:
        return None
    from ridecomfort_analysis.atomic import atomic_write_text
    from ridecomfort_analysis.params import resolve
    from ridecomfort_core.occupant import parameters_from_mapping, parameters_to_toml

    occ = sc.role("occupant")[0]
    entry = sc.fmus[occ]
    src = entry.parameters.get("parameter_set")
    if (
        isinstance(src, str)
        and sc.path is not None
        and not Path(src).is_absolute()
        and (sc.path.parent / src).is_file()
    ):
        src = str(sc.path.parent / src)
    data = read_toml_file(resolve(src or None), "parameter set")
    sm, sk, sc_ = factors.get("mass", 1.0), factors.get("stiffness", 1.0), factors.get("damping", 1.0)
    data = copy.deepcopy(data)
    data["masses"] = {g: m * sm for g, m in data["masses"].items()}
    for g, t in data["connections"].items():
        data["connections"][g] = {f: v * (sk if f.startswith("k") else sc_) for f, v in t.items()}
    data.pop("total_mass_kg", None)
    data.pop("fit", None)
    label = ", ".join(f"{k} x{v:g}" for k, v in sorted(factors.items()))
    data["name"] = f"{data.get('name', 'set')} scaled ({label})"
    data["source"] = f"{data.get('source', '')} -- scaled by a parameter study: {label}"
    params, _ = parameters_from_mapping(data, where=f"occupant parameter set scaled by {label}")
    h = hashlib.sha256(_canon(data).encode()).hexdigest()[:12]
    out = Path(folder) / f"occupant_scaled_{h}.toml"
    text = parameters_to_toml(params, description=f"scaled by a parameter study: {label}")
    if not out.is_file() or out.read_text(encoding="utf-8") != text:  # a shared folder: what it holds is checked
        atomic_write_text(out, text)
    entry.parameters["parameter_set"] = str(out)
    # the scaled occupant's weight on its seat point (static tyre loads), unless the scenario gives it
    scn.apply_static_masses(sc.fmus, sc.path, scn._given_parameters((sc.raw or {}).get("fmus")))
    return out


# --- results table ------------------------------------------------------------------------------


def _scalar(v):
    return v is None or isinstance(v, (str, bool, int, float))


def flatten_results(iso, prefix="") -> dict:
    """ISO 2631-1 results (nested dicts) as flat ``a.b.c`` -> scalar;
    lists of scalars are joined with ``;``; other lists are left out."""
    out = {}
    if isinstance(iso, dict):
        for k, v in iso.items():
            out.update(flatten_results(v, f"{prefix}{k}."))
    elif isinstance(iso, (list, tuple)):
        if all(_scalar(x) for x in iso):
            out[prefix[:-1]] = ";".join(str(x) for x in iso)
    elif _scalar(iso):
        out[prefix[:-1]] = iso
    return out


#: parts of a per-signal ISO 2631-1 result left out of the table: spectra, settings and
#: metadata that are the same for every case (they stay in each case's JSON record)
_SKIP_SUBTREES = {"settings", "one_third_octave", "fdp_1985", "signals", "digital_filter", "units"}
_SKIP_LEAVES = {
    "edition",
    "fs_hz",
    "location",
    "axis",
    "weighting",
    "unit",
    "lower",
    "upper",
    "samples",
    "tau_s",
    "discard_s",
    "duration_s",
    "measured_duration_s",
    "exposure_hours",
    "comfort_note",
    "note",
    "k",
    "k_comfort",
    "k_health",
    "A8_action",
    "A8_limit",
    "VDV_action",
    "VDV_limit",
    "source",
    "label",
    "method",
}


def _table_leaves(node, prefix, out):
    for k, v in node.items():
        if isinstance(v, dict):
            if k not in _SKIP_SUBTREES:
                _table_leaves(v, f"{prefix}{k}.", out)
        elif k in _SKIP_LEAVES or v is None:
            continue
        elif isinstance(v, (list, tuple)):
            if all(isinstance(x, str) for x in v):  # comfort reactions, warnings
                out[prefix + k] = ";".join(v)
        elif isinstance(v, str):
            if len(v) <= 120:
                out[prefix + k] = v
        elif _scalar(v):
            out[prefix + k] = v


def _occupant_columns(record) -> dict:
    """Table columns of each of several occupants (``occupants`` of the
    record: a scenario with two or more): its ISO 2631-1 columns as in
    :func:`_iso_columns`, prefixed ``occupants.<name>.``
    (``occupants.rear_passenger.head.z.aw`` ...); none with one occupant."""
    out = {}
    for name, entry in (record.get("occupants") or {}).items():
        if isinstance(entry, dict):
            out.update({f"occupants.{name}.{k}": v for k, v in _iso_columns(entry).items()})
    return out


def _iso_columns(record) -> dict:
    """Table columns of a case's ISO 2631-1 result: every scalar result of
    every signal (``head.z.aw``, ``head.z.vdv``, ``head.z.comfort``,
    ``head.z.health.eq_B1.zone`` ...) and of every point's axis combination
    (``head.a_v_comfort`` ...); with several occupants the first one's (each
    one's: :func:`_occupant_columns`)."""
    iso = record.get("iso2631") or {}
    if not isinstance(iso, dict):
        return {}
    out = {}
    if isinstance(iso.get("signals"), dict):
        for group in ("signals", "points"):
            for name, res in (iso.get(group) or {}).items():
                if isinstance(res, dict):
                    _table_leaves(res, f"{name}.", out)
        return out
    _table_leaves(iso, "", out)  # another layout: every short scalar
    return out


def _seat_columns(record) -> dict:
    """Table columns of a case's seat results (``seats`` of the record, as in
    summary.json): ``seats.<seat>.seat_rms_percent``,
    ``seats.<seat>.seat_vdv_percent``,
    ``seats.<seat>.transmissibility_model_peak.frequency_hz`` ... (``seats.``:
    apart from the ISO 2631-1 columns of the seat surface, ``seat.z.aw`` ...)."""
    out = {}
    for name, res in (record.get("seats") or {}).items():
        if isinstance(res, dict):
            _table_leaves(res, f"seats.{name}.", out)
    return out


def _iso_units(record) -> dict:
    """``column -> unit`` from the ``units`` table of each signal result."""
    iso = record.get("iso2631") or {}
    out = {}
    for name, res in (iso.get("signals") or {}).items() if isinstance(iso, dict) else ():
        if isinstance(res, dict) and isinstance(res.get("units"), dict):
            for k, u in res["units"].items():
                out[f"{name}.{k}"] = u
                if k == "aw":
                    for kk in (
                        "comfort_value",
                        "health.aw_health",
                        "health.eq_B1.value",
                        "health.eq_B2.value",
                        "health.directive_2002_44_ec.A8",
                        "rms_unweighted",
                        "mean_unweighted",
                    ):
                        out[f"{name}.{kk}"] = u
                if k == "vdv":
                    for kk in ("health.vdv.value", "health.vdv.measured", "health.directive_2002_44_ec.VDV"):
                        out[f"{name}.{kk}"] = u
    for name in (iso.get("points") or {}) if isinstance(iso, dict) else ():
        for kk in (
            "a_v_comfort",
            "a_v_health",
            "health.a_v_health",
            "health.aw_health",
            "health.eq_B1.value",
            "health.eq_B2.value",
            "health.directive_2002_44_ec.A8",
        ):
            out[f"{name}.{kk}"] = "m/s2"
        for kk in (
            "health.vdv.value",
            "health.vdv.measured",
            "health.vdv_total_health",
            "health.directive_2002_44_ec.VDV",
        ):
            out[f"{name}.{kk}"] = "m/s1.75"
    return out


def table_rows(study: Study, records: dict) -> tuple:
    """``(columns, rows)`` of the results table: ``case_id``, ``status``,
    every varied path, every ISO 2631-1 result, ``error``. ``records`` maps
    case id -> case record (as written to ``cases/<id>.json``). Missing
    cases are listed with status ``pending``."""
    rows = []
    metric_cols = []
    for case in study.cases:
        rec = records.get(case.case_id)
        row = {"case_id": case.case_id, "status": rec["status"] if rec else "pending"}
        row.update({p: case.values.get(p) for p in study.parameters})
        if rec:
            for k, v in {**_iso_columns(rec), **_occupant_columns(rec), **_seat_columns(rec)}.items():
                if k not in metric_cols:
                    metric_cols.append(k)
                row[k] = v
        row["error"] = (rec or {}).get("error") or ""
        rows.append(row)
    cols = ["case_id", "status", *study.parameters, *metric_cols, "error"]
    return cols, rows


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_table(study: Study, records: dict, out_dir) -> Path:
    """Write ``cases.csv`` atomically (and the units of its ISO 2631-1
    columns to ``cases_units.json``); returns its path."""
    from ridecomfort_analysis.atomic import atomic_write_text

    cols, rows = table_rows(study, records)
    units = {}
    for rec in records.values():
        units.update(_iso_units(rec))
        for name, entry in (rec.get("occupants") or {}).items():
            if isinstance(entry, dict):
                units.update({f"occupants.{name}.{k}": u for k, u in _iso_units(entry).items()})
    atomic_write_text(
        Path(out_dir) / "cases_units.json", json.dumps({c: units[c] for c in cols if c in units}, indent=1)
    )
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_fmt(r.get(c)) for c in cols])
    return atomic_write_text(Path(out_dir) / "cases.csv", buf.getvalue())


def read_table(path) -> tuple:
    """``(columns, rows)`` from a ``cases.csv`` (values as strings)."""
    with open(path, newline="") as fh:
        r = csv.reader(fh)
        cols = next(r)
        return cols, [dict(zip(cols, row)) for row in r]


# --- plots --------------------------------------------------------------------------------------


def comfort_bands():
    """ISO 2631-1:1997 Annex C comfort reactions: ``[(lower, upper, label)]``
    [m/s2] (:func:`ridecomfort_analysis.iso2631.comfort_table`; the ranges overlap as
    in the standard; ``upper`` is inf for the last)."""
    from ridecomfort_analysis.iso2631 import comfort_table  # here: a sweep's driver need not import scipy.signal

    return list(comfort_table())


def default_metric(cols) -> str | None:
    for c in ("head.z.aw", "head.aw", "seat.z.aw"):
        if c in cols:
            return c
    for c in cols:
        if c.endswith(".aw"):
            return c
    return None


def default_plots(study: Study, cols) -> list:
    metric = default_metric(cols)
    if metric is None:
        return []
    # an ensemble's members (parameter-set paths) are no axis: their band is in ensemble_summary
    varied = [p for p in study.parameters if study.ensemble is None or p != study.ensemble["key"]]
    ps = [{"kind": "line", "x": p, "metric": metric} for p in varied[:3]]
    if len(varied) >= 2 and study.mode == "grid":
        ps.append({"kind": "map", "x": varied[0], "y": varied[1], "metric": metric})
    return ps


def _as_number(s):
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _axis(values):
    """Sorted distinct values, numeric if they all are."""
    nums = [_as_number(v) for v in values]
    if all(n is not None for n in nums):
        return sorted(set(nums)), True
    return sorted(set(values), key=str), False


def plot_study(study: Study, out_dir, plots=None) -> list:
    """Draw the study's plots (or the defaults) from ``cases.csv`` into
    ``out_dir``; returns the files written. Only cases with status ``ok``
    are drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import BoundaryNorm, ListedColormap

    from ridecomfort_analysis.atomic import atomic_savefig

    out_dir = Path(out_dir)
    cols, rows = read_table(out_dir / "cases.csv")
    rows = [r for r in rows if r["status"] == "ok"]
    plots = plots if plots is not None else (study.plots or default_plots(study, cols))
    written = []
    all_rows = rows
    for i, p in enumerate(plots):
        metric = p["metric"]
        # a case that does not set a plotted value (a list of cases) is left out of that plot
        rows = [r for r in all_rows if all(r.get(p[k], "") != "" for k in ("x", "y", "group") if p.get(k))]
        if metric not in cols or not rows:
            continue
        check_output_name(p.get("file") or "plot.png", f"plot {i} file", PLOT_SUFFIXES)  # before drawing
        name = p.get("file") or (
            f"plot_{i}_{p['kind']}_{_safe(metric)}_vs_{_safe(p['x'])}"
            + (f"_{_safe(p['y'])}" if p["kind"] == "map" else "")
            + ".png"
        )
        fig, ax = plt.subplots(figsize=(8, 5.5))
        unit = " [m/s2]" if metric.endswith((".aw", ".mtvv")) else (" [m/s1.75]" if metric.endswith(".vdv") else "")
        if p["kind"] == "line":
            xs, numeric = _axis([r[p["x"]] for r in rows])
            groups = _axis([r[p["group"]] for r in rows])[0] if p.get("group") else [None]
            for g in groups:
                sel = [r for r in rows if g is None or r[p["group"]] == str(g) or _as_number(r[p["group"]]) == g]
                pts = []
                for r in sel:
                    y = _as_number(r.get(metric))
                    x = _as_number(r[p["x"]]) if numeric else xs.index(r[p["x"]])
                    if y is not None:
                        pts.append((x, y))
                pts.sort()
                if pts:
                    ax.plot(
                        *zip(*pts),
                        "o-" if study.mode != "random" or p.get("group") else "o",
                        label=None if g is None else f"{p['group']} = {g}",
                    )
            if not numeric:
                ax.set_xticks(range(len(xs)), [str(x) for x in xs])
            if p.get("group"):
                ax.legend(fontsize=8)
            if p.get("bands", True) and unit == " [m/s2]":
                ylo, yhi = ax.get_ylim()
                ylo = min(ylo, 0.0)
                for lo, hi, lbl in comfort_bands():
                    if 0 < lo <= yhi:  # Annex C reactions within the plotted range
                        ax.axhline(lo, color="0.6", lw=0.6, ls=":")
                        ax.text(
                            ax.get_xlim()[1],
                            lo,
                            f" {lbl} from {lo:g}",
                            fontsize=6,
                            va="bottom",
                            ha="right",
                            color="0.4",
                        )
                ax.set_ylim(ylo, yhi)
            ax.set_xlabel(p["x"])
            ax.set_ylabel(metric + unit)
        else:
            xs, xnum = _axis([r[p["x"]] for r in rows])
            ys, ynum = _axis([r[p["y"]] for r in rows])
            Z = np.full((len(ys), len(xs)), np.nan)
            for r in rows:
                xi = xs.index(_as_number(r[p["x"]]) if xnum else r[p["x"]])
                yi = ys.index(_as_number(r[p["y"]]) if ynum else r[p["y"]])
                v = _as_number(r.get(metric))
                if v is not None:
                    Z[yi, xi] = v if np.isnan(Z[yi, xi]) else np.nanmean([Z[yi, xi], v])  # repeated: mean
            bands = comfort_bands()
            if p.get("bands", True) and unit == " [m/s2]":
                # colour by the lower edges of the Annex C reactions (the ranges overlap in the standard)
                edges = [b[0] for b in bands] + [
                    max(bands[-1][0] * 2, float(np.nanmax(Z)) * 1.05 if np.isfinite(Z).any() else 1.0)
                ]
                cmap = ListedColormap(plt.get_cmap("RdYlGn_r")(np.linspace(0.05, 0.95, len(bands))))
                norm = BoundaryNorm(edges, cmap.N)
                im = ax.pcolormesh(
                    np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, Z, cmap=cmap, norm=norm, shading="flat"
                )
                cb = fig.colorbar(im, ax=ax, ticks=[(a + b) / 2 for a, b in itertools.pairwise(edges)])
                cb.ax.set_yticklabels([f"{lbl} (>= {lo:g})" for lo, _, lbl in bands], fontsize=7)
                cb.set_label(f"{metric}{unit}: ISO 2631-1 Annex C comfort reaction")
            else:
                im = ax.pcolormesh(np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5, Z, shading="flat")
                fig.colorbar(im, ax=ax, label=metric + unit)
            for yi in range(len(ys)):
                for xi in range(len(xs)):
                    if np.isfinite(Z[yi, xi]):
                        ax.text(xi, yi, f"{Z[yi, xi]:.3g}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(xs)), [f"{x:g}" if xnum else str(x) for x in xs])
            ax.set_yticks(range(len(ys)), [f"{y:g}" if ynum else str(y) for y in ys])
            ax.set_xlabel(p["x"])
            ax.set_ylabel(p["y"])
        ax.set_title(p.get("title") or f"{study.title}: {metric}", fontsize=10)
        fig.tight_layout()
        written.append(atomic_savefig(fig, output_file(out_dir, name, f"plot {i} file", PLOT_SUFFIXES), dpi=100))
        plt.close(fig)
    return written


def _safe(s: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in s)

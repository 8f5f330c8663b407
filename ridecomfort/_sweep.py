"""Many runs from Python: parameter sweeps (:func:`sweep`, ``python -m
orchestrator sweep``) and occupant ensembles (:func:`ensemble`, ``run
--ensemble``), as pandas tables."""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

__all__ = ["EnsembleResult", "ensemble", "sweep"]


def _executor(executor, workers, scheduler):
    from orchestrator.apps.executors import make_executor

    if workers is not None and workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if isinstance(executor, str):
        return make_executor(executor, workers, scheduler)
    return executor  # an executor object (orchestrator.apps.executors)


def _study(study_or_cases, base, title):
    """A :class:`orchestrator.apps.study.Study` from a study name or file, a
    study document, a grid or a list of cases over ``base``."""
    from orchestrator.apps import shipped
    from orchestrator.apps import study as apps_study

    if isinstance(study_or_cases, (str, Path)):
        return apps_study.load(shipped.study(study_or_cases))
    if isinstance(study_or_cases, dict) and "study" in study_or_cases:
        return apps_study.parse(study_or_cases)
    from ridecomfort._run import as_scenario

    sc = as_scenario(base)
    spec = {"title": title or f"{sc.title}: sweep"}
    if isinstance(study_or_cases, dict):
        spec["grid"] = {k: list(v) if isinstance(v, (list, tuple, range)) else [v] for k, v in study_or_cases.items()}
    elif isinstance(study_or_cases, (list, tuple)) and all(isinstance(c, dict) for c in study_or_cases):
        spec["cases"] = [dict(c) for c in study_or_cases]
    else:
        raise TypeError(
            "sweep: a study name or file, a study document ({'study': ...}), a grid {path: [values]} or a list "
            f"of cases [{{path: value}}], got {type(study_or_cases).__name__}"
        )
    return apps_study.parse({"study": spec, "base": sc.document}, sc.path)


@contextlib.contextmanager
def _folder(out):
    """``out``, or a temporary folder removed afterwards."""
    if out is not None:
        yield Path(out)
        return
    with tempfile.TemporaryDirectory(prefix="ridecomfort-sweep-") as tmp:
        yield Path(tmp) / "sweep"


def _cases_frame(table):
    import pandas as pd

    frame = pd.read_csv(table, index_col="case_id")
    return frame


def sweep(
    study_or_cases,
    workers: int | None = None,
    executor="local",
    standalone: bool = False,
    out=None,
    progress: bool = True,
    *,
    base=None,
    retry_failed: bool = False,
    scheduler: str | None = None,
    title: str | None = None,
):
    """Run a parameter study (``python -m orchestrator sweep``) and return
    its table.

    Parameters
    ----------
    study_or_cases : str, path-like, dict or list of dict
        A shipped study's name or a study file; a study document
        (``{"study": {...}}``, the TOML format of docs/studies.md); a grid
        over ``base`` (``{"road.speed_kmh": [40, 80, 120], ...}``: every
        combination); or a list of cases over ``base``
        (``[{"road.speed_kmh": 40}, ...]``). Keys are dotted paths into the
        scenario document (``road.speed_kmh``, ``experiment.stop``,
        ``fmus.<instance>.parameters.<name>``, ``occupant_scale.mass``,
        ...).
    base : Scenario, str or path-like, optional
        The scenario a grid or a list of cases changes (default the default
        ride).
    workers : int, optional
        Processes (local) or the number of Dask workers to wait for;
        default the CPUs.
    executor : str or executor
        ``"local"`` (processes on this machine) or ``"dask"`` (with
        ``scheduler``), or an executor of :mod:`orchestrator.apps.executors`.
    standalone : bool
        Each case with standalone C FMUs exported for its values (cached).
    out : path-like, optional
        The sweep's output folder (``cases/``, ``cases.csv``, ``study.json``,
        the figures); a second call resumes there, running only the
        unfinished cases. Without it the sweep runs in a temporary folder,
        removed afterwards.
    progress : bool
        Show a progress bar.
    retry_failed : bool
        With ``out``: run failed cases again.
    scheduler : str, optional
        A Dask scheduler's address (``executor="dask"``).
    title : str, optional
        Title of a study built from a grid or cases.

    Returns
    -------
    pandas.DataFrame
        One row per case (indexed by ``case_id``): ``status``, the varied
        values (their dotted paths), every metric of ``cases.csv``
        (``head.z.aw`` [m/s2], ``head.z.vdv`` [m/s1.75], ``seat.z.aw``,
        ..., SEAT [%]) and ``error`` for a failed case. ``.attrs["summary"]``:
        the sweep's counts and wall time.

    Raises
    ------
    StudyError
        The study has problems (the messages of ``validate``).
    ExecutorError
        The executor cannot run (no Dask scheduler at the address, ...).
    OutputFolderError
        ``out`` holds files ridecomfort did not write, or another sweep runs
        into it.
    """
    from orchestrator.apps.executors import run_study

    st = _study(study_or_cases, base, title)
    ex = _executor(executor, workers, scheduler)
    with _folder(out) as folder:
        s = run_study(
            st, folder, ex, retry_failed=retry_failed, progress=progress, plots=out is not None, standalone=standalone
        )
        frame = _cases_frame(s["table"])
    frame.attrs["summary"] = {k: v for k, v in s.items() if out is not None or k not in ("table", "plots")}
    _warn_failed(frame, s["cases"])
    return frame


def _warn_failed(frame, cases: int) -> None:
    """A warning naming how many cases failed and the first one's error (the table has them all)."""
    import warnings

    failed = frame[frame["status"] == "failed"] if "status" in frame.columns else frame.iloc[:0]
    if len(failed):
        first = failed["error"].iloc[0] if "error" in failed.columns else "no error recorded"
        warnings.warn(
            f"{len(failed)} of {cases} case(s) failed ({failed.index[0]}: {first}); the table's error column has "
            "each one's",
            RuntimeWarning,
            stacklevel=3,
        )


def ensemble(
    scenario=None,
    members="identified",
    occupant: str | None = None,
    workers: int | None = None,
    executor="local",
    standalone: bool = False,
    out=None,
    progress: bool = True,
    scheduler: str | None = None,
):
    """Run a scenario once per member of an occupant parameter ensemble
    (``python -m orchestrator run --ensemble``).

    Parameters
    ----------
    scenario : Scenario, str or path-like, optional
        What to run (default the default ride).
    members : str or path-like or None
        A shipped ensemble's name (``"identified"``: 50 parameter sets
        about the identified one), or a ``manifest.json`` or its folder
        (``fit --ensemble N``); ``None``: the ensemble the scenario's
        occupant names (``ensemble = ...``).
    occupant : str, optional
        The occupant instance it is for (default the scenario's occupant).
    workers, executor, standalone, progress, scheduler
        As for :func:`sweep`.
    out : path-like, optional
        The output folder ``run --ensemble`` writes (``ensemble_summary.json``,
        ``.csv``, ``cases/``, the band figures); default a temporary folder,
        removed afterwards.

    Returns
    -------
    EnsembleResult

    Raises
    ------
    EnsembleError
        No such ensemble, or not for this scenario.
    StudyError, ScenarioError
        The scenario has problems, or names an ensemble itself while
        ``members`` names another.
    """
    from orchestrator.apps import study as apps_study
    from orchestrator.apps.ensemble import plot_ensemble, summarise_study
    from orchestrator.apps.executors import run_study
    from ridecomfort._run import as_scenario
    from ridecomfort_analysis.ensembles import resolve_ensemble

    sc = as_scenario(scenario)
    spec = {"title": f"{sc.title}: occupant parameter ensemble"}
    if members is not None:
        spec["ensemble"] = {"manifest": str(resolve_ensemble(members).resolve())}
        if occupant is not None:
            spec["ensemble"]["occupant"] = occupant
    st = apps_study.parse({"study": spec, "base": sc.document}, sc.path)
    if st.ensemble is None:
        raise apps_study.StudyError(
            ["no ensemble: name one (members=...) or give a scenario whose occupant names one"], "ensemble"
        )
    ex = _executor(executor, workers, scheduler)
    with _folder(out) as folder:
        s = run_study(st, folder, ex, progress=progress, plots=False, standalone=standalone)
        doc = summarise_study(st, folder, s["table"])
        doc["plots"] = plot_ensemble(st, folder, doc) if out is not None and doc["ok"] else []
        doc["wall_time_s"] = s["wall_time_s"]
        cases = _cases_frame(s["table"])
    _warn_failed(cases, s["cases"])
    return EnsembleResult(doc, cases, None if out is None else Path(out))


class EnsembleResult:
    """The result of :func:`ensemble`.

    Attributes
    ----------
    summary : dict
        The document ``ensemble_summary.json`` holds (per group of other
        varied values: every metric's median and 5/95 % band).
    cases : pandas.DataFrame
        Every member's row of ``cases.csv`` (indexed by ``case_id``).
    out : pathlib.Path or None
        The output folder written, if any.
    """

    def __init__(self, summary: dict, cases, out=None):
        self.summary = summary
        self.cases = cases
        self.out = out

    @property
    def band(self):
        """The median and the 5/95 % band of every metric over the members:
        a pandas DataFrame indexed by metric (``head.z.aw`` [m/s2], ...),
        columns ``median``, ``p5``, ``p95`` (and ``group`` where the study
        varies something besides the members)."""
        import pandas as pd

        rows = []
        for g in self.summary["groups"]:
            label = ", ".join(f"{k} = {v}" for k, v in g["group"].items())
            for metric, m in g["metrics"].items():
                rows.append(
                    {
                        "metric": metric,
                        **({"group": label} if label else {}),
                        **{k: m[k] for k in ("median", "p5", "p95")},
                    }
                )
        frame = pd.DataFrame(rows)
        return frame.set_index("metric" if "group" not in frame.columns else ["group", "metric"])

    def plot(self, metric: str = "aw"):
        """The median and the 5/95 % band of ``metric`` (``aw``, ``vdv``,
        ``mtvv``) of every evaluated signal: a matplotlib Figure."""
        from matplotlib.figure import Figure

        band = self.band
        rows = band[[i.endswith(f".{metric}") and i.count(".") == 2 for i in band.index]]
        if rows.empty:
            raise ValueError(f"no signal has the metric {metric!r} (metrics: aw, vdv, mtvv, ...)")
        fig = Figure(figsize=(max(6.0, 0.8 * len(rows) + 2), 4.5))
        ax = fig.subplots()
        x = range(len(rows))
        ax.bar(x, rows["median"], color="#7aa6c2", label="median")
        ax.errorbar(
            x,
            rows["median"],
            yerr=[rows["median"] - rows["p5"], rows["p95"] - rows["median"]],
            fmt="none",
            ecolor="k",
            capsize=4,
            label="5 / 95 %",
        )
        ax.set_xticks(list(x), [i.rsplit(".", 1)[0] for i in rows.index], rotation=45, ha="right")
        unit = {"aw": "m/s2", "mtvv": "m/s2", "vdv": "m/s1.75"}.get(metric, "")
        ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
        ax.set_title(f"{self.summary['members']} members: median and 5/95 % band")
        ax.legend()
        fig.tight_layout()
        return fig

    def __repr__(self) -> str:
        return (
            f"<EnsembleResult {self.summary['members']} members, {self.summary['ok']} ok, "
            f"{self.summary['failed']} failed>"
        )

    def _repr_html_(self) -> str:
        band = self.band
        shown = band[[i.endswith((".aw", ".vdv", ".mtvv")) for i in band.index.get_level_values(-1)]]
        return (
            f"<b>{self.summary['members']} members</b> ({self.summary['ok']} ok, {self.summary['failed']} failed): "
            f"median and 5/95 % band<br>{shown.to_html(float_format=lambda v: f'{v:.4f}', border=0)}"
            f"<small>note: {self.summary['what_the_band_is']}</small>"
        )

"""One co-simulation from Python: :func:`run` and its :class:`RunResult`."""

from __future__ import annotations

import time as _time
from pathlib import Path

__all__ = ["FIGURES", "RunResult", "run"]

#: :meth:`RunResult.plot`'s kinds -> the figure file ``python -m orchestrator run`` writes
FIGURES = {
    "histories": "plots.png",
    "comfort": "comfort.png",
    "spectra": "spectra.png",
    "transmissibility": "transmissibility.png",
    "seat_transmissibility": "seat_transmissibility.png",
}

#: the columns of :attr:`RunResult.iso` taken as they are from each signal's ISO 2631-1 results
_ISO_NUMBERS = (
    "aw",
    "vdv",
    "mtvv",
    "mtvv_exponential",
    "peak",
    "crest_factor",
    "vdv_ratio",
    "mtvv_ratio",
    "rms_unweighted",
    "k_comfort",
    "comfort_value",
    "duration_s",
)
#: the ones :meth:`RunResult._repr_html_` shows
_HEADLINE = ("location", "axis", "aw", "vdv", "mtvv", "crest_factor", "comfort")


def as_scenario(scenario):
    """A :class:`~ridecomfort._scenario.Scenario` from one, a shipped name, a
    file or ``None`` (the default ride)."""
    from ridecomfort._scenario import Scenario
    from ridecomfort._scenario import scenario as load

    return scenario if isinstance(scenario, Scenario) else load(scenario)


def run(scenario=None, out=None, standalone: bool = False, progress: bool = True, plots: bool = True, echo=True):
    """Co-simulate a scenario and evaluate it (``python -m orchestrator run``).

    Parameters
    ----------
    scenario : Scenario, str or path-like, optional
        A :class:`Scenario`, a shipped scenario's name or a scenario file;
        default the default ride (``class_c_72kmh``).
    out : path-like, optional
        Write the command line's output folder there (``results.csv``,
        ``units.json``, ``summary.json`` and the figures). Without it
        nothing is written (apart from the FMU build cache).
    standalone : bool
        Run the built-in FMUs as standalone C FMUs exported for the
        scenario's values (cached; faster, no Python inside the FMUs).
    progress : bool
        Show a progress bar (tqdm; a widget in Jupyter where ipywidgets is
        installed).
    plots : bool
        With ``out``: write the figures too (without ``out`` the figures
        are drawn on demand, :meth:`RunResult.plot`).
    echo : bool or "all"
        FMU log messages shown: warnings and errors (``True``), every one
        (``"all"``) or none (``False``).

    Returns
    -------
    RunResult

    Raises
    ------
    ScenarioError
        The scenario has problems (the messages of ``validate``), or names
        an occupant ensemble (run it with :func:`ensemble`).
    CosimError
        The co-simulation stopped on an error; ``.result`` holds the
        partial :class:`RunResult` (and ``out``, when given, the partial
        results the command line keeps).
    KeyboardInterrupt
        Interrupted (Ctrl-C, a notebook's interrupt) after the last
        completed step; ``.result`` as above.
    BuildError
        A built-in FMU could not be built or exported.
    """
    from orchestrator.apps import run as apps_run
    from orchestrator.apps import scenario as scn

    scenario = as_scenario(scenario)
    sc = scn.parse(scenario.document, scenario.path)
    curves = None
    if out is not None:
        res, summary = apps_run.run(sc, Path(out), progress=progress, echo=echo, standalone=standalone, plots=plots)
    else:
        named = scn.ensemble_of(sc)
        if named is not None:
            raise scn.ScenarioError(
                [f"fmus.{named[0]}.ensemble names an ensemble: one run per member, through rc.ensemble(...)"],
                str(sc.path or "scenario"),
            )
        t0 = _time.perf_counter()
        warnings = []
        paths = apps_run.resolve_fmus(sc, standalone=standalone)
        res = apps_run.simulate(sc, fmu_paths=paths, progress=progress, echo=echo, warnings=warnings)
        summary, curves = apps_run.summarise(sc, res, warnings, paths)
        summary["total_time_s"] = _time.perf_counter() - t0
    result = RunResult(scenario, sc, res, summary, curves, None if out is None else Path(out))
    if not res.complete:
        exc = KeyboardInterrupt() if res.interrupted else _cosim_error(res)
        exc.result = result
        raise exc
    return result


def _cosim_error(res):
    from orchestrator.engine.fmuhost import CosimError

    return CosimError(f"the co-simulation stopped after {res.steps} step(s): {res.error}")


class RunResult:
    """The result of :func:`run`.

    Attributes
    ----------
    scenario : Scenario
        What ran.
    summary : dict
        The document ``summary.json`` holds (with ``out``: the file's
        content; without: the same, ``plots`` empty).
    out : pathlib.Path or None
        The output folder written, if any.
    """

    def __init__(self, scenario, parsed, res, summary, curves=None, out=None):
        self.scenario = scenario
        self.summary = summary
        self.out = out
        self._sc = parsed
        self._res = res
        self._curves = curves
        self._histories = None

    @property
    def complete(self) -> bool:
        """Whether the run reached its stop time."""
        return bool(self.summary["complete"])

    @property
    def histories(self):
        """The recorded time histories: a pandas DataFrame indexed by time
        [s] (``time``), one column per ``instance.variable``; units in
        ``.attrs["units"]`` (column -> unit, ``time`` -> ``s``)."""
        if self._histories is None:
            import pandas as pd

            res = self._res
            frame = pd.DataFrame(dict(res.columns), index=pd.Index(res.time, name="time"))
            frame.attrs["units"] = {"time": "s", **res.units}
            self._histories = frame
        return self._histories

    @property
    def iso(self):
        """The ISO 2631-1 results of the (first) occupant and the seat: see :meth:`iso_table`."""
        return self.iso_table()

    def iso_table(self, occupant: str | None = None):
        """The ISO 2631-1 results as a pandas DataFrame, one row per
        evaluated signal (``head.z``, ``seat.x``, ...).

        Parameters
        ----------
        occupant : str, optional
            With several occupants, whose (default the first, the
            summary's top level).

        Returns
        -------
        pandas.DataFrame
            Columns: ``location`` (where it is measured: ``seat surface``,
            ``body segment``, ...), ``axis``, ``weighting``, ``aw``
            (weighted r.m.s. [m/s2]), ``vdv`` [m/s1.75], ``mtvv`` [m/s2],
            ``mtvv_exponential`` [m/s2], ``peak`` [m/s2],
            ``crest_factor`` [-], ``vdv_ratio``, ``mtvv_ratio`` [-],
            ``rms_unweighted`` [m/s2], ``k_comfort`` [-],
            ``comfort_value`` [m/s2], ``duration_s`` [s], ``comfort``
            (Annex C reactions), ``health_B1``, ``health_B2`` (Annex B
            zones, seat surface only), ``A8`` (Directive 2002/44/EC daily
            exposure [m/s2]), ``warnings``. Units in ``.attrs["units"]``;
            without an evaluation the frame is empty and
            ``.attrs["note"]`` says why.
        """
        import pandas as pd

        iso = self.summary["iso2631"]
        if occupant is not None:
            several = self.summary.get("occupants") or {}
            if occupant not in several:
                raise ValueError(f"occupant {occupant!r}: the run's occupants are {', '.join(several) or 'one'}")
            iso = several[occupant]["iso2631"]
        signals = iso.get("signals") if isinstance(iso, dict) else None
        if not signals:
            frame = pd.DataFrame(columns=["location", "axis", *_ISO_NUMBERS])
            frame.attrs["note"] = str(iso.get("error") or iso.get("skipped") or "no signals evaluated")
            return frame
        rows = {}
        for name, r in signals.items():
            health = r.get("health") if isinstance(r.get("health"), dict) else {}
            directive = health.get("directive_2002_44_ec") or {}
            comfort = r.get("comfort")
            rows[name] = {
                "location": r.get("location"),
                "axis": r.get("axis"),
                "weighting": r.get("weighting"),
                **{k: r.get(k) for k in _ISO_NUMBERS},
                "comfort": ", ".join(comfort) if isinstance(comfort, list) else comfort,
                "health_B1": (health.get("eq_B1") or {}).get("zone_code"),
                "health_B2": (health.get("eq_B2") or {}).get("zone_code"),
                "A8": directive.get("A8"),
                "warnings": "; ".join(r.get("warnings") or []),
            }
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.index.name = "signal"
        frame.attrs["units"] = {
            "aw": "m/s2",
            "vdv": "m/s1.75",
            "mtvv": "m/s2",
            "mtvv_exponential": "m/s2",
            "peak": "m/s2",
            "rms_unweighted": "m/s2",
            "comfort_value": "m/s2",
            "duration_s": "s",
            "A8": "m/s2",
        }
        return frame

    @property
    def warnings(self) -> list:
        """Every warning of the run: the inputs', the FMU builds', the tyres'
        and each evaluated signal's (``signal: text``)."""
        s = self.summary
        out = [*s.get("input_warnings", []), *s.get("build_warnings", [])]
        for key in ("tyre_lift_off", "tyre_contact"):
            if (s.get(key) or {}).get("message"):
                out.append(s[key]["message"])
        iso = s.get("iso2631") or {}
        for name, r in (iso.get("signals") or {}).items():
            out += [f"{name}: {w}" for w in r.get("warnings") or []]
        return out

    def _figure_curves(self) -> dict:
        if self._curves is None:  # a run written to ``out``: its curves, computed again in memory
            from orchestrator.apps.run import summarise

            self._curves = summarise(self._sc, self._res)[1]
        return self._curves

    def figures(self, kinds=None) -> dict:
        """The run's figures as matplotlib Figures (none written).

        Parameters
        ----------
        kinds : list of str, optional
            Of :data:`FIGURES` (``histories``, ``comfort``, ``spectra``,
            ``transmissibility``, ``seat_transmissibility``); default every
            one the run has (the files ``run`` writes).

        Returns
        -------
        dict
            kind -> matplotlib.figure.Figure (several occupants: also
            ``comfort_<name>``, ``spectra_<name>``,
            ``transmissibility_<name>``).
        """
        from orchestrator.apps.run import figures

        names = None
        if kinds is not None:
            bad = [k for k in kinds if k not in FIGURES]
            if bad:
                raise ValueError(f"unknown figure(s) {', '.join(bad)}; valid: {', '.join(FIGURES)}")
            names = [FIGURES[k] for k in kinds]
        by_file = {f: k for k, f in FIGURES.items()}
        drawn = figures(self._sc, self._res, self.summary, self._figure_curves(), names)
        return {by_file.get(f, f.removesuffix(".png")): fig for f, fig in drawn.items()}

    def plot(self, kind: str = "comfort"):
        """One figure (a kind of :data:`FIGURES`) as a matplotlib Figure.

        Raises
        ------
        ValueError
            An unknown kind, or one this run has nothing for (e.g. no seat FMU
            for ``seat_transmissibility``).
        """
        figs = self.figures([kind])
        if kind not in figs:
            raise ValueError(f"this run has no {kind} figure (it has: {', '.join(self.figures()) or 'none'})")
        return figs[kind]

    def save(self, out) -> Path:
        """Write the command line's output folder (``results.csv``,
        ``units.json``, ``summary.json``, the figures) into ``out``; returns
        its path. Raises :class:`OutputFolderError` for a folder holding
        files ridecomfort did not write."""
        from orchestrator.apps.run import write_outputs

        out = Path(out)
        self.summary = write_outputs(
            self._sc, self._res, out, input_warnings=self.summary.get("input_warnings", ())
        ) | {"total_time_s": self.summary.get("total_time_s")}
        self.out = out
        return out

    def __repr__(self) -> str:
        status = "complete" if self.complete else "incomplete"
        head = ""
        iso = self.iso
        if "head.z" in iso.index:
            head = f", head z a_w {iso.loc['head.z', 'aw']:.4g} m/s2"
        return f"<RunResult {self.scenario.title!r}: {status}, {self.summary.get('steps')} steps{head}>"

    def _repr_html_(self) -> str:
        import html

        s = self.summary
        iso = self.iso
        parts = [
            f"<b>{html.escape(self.scenario.title)}</b><br>",
            f"{'complete' if self.complete else 'INCOMPLETE'}: {s.get('steps')} steps of "
            f"{s['experiment']['step']:g} s ({s['experiment']['start']:g}-{s['experiment']['stop']:g} s), "
            f"{s.get('wall_time_s', 0):.2f} s co-simulation wall time<br>",
        ]
        if len(iso):
            shown = iso[[c for c in _HEADLINE if c in iso.columns]]
            parts.append(shown.to_html(float_format=lambda v: f"{v:.4f}", na_rep="", border=0))
            parts.append("<small>a_w, MTVV [m/s2], VDV [m/s1.75]</small><br>")
        else:
            parts.append(f"ISO 2631-1: {html.escape(iso.attrs.get('note', ''))}<br>")
        for w in self.warnings:
            parts.append(f"<span style='color:#a60'>warning: {html.escape(w)}</span><br>")
        parts.append(f"<small>note: {html.escape(s.get('data_note', ''))}</small>")
        return "".join(parts)

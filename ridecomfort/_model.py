"""The seated passenger from Python: its frequency response
(:func:`response`), its modes (:func:`modes`) and the identification of its
parameters (:func:`fit`), as objects that convert to pandas and plot."""

from __future__ import annotations

__all__ = ["Fit", "Modes", "Response", "fit", "modes", "response"]

#: the body segments a response reports (as ``python -m orchestrator response``)
SEGMENTS = ("head", "thorax", "abdomen", "pelvis")


def _parameters(parameters):
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_core.occupant import OccupantParameters

    return parameters if isinstance(parameters, OccupantParameters) else load_parameters(parameters)


def _model(parameters, backrest_angle, lower_limbs, excitation="platform", posture=None):
    from ridecomfort_core.occupant import OccupantModel, parse_posture

    if isinstance(posture, str):
        posture = parse_posture(posture, "posture")
    return OccupantModel(
        _parameters(parameters),
        backrest_angle=backrest_angle,
        lower_limbs=lower_limbs,
        excitation=excitation,
        posture=posture,
    )


def response(
    parameters=None,
    f=None,
    backrest_angle: float | None = None,
    lower_limbs: bool = True,
    excitation: str = "platform",
    posture=None,
) -> Response:
    """The passenger's response to vertical seat motion (``python -m
    orchestrator response``): seat-to-head transmissibility, apparent mass
    and each segment's transmissibility.

    Parameters
    ----------
    parameters : str, path-like or OccupantParameters, optional
        A shipped parameter set's name, a parameter TOML file or a set
        (:func:`load_parameters`); default the shipped identified set.
    f : array-like, optional
        Frequencies [Hz]; default 200 from 0.5 to 20 Hz.
    backrest_angle : float, optional
        Backrest recline from vertical [deg] (default 24).
    lower_limbs : bool
        Include the thighs, legs and feet.
    excitation : str
        ``"platform"`` (seat pan, backrest and floor move together) or
        ``"seat"`` (the seat pan only).
    posture : str or Posture, optional
        A posture (``"backrest=24,feet=floor,hands=lap"``, as ``--posture``).

    Returns
    -------
    Response

    Raises
    ------
    ParameterError
        An unknown parameter set, a bad posture or excitation.
    """
    import numpy as np

    f = np.linspace(0.5, 20.0, 200) if f is None else np.atleast_1d(np.asarray(f, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError(f"f must be frequencies >= 0 Hz, got {f!r}")
    model = _model(parameters, backrest_angle, lower_limbs, excitation, posture)
    return Response(f, model.response(f), model)


class Response:
    """A passenger's frequency response (:func:`response`).

    Attributes
    ----------
    f : numpy.ndarray
        Frequencies [Hz].
    stht : numpy.ndarray
        Seat-to-head transmissibility, head z over seat z [-] (complex).
    apparent_mass : numpy.ndarray
        Vertical seat-pan force over seat acceleration [kg] (complex).
    transmissibility : dict
        Segment -> its vertical acceleration over the seat's [-] (complex).
    model : dict
        DOFs, total mass [kg], posture, parameter set.
    """

    def __init__(self, f, r: dict, model):
        self.f = f
        self.stht = r["stht"]
        self.apparent_mass = r["apparent_mass"]
        self.apparent_mass_total = r["apparent_mass_total"]
        self.transmissibility = {s: r["transmissibility"][s]["z"] for s in SEGMENTS}
        self.model = {
            "dofs": len(model.dof_names),
            "total_mass_kg": float(model.total_mass),
            "posture": model.posture.text(),
            "parameter_set": model.params.name,
            "excitation": model.excitation,
        }

    def to_frame(self):
        """A pandas DataFrame indexed by frequency [Hz]: ``stht`` and
        ``<segment>`` magnitudes [-], ``stht_phase_deg`` [deg] and
        ``apparent_mass_kg`` magnitude [kg]."""
        import numpy as np
        import pandas as pd

        cols = {"stht": np.abs(self.stht), "stht_phase_deg": np.degrees(np.angle(self.stht))}
        cols["apparent_mass_kg"] = np.abs(self.apparent_mass)
        cols.update({s: np.abs(h) for s, h in self.transmissibility.items()})
        frame = pd.DataFrame(cols, index=pd.Index(self.f, name="frequency_hz"))
        frame.attrs["units"] = {"frequency_hz": "Hz", "stht_phase_deg": "deg", "apparent_mass_kg": "kg"}
        return frame

    def peak(self) -> dict:
        """Frequency [Hz] and magnitude [-] of the largest |STHT|."""
        import numpy as np

        i = int(np.nanargmax(np.abs(self.stht)))
        return {"frequency_hz": float(self.f[i]), "magnitude": float(abs(self.stht[i]))}

    def plot(self):
        """|STHT| and |apparent mass| over frequency: a matplotlib Figure."""
        import numpy as np
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9, 4))
        a, b = fig.subplots(1, 2)
        a.plot(self.f, np.abs(self.stht), label="head (STHT)")
        for s in SEGMENTS[1:]:
            a.plot(self.f, np.abs(self.transmissibility[s]), lw=0.8, label=s)
        a.set(xlabel="frequency [Hz]", ylabel="|H| [-]", title="transmissibility")
        a.legend()
        b.plot(self.f, np.abs(self.apparent_mass))
        b.set(xlabel="frequency [Hz]", ylabel="|M| [kg]", title="seat-pan apparent mass")
        fig.suptitle(f"{self.model['parameter_set']}, {self.model['posture']}")
        fig.tight_layout()
        return fig

    def __repr__(self) -> str:
        p = self.peak()
        return (
            f"<Response {self.model['dofs']} DOF, set {self.model['parameter_set']!r}: STHT peak "
            f"{p['magnitude']:.3f} at {p['frequency_hz']:.2f} Hz, {self.f.size} frequencies>"
        )


def modes(parameters=None, backrest_angle: float | None = None, lower_limbs: bool = True) -> Modes:
    """The passenger's modes with seat, backrest and floor held fixed
    (``python -m orchestrator modes``).

    Parameters
    ----------
    parameters : str, path-like or OccupantParameters, optional
        As for :func:`response`.
    backrest_angle : float, optional
        Backrest recline from vertical [deg] (default 24).
    lower_limbs : bool
        Include the thighs, legs and feet.

    Returns
    -------
    Modes
    """
    model = _model(parameters, backrest_angle, lower_limbs)
    return Modes(model.modes(), model.params.name)


class Modes:
    """The modes of :func:`modes`.

    Attributes
    ----------
    undamped_hz : numpy.ndarray
        Undamped natural frequencies [Hz], sorted.
    damped_hz, natural_hz, damping_ratio : numpy.ndarray
        Per damped (complex) mode: damped and natural frequency [Hz] and
        damping ratio [-].
    dof_names : list of str
    overdamped_count : int
        Overdamped real eigenvalues (not listed).
    """

    def __init__(self, md: dict, parameter_set: str):
        self.undamped_hz = md["undamped_hz"]
        self.damped_hz = md["damped_hz"]
        self.natural_hz = md["natural_hz"]
        self.damping_ratio = md["damping_ratio"]
        self.dof_names = list(md["dof_names"])
        self.overdamped_count = md["overdamped_count"]
        self._shapes = md["damped_shapes"]
        self.parameter_set = parameter_set

    def dominant(self, k: int, count: int = 3) -> list:
        """The ``count`` DOFs of damped mode ``k`` with the largest
        amplitude, ``[(dof, |shape| with the largest 1)]``."""
        import numpy as np

        shape = np.abs(self._shapes[:, k])
        shape = shape / shape.max()
        order = np.argsort(-shape)[:count]
        return [(self.dof_names[j], float(shape[j])) for j in order]

    def to_frame(self):
        """The damped modes as a pandas DataFrame (one row per mode):
        ``damped_hz``, ``natural_hz`` [Hz], ``damping_ratio`` [-] and
        ``dominant`` (the three largest DOFs of the shape)."""
        import pandas as pd

        rows = [
            {
                "damped_hz": float(self.damped_hz[k]),
                "natural_hz": float(self.natural_hz[k]),
                "damping_ratio": float(self.damping_ratio[k]),
                "dominant": ", ".join(f"{d} {a:.2f}" for d, a in self.dominant(k)),
            }
            for k in range(len(self.damped_hz))
        ]
        frame = pd.DataFrame(rows, index=pd.RangeIndex(1, len(rows) + 1, name="mode"))
        frame.attrs["units"] = {"damped_hz": "Hz", "natural_hz": "Hz"}
        return frame

    def __repr__(self) -> str:
        first = ", ".join(f"{x:.2f}" for x in self.damped_hz[:4])
        return f"<Modes {len(self.dof_names)} DOF, set {self.parameter_set!r}: damped {first}, ... Hz>"


def fit(
    target=None,
    backrest_angle: float | None = None,
    swarm: int = 100,
    iterations: int = 50,
    seed: int = 0,
    prior_weight: float = 0.0,
    polish: bool | None = None,
    name: str = "identified",
    progress: bool = True,
) -> Fit:
    """Identify the passenger's parameters against a target (``python -m
    orchestrator fit``): the multi-objective firefly algorithm from the
    shipped initial set.

    Parameters
    ----------
    target : str, path-like or list, optional
        A shipped target's name (``"br1998"``, ``"iso5982"``) or a target
        CSV, or several (fitted jointly); default ``br1998``.
    backrest_angle : float, optional
        Backrest recline [deg] for a target that does not name one.
    swarm, iterations : int
        Fireflies [-] and iterations [-] (the study's 100 and 50).
    seed : int
        Random seed.
    prior_weight : float
        Weight [-] of the prior (the start set) in the objective.
    polish : bool, optional
        A local least-squares polish of the optimum (default: with a prior).
    name : str
        The fitted set's name.
    progress : bool
        Show a progress bar.

    Returns
    -------
    Fit

    Raises
    ------
    TargetError
        A target that cannot be read or has no posture.
    ParameterError
        Bad settings (swarm or iterations below 1, ...).
    """
    from ridecomfort_analysis.identification import FireflySettings, target_posture
    from ridecomfort_analysis.identification import fit as identify
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_analysis.targets import load_target

    names = target if isinstance(target, (list, tuple)) else [target]
    targets = [load_target(t) for t in names]
    for t in targets:  # before the fit: a target without a posture, or an angle it was not measured at
        target_posture(t, backrest_angle)
    settings = FireflySettings(swarm=swarm, iterations=iterations)
    settings.check()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=iterations, desc="firefly", unit="it", leave=False)

    def callback(it, best, evaluations):
        if bar is not None:
            bar.n = it
            bar.set_postfix(objective=f"{best:.3e}", evaluations=evaluations, refresh=False)
            bar.refresh()

    try:
        res = identify(
            targets if len(targets) > 1 else targets[0],
            load_parameters("initial"),
            backrest_angle=backrest_angle,
            settings=settings,
            seed=seed,
            callback=callback,
            prior_weight=prior_weight,
            polish=polish,
            name=name,
        )
    finally:
        if bar is not None:
            bar.close()
    return Fit(res)


class Fit:
    """The result of :func:`fit`.

    Attributes
    ----------
    parameters : OccupantParameters
        The identified set (run it: ``rc.scenario(occupant={"parameter_set":
        path})`` after :meth:`save`; or :func:`response` of it).
    objective : float
        The weighted objective at the optimum [-].
    gof : dict
        Goodness of fit per response (the study's GOF, 1 is perfect).
    result : FitResult
        Everything the identification returns
        (:class:`ridecomfort_analysis.identification.FitResult`).
    """

    def __init__(self, res):
        self.result = res
        self.parameters = res.params
        self.objective = float(res.objective)
        self.gof = dict(res.gof)

    def to_frame(self):
        """The goodness of fit per target as a pandas DataFrame (one row per target)."""
        import pandas as pd

        rows = [{"target": r["target"], "posture": r["posture"], **r["gof"]} for r in self.result.per_target]
        return pd.DataFrame(rows).set_index("target")

    def save(self, path):
        """Write the identified set as a parameter TOML file (atomically); returns its path."""
        from pathlib import Path

        from ridecomfort_analysis.params import save_parameters

        path = Path(path)
        save_parameters(self.parameters, path)
        return path

    def response(self, f=None):
        """:func:`response` of the identified set in the (first) target's posture."""
        from ridecomfort_analysis.identification import target_posture

        posture = target_posture(self.result.target, self.result.backrest_angle)
        return response(self.parameters, f, lower_limbs=self.result.lower_limbs, posture=posture)

    def __repr__(self) -> str:
        return (
            f"<Fit {self.parameters.name!r}: objective {self.objective:.4g} after {self.result.iterations} "
            f"iterations, {self.result.evaluations} evaluations ({self.result.stopped})>"
        )

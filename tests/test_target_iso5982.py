"""The second shipped target: the ISO 5982:2001 Annex C mean seat-to-head
transmissibility. The file must be the standard's rational function
(coefficients as transcribed, written out here), the fit must handle a target
without apparent mass (AM terms dropped, GOF on the STHT alone), and the
shipped set fitted against it must carry the GOF of its own numbers."""

import numpy as np
from numpy.testing import assert_allclose

from ridecomfort_analysis.identification import FireflySettings, Objective, evaluate_in_posture, fit, goodness_of_fit
from ridecomfort_analysis.params import load_parameters
from ridecomfort_analysis.targets import NAMED_TARGETS, load_target
from ridecomfort_core.batch import BatchOccupant

# ISO 5982:2001 Table C.1, column H(s), as transcribed (see the CSV header); s = j f, f in Hz
K = 275.0
A, B = (13.16, 4.24, 3.62), (149.65, 38.0, 9.83)
C, D = (28.21, 10.69, 3.67, 3.78), (324.0, 121.0, 30.25, 12.96)


def iso5982(f):
    s = 1j * np.asarray(f, dtype=float)
    num = np.prod([s**2 + a * s + b for a, b in zip(A, B)], axis=0)
    den = np.prod([s**2 + c * s + d for c, d in zip(C, D)], axis=0)
    return K * num / den


def test_file_is_the_rational_function():
    t = load_target("iso5982")
    assert t.responses == ("stht",) and not t.synthetic and t.trust == "medium"
    assert t.frequency_hz[0] == 0.5 and t.frequency_hz[-1] == 20.0 and len(t.frequency_hz) == 79
    H = iso5982(t.frequency_hz)
    assert_allclose(t.magnitude["stht"], np.abs(H), rtol=0, atol=6e-6)  # written to 5 decimals
    assert_allclose(t.phase_deg["stht"], np.angle(H, deg=True), rtol=0, atol=6e-4)  # 3 decimals
    # the brief's check values: peak about 1.50 at 4.48 Hz; |H| -> 1 at low frequency
    f = np.linspace(0.5, 20.0, 39001)
    i = int(np.argmax(np.abs(iso5982(f))))
    assert_allclose(f[i], 4.48, rtol=0, atol=0.01)
    assert_allclose(abs(iso5982(f[i])), 1.50, rtol=0, atol=0.005)
    assert_allclose(abs(iso5982(0.5)), 1.0, rtol=0, atol=0.005)
    assert NAMED_TARGETS["iso5982"].name == t.name


def test_stht_only_target_drops_the_apparent_mass_terms():
    t = load_target("iso5982")
    p = load_parameters("identified")
    obj = Objective(t)  # in the target's posture: no backrest
    terms = obj.terms(p.to_vector())
    assert terms["apparent_mass_magnitude"][0] == 0.0 and terms["apparent_mass_phase"][0] == 0.0
    r = BatchOccupant(posture=t.posture).response(p.to_vector(), t.frequency_hz)
    g = goodness_of_fit(t, r["stht"][0], r["apparent_mass"][0])
    assert set(g) == {"stht_magnitude", "stht_phase", "overall", "deviation_percent"}
    assert_allclose(g["overall"], (g["stht_magnitude"] + g["stht_phase"]) / 2, rtol=1e-15, atol=0)
    # the residuals are the STHT ones only (2 x 79), and their sum of squares is the objective
    R = obj.residuals(p.to_vector())
    assert R.shape == (1, 2 * 79)
    assert_allclose(R[0] @ R[0], terms["stht_magnitude"][0] + terms["stht_phase"][0], rtol=1e-12, atol=0)
    res = fit(t, load_parameters("initial"), settings=FireflySettings(swarm=6, iterations=2))
    assert "apparent_mass_magnitude" not in res.gof and all(q["apparent_mass_error"] == 0 for q in res.pareto)


def test_shipped_iso5982_set_carries_its_own_gof():
    p = load_parameters("identified_iso5982")
    rec = p.notes["fit"]
    t = load_target("iso5982")
    assert rec["target"] == "target_stht_iso5982.csv" and rec["posture"] == t.posture.text()
    row = evaluate_in_posture(p, t)
    assert_allclose(row["overall"], rec["gof_overall"], rtol=1e-12, atol=0)
    assert_allclose(row["stht_magnitude"], rec["gof_stht_magnitude"], rtol=1e-12, atol=0)

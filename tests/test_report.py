"""The HTML report: built once (fast mode: same code, shorter runs), checked
for content and self-containment, and rendered in headless Chromium, failing
on any figure that does not decode.

The browser check appends a small script to a copy of the report that, on
``load``, writes every ``<img>``'s ``naturalWidth`` into the DOM; Chromium's
``--dump-dom`` prints the DOM after the scripts ran. A deliberately broken
image proves the check can fail. A screenshot is also taken and must not be
blank.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
N_FIGURES = 9  # topology, Fig. 4 (both targets), 5, 6, 7, weighted ride, random road, seats

_CHECK = """
<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var out = imgs.map(function (im) { return {alt: im.alt, w: im.naturalWidth, h: im.naturalHeight,
                                             complete: im.complete}; });
  var pre = document.createElement('pre');
  pre.id = 'img-check';
  pre.textContent = 'IMG' + 'CHECK' + JSON.stringify(out) + 'END' + 'CHECK';  // markers split: not in the source
  document.body.appendChild(pre);
});
</script>
"""


def _chromium_args(profile, *extra):
    return [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={profile}",
        *extra,
    ]


def image_check(html_path: Path) -> list:
    """``[{alt, w, h, complete}]`` of every image as Chromium decoded it."""
    with tempfile.TemporaryDirectory(prefix="rc_chromium_") as tmp:
        tmp = Path(tmp)
        page = tmp / "page.html"
        text = html_path.read_text()
        page.write_text(text.replace("</body>", _CHECK + "</body>"))
        r = subprocess.run(
            _chromium_args(tmp / "profile", "--virtual-time-budget=10000", "--dump-dom", page.as_uri()),
            check=False,
            capture_output=True,
            text=True,
            timeout=120,
        )
    m = re.search(r"IMGCHECK(.*?)ENDCHECK", r.stdout, re.DOTALL)
    assert m, f"chromium did not run the image check (exit {r.returncode}): {r.stderr[-2000:]}"
    return json.loads(m.group(1))


def screenshot(html_path: Path, png: Path) -> Path:
    with tempfile.TemporaryDirectory(prefix="rc_chromium_") as tmp:
        r = subprocess.run(
            _chromium_args(
                Path(tmp) / "profile", f"--screenshot={png}", "--window-size=1280,4000", html_path.resolve().as_uri()
            ),
            check=False,
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert png.is_file() and png.stat().st_size > 0, f"no screenshot (exit {r.returncode}): {r.stderr[-2000:]}"
    return png


needs_chromium = pytest.mark.skipif(
    not CHROMIUM.exists(), reason="/usr/bin/chromium is missing (Debian package 'chromium'; .ci/run installs it)"
)


@pytest.fixture(scope="module")
def report(tmp_path_factory, built_fmus):
    from orchestrator.apps.report import build_report

    out = tmp_path_factory.mktemp("report")
    messages = []
    res = build_report(out, fast=True, progress=messages.append)
    return res, messages


@pytest.mark.fmu
def test_report_is_self_contained_and_complete(report):
    res, messages = report
    text = res.path.read_text()
    assert res.path.name == "report.html"
    for anchor in ("model", "fit", "sensitivity", "svt", "ride", "random", "seats", "claims"):
        assert f"id='{anchor}'" in text, f"section {anchor} missing"
    # seats: a rigid seat transmits the floor (SEAT 100 % exactly); the suspension seat resonates below the cushion
    seats = res.seats
    assert seats["rigid"]["seat_rms_percent"] == pytest.approx(100.0, abs=1e-9)
    assert seats["cushion"]["seat_rms_percent"] < 100.0 and "SEAT VDV [%]" in text
    assert seats["suspension"]["resonance_hz"] < seats["cushion"]["resonance_hz"]
    # the cushion's resonance next to the published figure, with its trust (data/seat_resonance_published.csv)
    assert "seat_resonance_published.csv" in text and re.search(r"resonance \d\.\d", text) and "secondary quote" in text
    assert [r["inside"] for r in seats["cushion"]["published"] if r["quantity"] == "resonance_frequency"] == [True]
    # several occupants: each one shown, the rear passenger's own values (it rides rougher than the driver)
    occ = res.occupants
    assert {o: occ[o]["seat_point"] for o in occ} == {"driver": 1, "rear_passenger": 4}
    assert occ["rear_passenger"]["head_aw"] > 1.05 * occ["driver"]["head_aw"]
    assert "rear_passenger" in text and "Several occupants" in text
    # figures embedded, nothing fetched from anywhere
    assert text.count('src="data:image/png;base64,') == N_FIGURES
    assert not re.search(r"""(src|href)\s*=\s*["'](https?:|//|file:)""", text), "external resource referenced"
    assert "<link" not in text
    # the target is named and flagged as synthetic
    assert "target_stht_am_br1998.csv" in text and "SYNTHETIC" in text
    # every ISO 2631-1 metric of the random ride is shown
    for word in (
        "a_w [m/s2]",
        "VDV [m/s1.75]",
        "MTVV [m/s2]",
        "crest factor",
        "comfort (Annex C)",
        "health B.1",
        "Directive A(8)",
    ):
        assert word in text, word
    # claims table: each row says agrees/differs; differing rows state a difference
    assert len(res.claims) >= 12
    for c in res.claims:
        assert c["agrees"] or c["difference"], f"claim {c['claim']!r} differs without an explanation"
        assert c["target"], f"claim {c['claim']!r} does not say which target its number comes from"
    # the second target: named with its trust, and the claim drawn from it says so
    assert "target_stht_iso5982.csv" in text and "trust <b>medium</b>" in text
    iso = [c for c in res.claims if c["target"].startswith("target_stht_iso5982.csv")]
    assert len(iso) == 1 and "ISO 5982" in iso[0]["target"]
    assert all("SYNTHETIC" in c["target"] for c in res.claims if c not in iso)
    # progress was printed for every section and the build time reported
    assert sum(m.startswith("[") for m in messages) >= 7
    assert any("report written" in m for m in messages)
    assert res.ride["agreement_max_abs"] < 0.02


@pytest.mark.fmu
@needs_chromium
def test_report_renders_every_figure_in_chromium(report, tmp_path):
    res, _ = report
    imgs = image_check(res.path)
    assert len(imgs) == N_FIGURES
    broken = [i["alt"] for i in imgs if not (i["complete"] and i["w"] > 0 and i["h"] > 0)]
    assert not broken, f"figures that did not decode: {broken}"
    png = screenshot(res.path, tmp_path / "report.png")
    from PIL import Image

    im = Image.open(png).convert("L")
    assert im.size == (1280, 4000)
    hist = im.histogram()
    non_white = sum(hist[:240]) / sum(hist)
    assert non_white > 0.02, f"screenshot nearly blank ({100 * non_white:.2f} % non-white pixels)"
    shutil.copy(png, res.path.with_suffix(".png"))


@needs_chromium
def test_image_check_catches_a_broken_figure(tmp_path):
    page = tmp_path / "broken.html"
    good = "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJRU5ErkJggg=="
    page.write_text(
        f"<html><body><img alt='good' src='data:image/png;base64,{good}'>"
        "<img alt='bad' src='data:image/png;base64,AAAAnotapng'></body></html>"
    )
    imgs = {i["alt"]: i for i in image_check(page)}
    assert imgs["good"]["w"] == 1
    assert imgs["bad"]["w"] == 0


def test_claims_have_three_verdicts_and_the_incomparable_ones_say_why():
    """Items the study and we measure on other data or in another posture
    (the GOF at 24 deg, the best backrest angle, the deviation against ISO
    5982) are 'not comparable', never 'agrees'; the others keep agrees /
    differs. Built from the shipped set's own numbers, no co-simulation."""
    from orchestrator.apps.report import VERDICTS, _claims
    from ridecomfort_analysis.figures import FIGURE_ANGLES, segmental_peaks
    from ridecomfort_analysis.identification import evaluate_configurations, evaluate_in_posture
    from ridecomfort_analysis.params import load_parameters
    from ridecomfort_analysis.ride_study import SEGMENTS
    from ridecomfort_analysis.targets import load_target

    p, target = load_parameters("identified"), load_target()
    iso = load_target("iso5982")
    g2 = evaluate_in_posture(load_parameters("identified_iso5982"), iso)
    fit = {
        "fit": p.notes["fit"],
        "configurations": evaluate_configurations(p, target, angles=FIGURE_ANGLES),
        "second_target": {
            "target": iso.name,
            "trust": iso.trust,
            "sets": {"identified_iso5982": {**g2, "stht_peak": 1.5, "stht_peak_hz": 4.5}},
        },
        "stht_resonance_hz": {"excluded": 4.3, "included": 4.8},
    }
    sens = {
        "ranking": ["czz4", "kzz4", "m3", "m4", "czz19", "kzz19"],
        "study_comparison": {"our_ranks_of_study_parameters": {"m4": 4}},
        "parameters": [
            {"label": g + "1", "score": 0.1, "group": g} for g in ("kzz", "kxx", "kxz", "czz", "cxx", "cxz")
        ],
    }
    peaks = segmental_peaks(p)
    svt = {s: peaks[s] for s in SEGMENTS}
    rows = _claims({"occupant_dof": 32}, fit, sens, svt, {"comparison": []})
    assert {r["verdict"] for r in rows} <= set(VERDICTS)
    by = {r["claim"]: r for r in rows}
    for claim in (
        "goodness of fit at 24 deg (Eq. (10))",
        "deviation 100 - GOF at 0 / 18 / 21 / 24 deg (best backrest angle)",
        "deviation 100 - GOF at 0 deg, against a documented target",
    ):
        assert by[claim]["verdict"] == "not comparable" and not by[claim]["agrees"], claim
        assert "posture" in by[claim]["difference"] or "backrest" in by[claim]["difference"]
    assert by["passenger model size"]["verdict"] == "agrees"
    assert all(r["verdict"] != "differs" or r["difference"] for r in rows)

"""Whether two ``run`` output folders hold the same results: a baseline
checkout's and this one's, of the same scenario.

    python benchmarks/compare_outputs.py BASE_OUT NEW_OUT
    python benchmarks/compare_outputs.py --baseline PATH [--standalone] [SCENARIO ...]

The first form compares two folders; the second runs each scenario
(default: every shipped one, ``scenarios/*.toml``, at its full length: the
CLI's ``--stop`` is for SSP archives only) with ``PATH``'s checkout
(``PATH/.venv/bin/python`` if it exists, else this interpreter with
``PYTHONPATH=PATH``) and with this one, through ``python -m orchestrator run``
into a temporary folder, and compares the two.

What "the same" is, per file:

* ``results.csv`` / ``results.partial.csv``, ``units.json``: byte for byte;
* ``summary.json``: value by value, floats exactly, except the timings
  (``wall_time_s``), the paths (every ``path`` key, and the checkout's folder
  inside any string, read as ``<ROOT>``) and the FMUs' build identity: their
  GUIDs (``guid`` keys) and, in their versions, the commit they were built
  from (and whether its tree had uncommitted changes, ``.dirty``) and the
  physics core's hash (``+g<commit>...core<12 hex>``: another
  commit, a change to ``ridecomfort_core``, changes them, not the FMUs'
  results);
* figures (``*.png``): the same files, the same size in pixels, and the RGBA
  pixels compared: the number of pixels that differ and the largest channel
  difference [0-255], at most ``--max-differing-pixels`` (default 0: the
  same image) differing;
* the output-folder marker (``.ridecomfort-output.json``) holds the files'
  SHA-256 digests, so it follows the others and is not compared.

Prints one line per file and a verdict; exit code 1 on a difference.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = ".ridecomfort-output.json"
#: summary keys that are timings, not results
TIMING_KEYS = {"wall_time_s", "total_time_s"}
#: keys that are where a file is or which build of an FMU ran, not results
IDENTITY_KEYS = {"path", "guid"}
_CORE = re.compile(r"core[0-9a-f]{12}")
_COMMIT = re.compile(r"\+g[0-9a-f]{6,40}")


def _python(checkout: Path) -> tuple:
    """``(interpreter, environment)`` that runs ``checkout``'s code."""
    venv = checkout / ".venv" / "bin" / "python"
    env = dict(os.environ)
    if venv.exists():
        return str(venv), env
    env["PYTHONPATH"] = str(checkout) + os.pathsep + env.get("PYTHONPATH", "")
    return sys.executable, env


def _normal(value, roots):
    """A string with the checkouts' folders as ``<ROOT>``, the build commit as
    ``+g<commit>`` (the ``.dirty`` of a build from a changed working tree left
    out) and the core hash as ``core<hash>``."""
    for r in roots:
        value = value.replace(str(r), "<ROOT>")
    return _COMMIT.sub("+g<commit>", _CORE.sub("core<hash>", value)).replace("+g<commit>.dirty.", "+g<commit>.")


def diff_values(a, b, where="", roots=()) -> list:
    """Every difference between two JSON values (as ``"where: a != b"``),
    with :data:`TIMING_KEYS` and :data:`IDENTITY_KEYS` left out."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k in TIMING_KEYS or k in IDENTITY_KEYS:
                continue
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'new' if k in b else 'baseline'}")
                continue
            out += diff_values(a[k], b[k], f"{where}.{k}", roots)
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in diff_values(x, y, f"{where}[{i}]", roots)]
    if isinstance(a, str) and isinstance(b, str):
        a, b = _normal(a, roots), _normal(b, roots)
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return []
    if type(a) is not type(b) or a != b:
        return [f"{where}: {a!r} != {b!r}"]
    return []


def compare_png(a: Path, b: Path, max_differing: int) -> tuple:
    """``(same, text)`` of two PNG files: size in pixels, differing pixels, largest channel difference."""
    import numpy as np
    from PIL import Image

    with Image.open(a) as ia, Image.open(b) as ib:
        if ia.size != ib.size:
            return False, f"size {ia.size} != {ib.size} pixels"
        pa = np.asarray(ia.convert("RGBA"), dtype=np.int16)
        pb = np.asarray(ib.convert("RGBA"), dtype=np.int16)
    d = np.abs(pa - pb)
    differing = int(np.count_nonzero(d.max(axis=2)))
    text = f"{ia.size[0]}x{ia.size[1]} px, {differing} pixels differ (largest channel difference {int(d.max())}/255)"
    return differing <= max_differing, text


def compare_folders(base: Path, new: Path, max_differing: int = 0, roots=()) -> bool:
    """Print the comparison of two ``run`` output folders; True if they hold the same results."""
    names_a = {p.name for p in base.iterdir() if p.is_file() and p.name != MARKER}
    names_b = {p.name for p in new.iterdir() if p.is_file() and p.name != MARKER}
    ok = names_a == names_b
    if not ok:
        print(f"  files differ: only in baseline {sorted(names_a - names_b)}, only in new {sorted(names_b - names_a)}")
    for name in sorted(names_a & names_b):
        a, b = base / name, new / name
        if name == "summary.json":
            diffs = diff_values(json.loads(a.read_text()), json.loads(b.read_text()), "", roots)
            same, text = not diffs, "same values" if not diffs else f"{len(diffs)} differences: " + "; ".join(diffs[:5])
        elif name.endswith(".png"):
            same, text = compare_png(a, b, max_differing)
        else:
            same = a.read_bytes() == b.read_bytes()
            text = f"{'same' if same else 'different'} bytes ({a.stat().st_size} and {b.stat().st_size})"
        ok &= same
        print(f"  {'ok  ' if same else 'DIFF'} {name}: {text}")
    return ok


def _run(checkout: Path, scenario: str, out: Path, standalone: bool) -> None:
    python, env = _python(checkout)
    cmd = [python, "-m", "orchestrator", "run", scenario, "--out", str(out), "--quiet"]
    if standalone:
        cmd.append("--standalone")
    r = subprocess.run(cmd, check=False, cwd=checkout, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} (in {checkout}) failed ({r.returncode}): {r.stderr.strip()[-2000:]}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="*", help="BASE_OUT NEW_OUT, or with --baseline: scenarios (default: shipped)")
    ap.add_argument("--baseline", type=Path, default=None, help="a checkout to run the scenarios with as well")
    ap.add_argument("--standalone", action="store_true", help="run with standalone FMUs (run --standalone)")
    ap.add_argument("--max-differing-pixels", type=int, default=0, help="per figure (default 0: the same image)")
    args = ap.parse_args(argv)
    if args.baseline is None:
        if len(args.folders) != 2:
            ap.error("give BASE_OUT NEW_OUT, or --baseline PATH")
        ok = compare_folders(Path(args.folders[0]), Path(args.folders[1]), args.max_differing_pixels)
        print("SAME" if ok else "DIFFERENT")
        return 0 if ok else 1
    base = args.baseline.resolve()
    scenarios = args.folders or sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    verdicts = {}
    with tempfile.TemporaryDirectory(prefix="compare_outputs_") as tmp:
        for s in scenarios:
            a, b = Path(tmp) / "baseline" / s, Path(tmp) / "new" / s
            _run(base, s, a, args.standalone)
            _run(ROOT, s, b, args.standalone)
            print(f"{s} ({'standalone' if args.standalone else 'pythonfmu'} FMUs, full length):")
            verdicts[s] = compare_folders(a, b, args.max_differing_pixels, roots=(base, ROOT))
    bad = [s for s, ok in verdicts.items() if not ok]
    print(f"{len(verdicts) - len(bad)} of {len(verdicts)} scenarios the same" + (f"; DIFFERENT: {bad}" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

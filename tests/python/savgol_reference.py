"""Reference values for rollguard-calibrate's Savitzky-Golay filter, computed
with scipy.signal.savgol_filter (mode='interp', the default). Prints JSON.
Regenerate: python3 tests/python/savgol_reference.py > crates/rollguard-calibrate/tests/data/savgol_reference.json
CI runs it with --check FILE, so the fixture is what scipy computes."""

import json
import sys

import numpy as np
from scipy.signal import savgol_filter

rng = np.random.default_rng(20231)
n = 97
t = np.arange(n) * 0.05
signals = {
    "noisy_sine": (np.sin(1.3 * t) + 0.1 * rng.standard_normal(n)).tolist(),
    "step": np.where(t < 2.0, 0.0, 1.0).tolist(),
    "cubic": (0.3 * t**3 - t**2 + 0.5 * t - 2.0).tolist(),
}
cases = []
for name, x in signals.items():
    for window, order in [(5, 2), (11, 3), (21, 2), (31, 4)]:
        for deriv in [0, 1, 2]:
            if deriv > order:
                continue
            y = savgol_filter(np.array(x), window, order, deriv=deriv, delta=0.05, mode="interp")
            cases.append({"signal": name, "window": window, "order": order, "deriv": deriv, "delta": 0.05, "out": y.tolist()})
fresh = {"signals": signals, "cases": cases}
if len(sys.argv) == 3 and sys.argv[1] == "--check":
    with open(sys.argv[2]) as f:
        stored = json.load(f)
    assert stored["signals"].keys() == fresh["signals"].keys()
    for a, b in zip(stored["cases"], fresh["cases"]):
        assert (a["signal"], a["window"], a["order"], a["deriv"]) == (b["signal"], b["window"], b["order"], b["deriv"])
        # scipy's own output moves between releases (its least-squares goes
        # through LAPACK): up to 4e-11 on a second derivative, whose 1/delta^2
        # = 400 amplifies rounding. Hold the fixture to 1e-12 of the signal's
        # scale over delta^deriv, 1,000x below what the Rust test allows (1e-9).
        scale = max(1.0, max(abs(v) for v in fresh["signals"][a["signal"]])) / a["delta"] ** a["deriv"]
        worst = max(abs(x - y) for x, y in zip(a["out"], b["out"])) / scale
        assert worst < 1e-12, (a["signal"], a["window"], a["order"], a["deriv"], worst)
    print(f"savgol fixture matches scipy {__import__('scipy').__version__}: {len(fresh['cases'])} cases")
else:
    print(json.dumps(fresh, indent=None))

#!/usr/bin/env python3
"""Fit every platform of a campaign scenario on its own simulated robot.

The paper calibrated its monitor's error bounds on the simulated Husky it
then tested; a campaign whose monitors believe bounds fitted elsewhere (the
paper's Eq. 11, fitted on a real Jackal) is told its robot is more
predictable than the simulator makes it. For each [[platform]] table of
SCENARIO this runs two flat calibration drives -- the steps of
scenarios/calibration-drive.toml (Husky-based platforms) or
scenarios/calibration-drive-jackal.toml (Jackal-based), with that table's
motors and wheel limits, at the lowest and the highest friction of the
scenario's [terrain] range (one drive where the range is a point) -- fits
them jointly with `rollguard calibrate`, and writes the fitted platform file
OUTDIR/<scenario>-<label>-calibrated.toml, named so, with a header saying
how it was made. The scenario's [[platform]] tables then take it as
`monitor_platform = "<scenario>-<label>-calibrated"` once the files are
built in (platforms/ and rollguard-config's BUILTIN_PLATFORMS).

Usage: scripts/sim-calibrate.py ROLLGUARD_BINARY SCENARIO.toml OUTDIR
Deterministic: the same binary writes the same bytes (the CLI test
`the_shipped_sim_calibrations_are_the_fits_of_their_drives` holds the
shipped files to it). Needs Python 3.11 (tomllib); nothing to install.
"""

import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib

# The [[platform]] keys a drive takes over from the scenario: the simulated
# robot (its file and its motors), not what its monitor believes.
DRIVE_KEYS = ("name", "wheel_speed_max_mps", "wheel_torque_max_nm", "motor_gain_nms_per_rad")


def toml_value(v):
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(float(v)) if isinstance(v, float) else str(v)


def drive_text(drive_src, table, mu):
    i, j = drive_src.index("[[platform]]"), drive_src.index("[physics]")
    lines = ["[[platform]]"] + [f"{k} = {toml_value(table[k])}" for k in DRIVE_KEYS if k in table]
    text = drive_src[:i] + "\n".join(lines) + "\n\n" + drive_src[j:]
    text, n = re.subn(r"^friction = \[[^\]]*\]", f"friction = [{mu}, {mu}]", text, flags=re.M)
    if n != 1:
        sys.exit("the calibration drive has no single [terrain] friction line")
    return text


def main():
    if len(sys.argv) != 4:
        print(__doc__.strip().split("\n\n")[-2], file=sys.stderr)
        sys.exit(2)
    rg, scenario_path, out = os.path.realpath(sys.argv[1]), sys.argv[2], sys.argv[3]
    repo = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
    with open(scenario_path, "rb") as f:
        scenario = tomllib.load(f)
    sname = scenario["name"]
    lo, hi = scenario["terrain"]["friction"]
    grips = [lo] if lo == hi else [lo, hi]
    drives = {
        "husky": open(f"{repo}/scenarios/calibration-drive.toml").read(),
        "jackal": open(f"{repo}/scenarios/calibration-drive-jackal.toml").read(),
    }
    os.makedirs(out, exist_ok=True)
    # Drives, bags and fits go to a scratch folder; only the fitted files to OUTDIR.
    work = tempfile.mkdtemp(prefix="rollguard-sim-calibrate-")
    for table in scenario["platform"]:
        label = table.get("label", table["name"])
        kind = "jackal" if table["name"].startswith("jackal") else "husky"
        bags = []
        for mu in grips:
            stem = f"drive-{sname}-{label}-{mu}"
            with open(f"{work}/{stem}.toml", "w") as f:
                f.write(drive_text(drives[kind], table, mu))
            subprocess.run(
                [rg, "sim", "--scenario", f"{stem}.toml", "--trial", "0", "--monitor", "off",
                 "--log", f"{stem}.mcap", "--json"],
                cwd=work, check=True, stdout=subprocess.DEVNULL)
            bags.append(f"{stem}.mcap")
        fitted = f"{sname}-{label}-calibrated"
        base = table["name"]
        if "wheel_speed_max_mps" in table:
            # The table lifts the simulated robot's wheel limit: the monitor's
            # model must know it, and be fitted with it. calibrate writes the
            # base out whole (a first fit, discarded: only its text is used);
            # the limit is set there and the fit is made on that file.
            subprocess.run(
                [rg, "calibrate", *bags, "--platform", base, "--out", "whole.toml"],
                cwd=work, check=True, capture_output=True)
            whole = open(f"{work}/whole.toml").read()
            shipped = f"{repo}/platforms/{base}.toml"
            if not os.path.exists(shipped):
                sys.exit(f"[[platform]] {label}: wheel_speed_max_mps with a platform that is not "
                         f"built in ({base}) is not supported here; fit it by hand")
            first = open(shipped).read().split("\n", 1)[0]
            whole = whole[whole.index(first):]
            whole, n = re.subn(
                r"^wheel_speed_max_mps = .*$",
                f"wheel_speed_max_mps = {table['wheel_speed_max_mps']}  # the simulated robot's: "
                f"[[platform]] {label} of scenarios/{os.path.basename(scenario_path)}",
                whole, count=1, flags=re.M)
            if n != 1:
                sys.exit(f"{base}: no wheel_speed_max_mps line to set")
            base = f"{label}-base.toml"
            with open(f"{work}/{base}", "w") as f:
                f.write(whole)
        fit = subprocess.run(
            [rg, "calibrate", *bags, "--platform", base, "--out", f"{fitted}.raw"],
            cwd=work, check=True, capture_output=True, text=True)
        lolo = re.search(r"point coverage ([0-9.]+), step coverage ([0-9.]+)", fit.stdout)
        raw = open(f"{work}/{fitted}.raw").read()
        # The fitted file's own top-level name (the first `name =` before a table).
        head, sep, rest = raw.partition("\n[")
        head, n = re.subn(r'^name = "[^"]*"$', f'name = "{fitted}"', head, count=1, flags=re.M)
        if n != 1:
            sys.exit(f"{fitted}: no top-level name in calibrate's output")
        motors = ", ".join(f"{k} {table[k]}" for k in DRIVE_KEYS[1:] if k in table)
        header = [
            f"# {label} as scenarios/{os.path.basename(scenario_path)} simulates it ({motors}),",
            "# with the beta, controller multiplier and error bounds `rollguard calibrate`",
            "# fits on that simulated robot, as the paper did for its Gazebo Husky (issue 11",
            "# item 6): the honest bounds for a monitor of the simulated platform. Fitted",
            f"# jointly on {len(grips)} flat calibration drive(s) ({kind} drive steps, this",
            f"# platform's motors, friction {' and '.join(str(m) for m in grips)}: the scenario's range).",
        ]
        if lolo and len(grips) > 1:
            header.append(
                f"# Leave-one-drive-out coverage (each grip scored by the fit on the other): "
                f"points {lolo.group(1)}, steps {lolo.group(2)}.")
        header += [
            "# Regenerate (deterministic; the CLI test",
            "# `the_shipped_sim_calibrations_are_the_fits_of_their_drives` checks it):",
            f"#   scripts/sim-calibrate.py ROLLGUARD_BINARY scenarios/{os.path.basename(scenario_path)} platforms/",
            "# Below: calibrate's own header, then the simulated platform's file with the fit written in.",
        ]
        with open(f"{out}/{fitted}.toml", "w") as f:
            f.write("\n".join(header) + "\n" + head + sep + rest)
        print(f"fitted {out}/{fitted}.toml" + (
            f" (leave-one-drive-out points {lolo.group(1)}, steps {lolo.group(2)})"
            if lolo and len(grips) > 1 else ""))
    shutil.rmtree(work)


if __name__ == "__main__":
    main()

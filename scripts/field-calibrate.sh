#!/usr/bin/env bash
# The field campaign with every monitor told bounds calibrated on its own
# simulated platform (README "Calibration"): for each of field.toml's seven
# platforms, two flat calibration drives (the Husky or Jackal drive's steps,
# that platform's simulated motors, mu 0.5 and 1.2), one joint fit of both,
# and a copy of field.toml whose [[platform]] tables point monitor_platform
# at the fits. Nothing is written into the repository.
#
# Usage: scripts/field-calibrate.sh ROLLGUARD_BINARY OUTDIR
# Then:  ROLLGUARD_BINARY campaign --scenario OUTDIR/field-simcal.toml --monitor brake,limit
# (off is the same as on scenarios/field.toml: the monitor's bounds do not
# change an unmonitored run.)
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 ROLLGUARD_BINARY OUTDIR" >&2
  exit 2
fi
rg=$(realpath "$1")
out=$2
repo=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
out=$(realpath "$out")
python3 - "$repo" "$out" <<'PY'
import re, sys
repo, out = sys.argv[1], sys.argv[2]
husky_drive = open(f'{repo}/scenarios/calibration-drive.toml').read()
jackal_drive = open(f'{repo}/scenarios/calibration-drive-jackal.toml').read()
# (label in field.toml, platform file, wheel_speed_max_mps, torque N m, gain N m s/rad, drive)
platforms = [
    ('husky', 'husky', None, 60.0, 500.0, husky_drive),
    ('husky-ur5e-stowed', 'husky-ur5e-stowed', None, 60.0, 500.0, husky_drive),
    ('husky-ur5e-reaching', 'husky-ur5e-reaching', None, 60.0, 500.0, husky_drive),
    ('husky-mast', 'husky-mast', None, 60.0, 500.0, husky_drive),
    ('husky-mast-200Nm', 'husky-mast', 2.2, 200.0, 500.0, husky_drive),
    ('jackal', 'jackal', None, 30.0, 50.0, jackal_drive),
    ('jackal-top-box', 'jackal-top-box', None, 30.0, 50.0, jackal_drive),
]
for label, name, wsm, torque, gain, src in platforms:
    i, j = src.index('[[platform]]'), src.index('[physics]')
    table = f'[[platform]]\nname = "{name}"\n'
    if wsm:
        table += f'wheel_speed_max_mps = {wsm}\n'
    table += f'wheel_torque_max_nm = {torque}\nmotor_gain_nms_per_rad = {gain}\n\n'
    s = src[:i] + table + src[j:]
    for mu in ('0.5', '1.2'):
        t, n = re.subn(r'^friction = \[[^\]]*\]', f'friction = [{mu}, {mu}]', s, flags=re.M)
        assert n == 1, 'the calibration drive has no single terrain.friction line'
        open(f'{out}/drive-{label}-{mu}.toml', 'w').write(t)
lines = open(f'{repo}/scenarios/field.toml').read().split('\n')
res = []
for k, l in enumerate(lines):
    res.append(l)
    if l.startswith('name = "') and k > 0 and lines[k - 1].strip() == '[[platform]]':
        label = l.split('"')[1]
        for m in range(k + 1, min(k + 6, len(lines))):
            if lines[m].startswith('[['):
                break
            if lines[m].startswith('label = '):
                label = lines[m].split('"')[1]
        res.append(f'monitor_platform = "{out}/{label}-cal.toml"')
text = '\n'.join(res)
open(f'{out}/field-simcal.toml', 'w').write(text)
PY
# field.toml names built-in platforms, so its copy works from any folder.
cd "$out"
for p in husky husky-ur5e-stowed husky-ur5e-reaching husky-mast husky-mast-200Nm jackal jackal-top-box; do
  base=$p
  [ "$p" = husky-mast-200Nm ] && base=husky-mast
  for mu in 0.5 1.2; do
    "$rg" sim --scenario "drive-$p-$mu.toml" --trial 0 --monitor off --log "drive-$p-$mu.mcap" --json > /dev/null
  done
  "$rg" calibrate "drive-$p-0.5.mcap" "drive-$p-1.2.mcap" --platform "$base" --out "$p-cal.toml" > "$p-cal.txt"
  echo "fitted $out/$p-cal.toml"
done
echo "wrote $out/field-simcal.toml"

"""CI check of scripts/ray_campaign.py on a local Ray cluster (run by
tests/ray_campaign.sh inside a private network namespace).

1. A tiny scenario (written here: the paper's Husky on 40 deg, two commands
   for three quarters of a rotation, two trials) runs in one process
   (`rollguard campaign`), then as 3 shards through the script on a
   two-CPU cluster made with `ray start --head --block` (two worker
   processes, loopback only), with --monitor and --counterfactual passed
   through. The merged summary.json must equal the one-process one field
   for field apart from the timing fields, runs.csv apart from wall_s, and
   the figures byte for byte (what
   crates/rollguard/tests/campaign_shards.rs holds the merge to).
2. On a local Ray (`--address local --num-cpus 2`) with a rollguard wrapper
   that fails shard 1's first attempt and every attempt of shard 2: shard 1
   is retried and finishes, shard 2 is reported by number with its stderr
   tail, the script exits 1 and nothing is merged; rerun with the real
   binary, shard 1 is kept and only the others run, and the merge is the
   same as step 1's.

Usage: python3 ray_campaign_check.py path/to/rollguard SCRATCH_DIR
"""

import json
import secrets
import os
import shutil
import socket
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
SCRIPT = os.path.join(REPO, "scripts", "ray_campaign.py")


def tiny_scenario():
    out = []
    with open(os.path.join(REPO, "scenarios", "paper-40deg.toml")) as f:
        for line in f.read().splitlines():
            if line.startswith('name = "paper-40deg"'):
                line = 'name = "ray-tiny"'
            elif line.startswith("commands = "):
                line = "commands = [[1.0, 2.0], [0.5, 2.0]]"
            elif line.startswith("trials_per_command = "):
                line = "trials_per_command = 2"
            elif line.startswith("rotations = "):
                line = "rotations = 0.75"
            out.append(line)
    text = "\n".join(out) + "\n"
    assert 'name = "ray-tiny"' in text and "rotations = 0.75" in text, "paper-40deg.toml changed"
    return text


def untimed_summary(folder):
    """summary.json less the fields that time the work (README: Sharded
    campaigns; the same fields campaign_shards.rs's untimed_summary drops):
    `timing`, and per mode `cpu_s` and `real_time_factor_per_core`."""
    with open(os.path.join(folder, "summary.json")) as f:
        v = json.load(f)
    del v["timing"]
    for m in v["modes"].values():
        del m["cpu_s"]
        del m["real_time_factor_per_core"]
    return v


def untimed_csv(folder):
    with open(os.path.join(folder, "runs.csv")) as f:
        rows = [line.split(",") for line in f.read().splitlines()]
    wall = rows[0].index("wall_s")
    return [r[:wall] + r[wall + 1:] for r in rows]


def same_campaign(one, merged):
    a, b = untimed_summary(one), untimed_summary(merged)
    if a != b:
        for mode in sorted(set(a["modes"]) | set(b["modes"])):
            ma, mb = a["modes"].get(mode, {}), b["modes"].get(mode, {})
            for field in sorted(set(ma) | set(mb)):
                if ma.get(field) != mb.get(field):
                    print(f"  {mode}.{field}: one process {ma.get(field)!r}, "
                          f"merged {mb.get(field)!r}")
        raise SystemExit(f"FAIL: {merged}/summary.json differs from {one}/summary.json")
    if untimed_csv(one) != untimed_csv(merged):
        raise SystemExit(f"FAIL: {merged}/runs.csv differs from {one}/runs.csv")
    for svg in ("rollovers.svg", "trajectory.svg", "timeline.svg"):
        with open(os.path.join(one, svg), "rb") as f1, open(os.path.join(merged, svg), "rb") as f2:
            if f1.read() != f2.read():
                raise SystemExit(f"FAIL: {svg} differs")
    return a


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(argv, **kw):
    t = time.monotonic()
    p = subprocess.run(argv, capture_output=True, text=True, **kw)
    print(f"$ {' '.join(argv)}  # exit {p.returncode}, {time.monotonic() - t:.1f} s")
    return p


def main():
    rollguard, scratch = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    shutil.rmtree(scratch, ignore_errors=True)
    os.makedirs(scratch)
    os.chdir(scratch)
    with open("tiny.toml", "w") as f:
        f.write(tiny_scenario())
    flags = ["--scenario", "tiny.toml", "--monitor", "off,brake", "--counterfactual"]
    python = sys.executable
    bindir = os.path.dirname(python)

    p = run([rollguard, "campaign", *flags, "--jobs", "2", "--out", "one"])
    assert p.returncode == 0, p.stderr
    summary = untimed_summary("one")
    # Not trivial: the unmonitored Husky rolled, the monitor intervened, the
    # counterfactual scored its onsets.
    assert summary["modes"]["off"]["rollovers"] >= 1, summary
    assert summary["modes"]["brake"]["onsets_scored"] >= 1, summary

    # 1. A two-CPU cluster as `ray start` makes one, loopback only; its
    # processes are this one's children, stopped by pid at the end.
    port = free_port()
    # Ray 2.60's `ray start` turns token authentication on, and a driver
    # given an address must be told so (README: Sharded campaigns on Ray);
    # the token is this run's own, not ~/.ray's.
    with open("auth_token", "w") as f:
        f.write(secrets.token_hex(32))
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", RAY_AUTH_MODE="token",
               RAY_AUTH_TOKEN_PATH=os.path.join(scratch, "auth_token"))
    head = subprocess.Popen(
        [os.path.join(bindir, "ray"), "start", "--head", "--block", "--node-ip-address",
         "127.0.0.1", "--port", str(port), "--num-cpus", "2", "--include-dashboard", "false",
         "--disable-usage-stats"],
        stdout=subprocess.DEVNULL, stderr=open("ray-head.log", "w"),
        # Nothing to drain at the end: stop at once.
        env=dict(env, RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S="0"),
        start_new_session=True)
    try:
        p = run([python, SCRIPT, "--address", f"127.0.0.1:{port}", "--shards", "3",
                 "--rollguard", rollguard, *flags, "--out", "merged"], env=env,
                timeout=300)
        sys.stderr.write(p.stderr)
        assert p.returncode == 0, "the Ray campaign failed"
        assert "3/3 shards done" in p.stderr, p.stderr
        # At least two worker processes ran the shards.
        pids = set()
        for k in (1, 2, 3):
            with open(f"merged.parts/part-{k}-of-3/ray_campaign.json") as f:
                pids.add(json.load(f)["ran_on"]["pid"])
        assert len(pids) >= 2, f"the shards ran in worker processes {pids}"
    finally:
        os.killpg(head.pid, 15)
        head.wait(timeout=60)
    same_campaign("one", "merged")
    print("ok: merged over Ray = one process, timing fields aside")

    # 2. Failures, on a local Ray (the laptop's way).
    wrapper = os.path.join(scratch, "flaky-rollguard")
    with open(wrapper, "w") as f:
        f.write(f"""#!/bin/sh
# Shard 1 fails once, shard 2 until {scratch}/heal exists; otherwise the
# real binary.
case "$*" in
  *"--shard 1/3"*) if mkdir {scratch}/shard1-failed-once 2>/dev/null; then
        echo "injected failure of shard 1's first attempt" >&2; exit 1; fi ;;
  *"--shard 2/3"*) if [ ! -e {scratch}/heal ]; then
        echo "injected failure of shard 2" >&2; exit 1; fi ;;
esac
exec {rollguard} "$@"
""")
    os.chmod(wrapper, 0o755)
    common = ["--address", "local", "--num-cpus", "2", "--shards", "3", "--retries", "1",
              "--rollguard", wrapper, *flags, "--out", "merged2", "--parts", "parts2"]
    p = run([python, SCRIPT, *common], env=env, timeout=300)
    sys.stderr.write(p.stderr)
    assert p.returncode == 1, "a shard that keeps failing must fail the campaign"
    assert "shard 2 of 3 failed in 2 attempts" in p.stderr, p.stderr
    assert "injected failure of shard 2" in p.stderr, "the stderr tail is shown"
    assert "shard 1 of 3" not in p.stderr, "shard 1 succeeded on its retry"
    assert os.path.isdir("shard1-failed-once"), "shard 1's first attempt ran the wrapper"
    assert not os.path.exists("merged2"), "nothing merged from an incomplete set"
    assert os.path.exists("parts2/part-1-of-3/manifest.json")
    assert not os.path.exists("parts2/part-2-of-3")
    # Shard 2 healed, the same command runs only shard 2, keeps 1 and 3,
    # and merges.
    open("heal", "w").close()
    p = run([python, SCRIPT, *common], env=env, timeout=300)
    sys.stderr.write(p.stderr)
    assert p.returncode == 0, "the rerun failed"
    assert "2 already in" in p.stderr, p.stderr
    same_campaign("one", "merged2")
    # A rerun of a finished campaign keeps every partial (and needs no Ray).
    shutil.rmtree("merged2")
    p = run([python, SCRIPT, *common], env=env, timeout=300)
    sys.stderr.write(p.stderr)
    assert p.returncode == 0 and "all 3 partials are already in" in p.stderr, p.stderr
    same_campaign("one", "merged2")
    print("ok: a failing shard is retried, then reported by number; nothing merged; rerun merges")


if __name__ == "__main__":
    main()

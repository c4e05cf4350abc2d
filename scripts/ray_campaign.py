#!/usr/bin/env python3
"""Runs a `rollguard campaign` as N shards on a Ray cluster and merges them.

Each shard is one Ray task that runs the rollguard binary
(`campaign --shard K/N --out SCRATCH` plus the campaign options given here)
on whichever node Ray places it, and returns the partial (manifest.json,
runs.jsonl, timing.json: about 0.6 kB a run) through Ray's object store.
The driver writes each partial into --parts, shows progress (shards done of
N, runs done from the shards' journals), and once every shard is in, runs
`rollguard campaign merge` into --out.

What every node needs (README: Sharded campaigns on Ray): Ray, the rollguard
binary at the same path as on the driver, and the driver's working folder
with the scenario and the platform files it names at the same paths (one
image or a shared home on every node). The outputs need no shared folder.

Failures: a shard whose rollguard exits 1 or dies, or whose worker or node
dies, is retried by Ray (--retries, each retry on any node; a retry on the
same node resumes from the shard's journal in that node's temp folder). A
shard that exits 2 (bad arguments or a bad file) is not retried. A shard that
still fails is named by number with the tail of its stderr, the other
shards' partials are kept in --parts, and nothing is merged. Rerun the same
command: shards already in --parts (made by the same command line and
scenario text) are kept, only the others run.

Exit codes, as rollguard's: 0 merged; 1 a shard failed or the merge failed;
2 bad arguments, or rollguard refused its arguments or files (its message
is shown), or merge refused the partials.

Usage: scripts/ray_campaign.py --address local --shards 8 --out out/rs \\
           --scenario scenarios/random-slopes.toml [--trials N] [--monitor LIST]
           [--counterfactual] [--counterfactual-horizon-s S]
Needs: pip install ray.
"""

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

# Files of a partial (rollguard-sim's shard.rs), the manifest last: a folder
# with a manifest is a finished shard.
PART_FILES = ("runs.jsonl", "timing.json", "manifest.json")
JOURNAL = "runs.journal.jsonl"
# A stamp the driver writes beside a partial: the shard command line and
# the scenario text it was made from, to keep it on a rerun.
STAMP = "ray_campaign.json"
# Lines of a failed shard's stderr shown in the report.
STDERR_TAIL_LINES = 20
# Seconds between a running shard's progress reports and the driver's lines.
REPORT_EVERY_S = 2.0
LINE_EVERY_S = 10.0


class ShardCrashed(Exception):
    """rollguard exited 1 or was killed: retried."""


class ShardRefused(Exception):
    """rollguard exited 2 (bad arguments or file): not retried."""


def tail(path, lines=STDERR_TAIL_LINES):
    try:
        with open(path, "r", encoding="utf-8", errors="replace") as f:
            return "".join(f.readlines()[-lines:])
    except OSError as e:
        return f"(no stderr: {e})\n"


def count_lines(path):
    try:
        with open(path, "rb") as f:
            return sum(1 for line in f if line.endswith(b"\n"))
    except OSError:
        return None


def run_shard(k, n, rollguard, campaign_args, jobs, cwd, key, progress):
    """One shard, on a Ray worker: runs rollguard into a node-local folder
    and returns the partial's files as bytes."""
    import socket

    node = socket.gethostname()
    if not os.path.isdir(cwd):
        raise ShardRefused(
            f"shard {k}/{n} on {node}: the driver's working folder {cwd} does not exist here "
            "(every node needs the driver's folder layout)\n"
        )
    if not os.access(rollguard, os.X_OK):
        raise ShardRefused(f"shard {k}/{n} on {node}: {rollguard} is not an executable here\n")
    scratch = os.path.join(tempfile.gettempdir(), "rollguard-ray", key, f"part-{k}-of-{n}")
    os.makedirs(scratch, exist_ok=True)
    err_path = os.path.join(scratch + ".stderr")
    argv = [rollguard, "campaign", *campaign_args, "--jobs", str(jobs),
            "--shard", f"{k}/{n}", "--out", scratch]
    with open(err_path, "wb") as err:
        proc = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=err,
                                preexec_fn=die_with_parent())
        try:
            wait_reporting(proc, err_path, scratch, k, progress)
        finally:
            # A cancelled task (KeyboardInterrupt here) stops its shard.
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    code = proc.returncode
    if code != 0:
        what = f"exit code {code}" if code > 0 else f"signal {-code}"
        msg = f"shard {k}/{n} on {node}: rollguard failed ({what}); stderr ends:\n{tail(err_path)}"
        raise (ShardRefused if code == 2 else ShardCrashed)(msg)
    files = {}
    for name in PART_FILES:
        with open(os.path.join(scratch, name), "rb") as f:
            files[name] = f.read()
    shutil.rmtree(scratch, ignore_errors=True)
    os.remove(err_path)
    try:
        os.rmdir(os.path.dirname(scratch))  # the campaign's folder, once empty
    except OSError:
        pass
    runs = files["runs.jsonl"].count(b"\n")
    progress.report.remote(k, runs, runs)
    return {"k": k, "node": node, "pid": os.getpid(), "files": files}


def die_with_parent():
    """A preexec_fn that makes the child get SIGTERM when the Ray worker that
    started it dies (a killed task, a lost node), so no shard runs on
    orphaned, beside its retry, into the same folder; None off Linux.
    prctl is looked up here, in the parent: the child only calls it (no
    import or dlopen between fork and exec in a threaded worker)."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes
    import signal

    prctl = ctypes.CDLL(None, use_errno=True).prctl
    pr_set_pdeathsig, sigterm = 1, int(signal.SIGTERM)
    return lambda: prctl(pr_set_pdeathsig, sigterm)


def wait_reporting(proc, err_path, scratch, k, progress):
    """Waits for rollguard, reporting the runs its journal holds."""
    total = None
    while True:
        try:
            proc.wait(timeout=REPORT_EVERY_S)
            return
        except subprocess.TimeoutExpired:
            pass
        if total is None:
            # rollguard's first stderr line off a terminal:
            # "... shard K/N — M of T runs on J jobs".
            m = re.search(r"shard \d+/\d+ \S+ (\d+) of \d+ runs on", tail(err_path, 5))
            total = int(m.group(1)) if m else None
        lines = count_lines(os.path.join(scratch, JOURNAL))
        if lines:
            progress.report.remote(k, lines - 1, total)  # the header is line 1


class Progress:
    """Runs done per shard, as the running shards report them."""

    def __init__(self):
        self.runs = {}

    def report(self, k, done, total):
        self.runs[k] = (done, total)

    def get(self):
        return dict(self.runs)


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Run a rollguard campaign as N shards on Ray and merge them "
        "(README: Sharded campaigns on Ray).")
    p.add_argument("--address", default="local",
                   help="`local` starts Ray on this machine (loopback only); `auto` joins the "
                   "cluster `ray start` made here; HOST:PORT joins that cluster's head "
                   "[default: local]")
    p.add_argument("--num-cpus", type=int,
                   help="with --address local: CPUs Ray may use [default: all]")
    p.add_argument("--shards", type=int,
                   help="number of shards N [default: the cluster's CPUs / --cpus-per-shard]")
    p.add_argument("--cpus-per-shard", type=int, default=1,
                   help="CPUs reserved per shard, and its rollguard --jobs [default: 1]")
    p.add_argument("--retries", type=int, default=2,
                   help="times a failed shard is run again [default: 2]")
    p.add_argument("--rollguard", default="rollguard",
                   help="the rollguard binary, at this path on every node [default: rollguard "
                   "on PATH]")
    p.add_argument("--out", required=True, help="folder for the merged campaign")
    p.add_argument("--parts", help="folder for the partials [default: OUT.parts]")
    g = p.add_argument_group("passed to every shard (rollguard campaign --help)")
    g.add_argument("--scenario")
    g.add_argument("--monitor")
    g.add_argument("--trials")
    g.add_argument("--counterfactual", action="store_true")
    g.add_argument("--counterfactual-horizon-s")
    a = p.parse_args(argv)
    for name in ("num_cpus", "shards", "cpus_per_shard"):
        v = getattr(a, name)
        if v is not None and v < 1:
            p.error(f"--{name.replace('_', '-')}: expected a whole number > 0, found {v}")
    if a.retries < 0:
        p.error(f"--retries: expected a whole number >= 0, found {a.retries}")
    return a


def campaign_args(a):
    out = []
    for flag in ("scenario", "monitor", "trials", "counterfactual_horizon_s"):
        v = getattr(a, flag)
        if v is not None:
            out += ["--" + flag.replace("_", "-"), v]
    if a.counterfactual:
        out.append("--counterfactual")
    return out


def say(msg):
    print(f"ray_campaign: {msg}", file=sys.stderr, flush=True)


def main(argv):
    a = parse_args(argv)
    rollguard = shutil.which(a.rollguard)
    if rollguard is None:
        say(f"--rollguard: `{a.rollguard}` is not an executable (build it: cargo build "
            "--release -p rollguard)")
        return 2
    rollguard = os.path.abspath(rollguard)
    cwd = os.getcwd()
    args = campaign_args(a)
    scenario_text = b""
    if a.scenario is not None:
        try:
            with open(a.scenario, "rb") as f:
                scenario_text = f.read()
        except OSError as e:
            say(f"--scenario: cannot read {a.scenario}: {e}")
            return 2
    parts_root = a.parts or os.path.normpath(a.out) + ".parts"

    try:
        import ray
    except ImportError:
        say("Ray is not installed here: pip install ray")
        return 2

    def plan(n):
        """The stamp a kept partial must carry, the partials' folders, and
        the shards still to run."""
        stamp = {"rollguard": rollguard, "cwd": cwd, "campaign": args, "shards": n,
                 "scenario_sha256": hashlib.sha256(scenario_text).hexdigest()}
        dirs = {k: os.path.join(parts_root, f"part-{k}-of-{n}") for k in range(1, n + 1)}
        return stamp, dirs, [k for k in dirs if not kept(dirs[k], stamp)]

    if a.shards is not None:
        stamp, part_dirs, todo = plan(a.shards)
        if not todo:
            say(f"all {a.shards} partials are already in {parts_root}")
            return merge(rollguard, part_dirs, a.out, cwd)
    if a.address == "local":
        # Loopback addresses: a laptop's Ray needs no network.
        ray.init(address="local", num_cpus=a.num_cpus, include_dashboard=False,
                 _node_ip_address="127.0.0.1", log_to_driver=False)
    else:
        if a.num_cpus is not None:
            say("--num-cpus is for --address local; a cluster's CPUs are set by `ray start`")
            return 2
        ray.init(address=a.address, log_to_driver=False)
    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < a.cpus_per_shard:
        say(f"the cluster has {cpus} CPUs, fewer than --cpus-per-shard {a.cpus_per_shard}")
        return 2
    n = a.shards or max(1, cpus // a.cpus_per_shard)
    stamp, part_dirs, todo = plan(n)
    key = hashlib.sha256(json.dumps(stamp, sort_keys=True).encode()).hexdigest()[:16]
    say(f"{n} shards on {cpus} CPUs ({a.cpus_per_shard} per shard), {n - len(todo)} already in "
        f"{parts_root}; binary {rollguard}")

    progress = ray.remote(num_cpus=0)(Progress).remote()
    task = ray.remote(run_shard).options(
        num_cpus=a.cpus_per_shard, max_retries=a.retries, retry_exceptions=[ShardCrashed])
    pending = {task.remote(k, n, rollguard, args, a.cpus_per_shard, cwd, key, progress): k
               for k in todo}
    done, failed = n - len(todo), {}
    tty = sys.stderr.isatty()
    last_line, last_text = 0.0, ""
    started = time.monotonic()
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=REPORT_EVERY_S)
        for ref in ready:
            k = pending.pop(ref)
            try:
                r = ray.get(ref)
            except ray.exceptions.TaskCancelledError:
                failed[k] = ("cancelled", f"shard {k}/{n}: cancelled after a refusal\n")
                continue
            except ray.exceptions.RayTaskError as e:
                if isinstance(e.cause, ShardRefused):
                    failed[k] = ("refused", str(e.cause))
                    # The same arguments fail in every shard: stop the others.
                    for other in pending:
                        ray.cancel(other)
                elif isinstance(e.cause, ShardCrashed):
                    failed[k] = ("crashed", str(e.cause))
                else:
                    failed[k] = ("crashed", f"shard {k}/{n}: {e}\n")
                continue
            except ray.exceptions.RayError as e:  # the worker or its node died
                failed[k] = ("crashed", f"shard {k}/{n}: {type(e).__name__}: {e}\n")
                continue
            write_part(part_dirs[k], r, stamp)
            done += 1
        runs = ray.get(progress.get.remote())
        runs_done = sum(d for d, _ in runs.values())
        totals = [t for _, t in runs.values()]
        runs_text = (f"{runs_done}/{sum(totals)} runs of the shards started"
                     if totals and None not in totals else f"{runs_done} runs")
        text = (f"{done}/{n} shards done, {runs_text}"
                + (f", {len(failed)} failed" if failed else "")
                + f", {time.monotonic() - started:.0f} s")
        now = time.monotonic()
        if tty:
            print(f"\rray_campaign: {text}\x1b[K", end="", file=sys.stderr, flush=True)
        elif text.split(", ")[0] != last_text.split(", ")[0] or now - last_line >= LINE_EVERY_S:
            say(text)
            last_line, last_text = now, text
    if tty:
        print(file=sys.stderr)
    if failed:
        for k in sorted(failed):
            kind, msg = failed[k]
            how = {"crashed": f"failed in {a.retries + 1} attempts",
                   "refused": "was refused (not retried)", "cancelled": "was cancelled"}[kind]
            say(f"shard {k} of {n} {how}: {msg.rstrip()}")
        refused = any(kind == "refused" for kind, _ in failed.values())
        kept_text = (f"; the {done} finished partials are kept in {parts_root}: rerun the same "
                     "command to run only the others" if done else "")
        say(f"shard{'s' if len(failed) > 1 else ''} {', '.join(map(str, sorted(failed)))} of {n} "
            f"failed; nothing merged{kept_text}")
        ray.shutdown()
        return 2 if refused else 1
    ray.shutdown()
    return merge(rollguard, part_dirs, a.out, cwd)


def merge(rollguard, part_dirs, out, cwd):
    """`rollguard campaign merge`, its output and messages shown as they are."""
    say(f"merging {len(part_dirs)} partials into {out}")
    argv = [rollguard, "campaign", "merge", *part_dirs.values(), "--out", out]
    return subprocess.run(argv, cwd=cwd).returncode


def kept(folder, stamp):
    """Whether `folder` holds a finished partial this command line made."""
    try:
        with open(os.path.join(folder, STAMP)) as f:
            made_by = json.load(f).get("made_by")
    except (OSError, ValueError, AttributeError):
        return False
    return made_by == stamp and os.path.exists(os.path.join(folder, "manifest.json"))


def write_part(folder, result, stamp):
    """A returned partial into `folder`, the manifest last, each file
    renamed into place once written, then the stamp."""
    files = result["files"]
    os.makedirs(folder, exist_ok=True)
    stamp_path = os.path.join(folder, STAMP)
    if os.path.exists(stamp_path):
        os.remove(stamp_path)
    old = os.path.join(folder, "manifest.json")
    if os.path.exists(old):
        os.remove(old)
    for name in PART_FILES:
        tmp = os.path.join(folder, name + ".tmp")
        with open(tmp, "wb") as f:
            f.write(files[name])
        os.replace(tmp, os.path.join(folder, name))
    with open(stamp_path, "w") as f:
        json.dump({"made_by": stamp, "ran_on": {"node": result["node"], "pid": result["pid"]}},
                  f, indent=1, sort_keys=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

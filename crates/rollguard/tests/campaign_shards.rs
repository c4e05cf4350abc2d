//! `rollguard campaign --shard K/N` and `rollguard campaign merge`, as a
//! user (or a job array) runs them.

mod common;
use common::{read, rollguard, tiny, untimed_csv, untimed_summary};

use std::path::{Path, PathBuf};

use serde_json::Value;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rg-shards-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const MODES: &str = "off,brake";

/// Runs `campaign` on `scenario` with `extra` options; asserts success.
fn campaign(scenario: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "campaign",
        "--scenario",
        scenario.to_str().unwrap(),
        "--monitor",
        MODES,
        "--jobs",
        "1",
        "--counterfactual",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let (code, stdout, err) = rollguard(&args);
    assert_eq!(code, 0, "{args:?}: {err}");
    stdout
}

fn shard(scenario: &Path, out: &Path, k: usize, n: usize) -> String {
    campaign(scenario, out, &["--shard", &format!("{k}/{n}")])
}

fn merge(parts: &[&Path], out: &Path) -> (i32, String, String) {
    let mut args = vec!["campaign", "merge"];
    args.extend(parts.iter().map(|p| p.to_str().unwrap()));
    args.extend(["--out", out.to_str().unwrap()]);
    rollguard(&args)
}

#[test]
fn merged_shards_equal_a_one_process_run_field_for_field_timing_aside() {
    let d = scratch("equal");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2023)).unwrap();
    let one = d.join("one");
    campaign(&sc, &one, &[]);
    let parts: Vec<PathBuf> = (1..=3).map(|k| d.join(format!("part{k}"))).collect();
    // Out of order on purpose: the shards' order on the command line must
    // not matter.
    for k in [3, 1, 2] {
        shard(&sc, &parts[k - 1], k, 3);
    }
    let merged = d.join("merged");
    let (code, _, err) = merge(&[&parts[1], &parts[2], &parts[0]], &merged);
    assert_eq!(code, 0, "{err}");

    let (a, b) = (untimed_summary(&one), untimed_summary(&merged));
    assert_eq!(a, b);
    // The scenario is not trivial: the unmonitored run rolled, the monitors
    // intervened and the counterfactual scored the onsets.
    assert!(a["modes"]["off"]["rollovers"].as_u64().unwrap() >= 1, "{a}");
    assert!(
        a["modes"]["brake"]["onsets_scored"].as_u64().unwrap() >= 1,
        "{a}"
    );
    assert_eq!(a["modes"]["off"]["runs"], 2);
    assert_eq!(untimed_csv(&one), untimed_csv(&merged));
    for svg in ["rollovers.svg", "trajectory.svg", "timeline.svg"] {
        assert_eq!(read(&one.join(svg)), read(&merged.join(svg)), "{svg}");
    }
    // The CPU time is the shards' runs, summed: present, positive.
    let t: Value = serde_json::from_str(&read(&merged.join("summary.json"))).unwrap();
    assert_eq!(t["timing"]["jobs"], 3);
    assert!(t["timing"]["cpu_s"].as_f64().unwrap() > 0.0);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_finished_shard_is_skipped_and_a_crashed_one_resumes_to_the_same_partial() {
    let d = scratch("repeat");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2023)).unwrap();
    let part = d.join("part");
    shard(&sc, &part, 1, 3);
    let files = ["manifest.json", "runs.jsonl", "timing.json"];
    let before: Vec<String> = files.iter().map(|f| read(&part.join(f))).collect();
    // Rerun into the same folder: skipped, nothing rewritten (the timing,
    // which a rerun would change, is the same bytes).
    let said = shard(&sc, &part, 1, 3);
    assert!(said.contains("already finished"), "{said}");
    let again: Vec<String> = files.iter().map(|f| read(&part.join(f))).collect();
    assert_eq!(before, again);
    // A crashed shard (no manifest, a torn runs file) reruns, to the same
    // runs and manifest.
    std::fs::remove_file(part.join("manifest.json")).unwrap();
    std::fs::write(part.join("runs.jsonl"), "{\"torn").unwrap();
    let said = shard(&sc, &part, 1, 3);
    assert!(!said.contains("already finished"), "{said}");
    assert_eq!(read(&part.join("manifest.json")), before[0]);
    assert_eq!(read(&part.join("runs.jsonl")), before[1]);
    // A shard killed midway resumes from its journal: the runs it
    // finished are not run again (the journalled wall time, made up here,
    // survives), a torn last line is dropped, the partial is the same.
    let manifest: Value = serde_json::from_str(&before[0]).unwrap();
    let timing: Value = serde_json::from_str(&before[2]).unwrap();
    let mut header = manifest.clone();
    header["runs_fnv1a64"] = "".into();
    let first_run: Value = serde_json::from_str(before[1].lines().next().unwrap()).unwrap();
    let journal = format!(
        "{header}\n{}\n{{\"item\": {}, \"wal",
        serde_json::json!({"item": manifest["items"][0], "wall_s": 123.5, "run": first_run}),
        manifest["items"][1]
    );
    assert!(timing["run_wall_s"].as_array().unwrap().len() >= 2);
    std::fs::remove_file(part.join("manifest.json")).unwrap();
    std::fs::remove_file(part.join("runs.jsonl")).unwrap();
    std::fs::write(part.join("runs.journal.jsonl"), journal).unwrap();
    let (code, _, err) = rollguard(&[
        "campaign",
        "--scenario",
        sc.to_str().unwrap(),
        "--monitor",
        MODES,
        "--jobs",
        "1",
        "--counterfactual",
        "--shard",
        "1/3",
        "--out",
        part.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("1 of them done before (journal)"), "{err}");
    assert_eq!(read(&part.join("manifest.json")), before[0]);
    assert_eq!(read(&part.join("runs.jsonl")), before[1]);
    let timing: Value = serde_json::from_str(&read(&part.join("timing.json"))).unwrap();
    assert_eq!(timing["run_wall_s"][0], 123.5);
    assert!(!part.join("runs.journal.jsonl").exists());
    // Another shard into the same folder is refused, not overwritten.
    let (code, _, err) = rollguard(&[
        "campaign",
        "--scenario",
        sc.to_str().unwrap(),
        "--monitor",
        MODES,
        "--counterfactual",
        "--shard",
        "2/3",
        "--out",
        part.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("the shard is 1/3 there, 2/3 here"), "{err}");
    assert_eq!(read(&part.join("manifest.json")), before[0]);
    std::fs::remove_dir_all(&d).ok();
}

/// A shard launched twice into one folder (a job submitted twice, a requeue
/// while the first still runs): the second waits on `shard.lock` for the
/// first instead of running the same work beside it, then skips the shard
/// the first finished, or runs it if the first died without finishing.
#[test]
fn a_second_run_of_a_shard_waits_for_the_first_then_skips_or_resumes() {
    use std::io::{BufRead, BufReader, Write};
    use std::process::{Command, Stdio};
    let d = scratch("lock");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2023)).unwrap();
    let reference = d.join("reference");
    cheap_shard(&sc, &reference, 1, 2);
    let files = ["manifest.json", "runs.jsonl"];
    let want: Vec<String> = files.iter().map(|f| read(&reference.join(f))).collect();
    // `first_finishes`: what the first holder does before it lets go.
    for first_finishes in [true, false] {
        let part = d.join(format!("part-{first_finishes}"));
        std::fs::create_dir_all(&part).unwrap();
        // This test is the first run: it holds the lock, with a pid inside.
        let mut held = std::fs::File::create(part.join("shard.lock")).unwrap();
        held.lock().unwrap();
        writeln!(held, "999999").unwrap();
        let mut second = Command::new(env!("CARGO_BIN_EXE_rollguard"))
            .args(cheap_shard_args(&sc, &part, 1, 2))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = BufReader::new(second.stderr.take().unwrap());
        let mut said = String::new();
        err.read_line(&mut said).unwrap();
        assert!(
            said.contains("is being run by another process (pid 999999); waiting"),
            "{said}"
        );
        // It ran nothing while it waited.
        assert!(!part.join("manifest.json").exists());
        assert!(!part.join("runs.journal.jsonl").exists());
        if first_finishes {
            for f in files.iter().chain(&["timing.json"]) {
                std::fs::copy(reference.join(f), part.join(f)).unwrap();
            }
        }
        drop(held);
        let out = second.wait_with_output().unwrap();
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
        assert!(out.status.success(), "{rest}");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            stdout.contains("already finished"),
            first_finishes,
            "{stdout}{rest}"
        );
        let got: Vec<String> = files.iter().map(|f| read(&part.join(f))).collect();
        assert_eq!(got, want);
        // The lock names the last holder; it is free again.
        let lock = std::fs::File::open(part.join("shard.lock")).unwrap();
        assert!(lock.try_lock().is_ok());
    }
    std::fs::remove_dir_all(&d).ok();
}

/// The arguments of a shard of `off` only: the cheapest partials.
fn cheap_shard_args(sc: &Path, out: &Path, k: usize, n: usize) -> Vec<String> {
    let (sc, out) = (sc.to_str().unwrap(), out.to_str().unwrap());
    [
        "campaign",
        "--scenario",
        sc,
        "--monitor",
        "off",
        "--jobs",
        "1",
    ]
    .into_iter()
    .map(String::from)
    .chain([
        "--shard".into(),
        format!("{k}/{n}"),
        "--out".into(),
        out.into(),
    ])
    .collect()
}

/// Shards of `off` only: the cheapest partials, for the refusals.
fn cheap_shard(sc: &Path, out: &Path, k: usize, n: usize) {
    let args = cheap_shard_args(sc, out, k, n);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, _, err) = rollguard(&args);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn merge_reports_missing_and_repeated_shards_by_number_and_writes_nothing() {
    let d = scratch("missing");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2023)).unwrap();
    let p1 = d.join("p1");
    cheap_shard(&sc, &p1, 1, 3);
    let merged = d.join("merged");
    let (code, _, err) = merge(&[&p1], &merged);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing shards 2, 3 of 3"), "{err}");
    let (code, _, err) = merge(&[&p1, &p1], &merged);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("shard 1/3 is given twice"), "{err}");
    assert!(!merged.join("summary.json").exists());
    // A folder that is not a finished shard (no manifest) is named.
    let empty = d.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, _, err) = merge(&[&p1, &empty], &merged);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("empty") && err.contains("not finished"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn merge_refuses_a_shard_of_another_scenario_and_says_which_field_and_folder() {
    let d = scratch("other");
    let (a, b) = (d.join("a.toml"), d.join("b.toml"));
    std::fs::write(&a, tiny(2023)).unwrap();
    std::fs::write(&b, tiny(7)).unwrap();
    let (p1, p2) = (d.join("p1"), d.join("p2"));
    cheap_shard(&a, &p1, 1, 2);
    cheap_shard(&b, &p2, 2, 2);
    let merged = d.join("merged");
    let (code, _, err) = merge(&[&p1, &p2], &merged);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("scenario's text hash"), "{err}");
    assert!(err.contains("p2") && err.contains("p1"), "{err}");
    assert!(!merged.join("summary.json").exists());
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn shard_values_outside_one_to_n_exit_2_before_any_run() {
    for bad in ["0/3", "4/3", "3", "x/y", "1/0"] {
        let (code, _, err) = rollguard(&["campaign", "--shard", bad, "--out", "/nonexistent/x"]);
        assert_eq!(code, 2, "{bad}: {err}");
        assert!(err.contains("--shard: expected K/N"), "{bad}: {err}");
    }
}

#[test]
fn a_shard_names_the_build_that_version_prints() {
    // The identity merge compares is the one a user can ask the binary
    // for: `rollguard --version` before submitting a job array tells which
    // partials it will merge.
    let (code, version, err) = rollguard(&["--version"]);
    assert_eq!(code, 0, "{err}");
    let version = version.trim();
    assert!(
        version.starts_with(&format!("rollguard {} (", env!("CARGO_PKG_VERSION"))),
        "{version}"
    );
    let d = scratch("version");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2023)).unwrap();
    let part = d.join("part1");
    cheap_shard(&sc, &part, 1, 2);
    let manifest: Value = serde_json::from_str(&read(&part.join("manifest.json"))).unwrap();
    assert_eq!(manifest["build"].as_str(), Some(version));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn status_counts_finished_and_journalled_runs_and_tells_running_from_stopped() {
    let d = scratch("status");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2023)).unwrap();
    let (p1, p2, p3) = (d.join("p1"), d.join("p2"), d.join("p3"));
    cheap_shard(&sc, &p1, 1, 3);
    // Shard 2 killed after its one run: its journal (the manifest, the run,
    // a torn line), as a running shard leaves it.
    cheap_shard(&sc, &p2, 2, 3);
    let manifest: Value = serde_json::from_str(&read(&p2.join("manifest.json"))).unwrap();
    let run: Value =
        serde_json::from_str(read(&p2.join("runs.jsonl")).lines().next().unwrap()).unwrap();
    let mut header = manifest.clone();
    header["runs_fnv1a64"] = "".into();
    let line = serde_json::json!({"item": manifest["items"][0], "wall_s": 1.5, "run": run});
    std::fs::write(
        p2.join("runs.journal.jsonl"),
        format!("{header}\n{line}\n{{\"item\": 9, \"wa"),
    )
    .unwrap();
    for f in ["manifest.json", "runs.jsonl", "timing.json"] {
        std::fs::remove_file(p2.join(f)).unwrap();
    }
    let status = |dirs: &[&Path], json: bool| {
        let mut args = vec!["campaign", "status"];
        args.extend(dirs.iter().map(|p| p.to_str().unwrap()));
        if json {
            args.push("--json");
        }
        rollguard(&args)
    };
    // p3 does not exist yet (shard 3 not started).
    let (code, out, err) = status(&[&p1, &p2, &p3], false);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("campaign `tiny` (seed 2023), --monitor off, 3 shards"),
        "{out}"
    );
    assert!(
        out.contains("shards: 1 finished, 1 under way, 1 not started or not given"),
        "{out}"
    );
    assert!(
        out.contains("shard 2/3 under way, 1 of 1 runs, stopped (rerun"),
        "{out}"
    );
    assert!(out.contains("not started or not given: shards 3"), "{out}");
    assert!(out.contains("runs: 2 of 2 done"), "{out}");
    assert!(out.contains("off: 2 of 2 runs, "), "{out}");
    // The same as JSON, with shard 2's lock held as a running shard holds
    // it: running, not stopped.
    let lock = std::fs::File::create(p2.join("shard.lock")).unwrap();
    lock.lock().unwrap();
    let (code, out, err) = status(&[&p1, &p2], true);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["items_done"], 2, "{v}");
    assert_eq!(v["items_total"], 2, "{v}");
    assert_eq!(v["shards"][0]["state"], "finished", "{v}");
    assert_eq!(v["shards"][1]["state"], "running", "{v}");
    assert_eq!(v["shards"][1]["runs"], 1, "{v}");
    assert_eq!(v["shards_not_seen"], serde_json::json!([3]), "{v}");
    assert_eq!(v["modes"]["off"]["runs"], 2, "{v}");
    let rolled = v["modes"]["off"]["rollovers"].as_u64().unwrap();
    assert_eq!(
        v["modes"]["off"]["rolled_trials"].as_array().unwrap().len() as u64,
        rolled,
        "{v}"
    );
    drop(lock);
    // A shard of another campaign among them is refused, naming the field.
    let other = d.join("other.toml");
    std::fs::write(&other, tiny(7)).unwrap();
    let p_other = d.join("p-other");
    cheap_shard(&other, &p_other, 3, 3);
    let (code, _, err) = status(&[&p1, &p_other], false);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("scenario's text hash") && err.contains("p-other"),
        "{err}"
    );
    // Once every shard is finished, status says what the merged summary
    // says: the same rollovers, intervening fraction and groups.
    cheap_shard(&sc, &p2, 2, 3);
    cheap_shard(&sc, &p3, 3, 3);
    let merged = d.join("merged");
    let (code, _, err) = merge(&[&p1, &p2, &p3], &merged);
    assert_eq!(code, 0, "{err}");
    let summary: Value = serde_json::from_str(&read(&merged.join("summary.json"))).unwrap();
    let (code, out, err) = status(&[&p1, &p2, &p3], true);
    assert_eq!(code, 0, "{err}");
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["shards_not_seen"], serde_json::json!([]), "{v}");
    for field in [
        "runs",
        "rollovers",
        "rollover_rate_upper_95",
        "intervention_fraction",
        "max_tilt_deg",
    ] {
        assert_eq!(
            v["modes"]["off"][field], summary["modes"]["off"][field],
            "{field}: {v}"
        );
    }
    for group in ["by_platform", "by_slope_deg", "by_told_grip"] {
        let (ours, theirs) = (&v[group], &summary[group]);
        let groups = theirs.as_object().unwrap();
        assert!(!groups.is_empty(), "{group}: {summary}");
        assert_eq!(
            ours.as_object().unwrap().len(),
            groups.len(),
            "{group}: {v}"
        );
        for (name, per_mode) in groups {
            for field in [
                "runs",
                "rollovers",
                "rollover_rate_upper_95",
                "intervention_fraction",
            ] {
                assert_eq!(
                    ours[name]["off"][field], per_mode["off"][field],
                    "{group} {name} {field}"
                );
            }
        }
    }
    std::fs::remove_dir_all(&d).ok();
}

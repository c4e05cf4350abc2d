//! `rollguard campaign --sweep KEY=V1,V2,...`, as a user runs it.

mod common;
use common::{read, rollguard, tiny, untimed_csv, untimed_summary};

use std::path::{Path, PathBuf};

use serde_json::Value;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rg-sweep-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const MODES: &str = "off,brake,limit";

fn campaign(scenario: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut args = vec![
        "campaign",
        "--scenario",
        scenario.to_str().unwrap(),
        "--monitor",
        MODES,
        "--jobs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    rollguard(&args)
}

/// A mode's figures without the fields that time the work.
fn untimed(mut v: Value) -> Value {
    let m = v.as_object_mut().unwrap();
    m.remove("cpu_s").unwrap();
    m.remove("real_time_factor_per_core").unwrap();
    v
}

#[test]
fn a_sweep_value_equals_a_plain_campaign_with_that_value_in_the_scenario() {
    let d = scratch("equal");
    let sc = d.join("tiny.toml");
    let text = tiny(2024);
    std::fs::write(&sc, &text).unwrap();
    let swept = d.join("swept");
    let (code, stdout, err) = campaign(&sc, &swept, &["--sweep", "rho_max=0.7,0.8"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("rho_max"), "{stdout}");

    let top: Value = serde_json::from_str(&read(&swept.join("summary.json"))).unwrap();
    assert_eq!(top["sweep_key"], "rho_max");
    let entries = top["sweep"].as_array().unwrap();
    assert_eq!(entries.len(), 2);
    for (entry, (label, v)) in entries.iter().zip([("0.7", 0.7), ("0.8", 0.8)]) {
        assert_eq!(entry["label"], label);
        assert_eq!(entry["value"].as_f64(), Some(v));
        assert_eq!(entry["settings"]["rho_max"].as_f64(), Some(v));
        assert_eq!(entry["folder"], format!("rho_max={label}"));
        let modes = entry["modes"].as_object().unwrap();
        assert_eq!(modes.keys().collect::<Vec<_>>(), ["brake", "limit"]);
        for m in modes.values() {
            for key in [
                "rollover_rate",
                "rollover_rate_upper_95",
                "progress_vs_off",
                "waypoints_vs_off",
                "intervention_fraction",
                "needless_onsets_per_min",
            ] {
                assert!(m.get(key).is_some(), "{key} missing: {m}");
            }
        }
        assert!(swept.join(format!("rho_max={label}/runs.csv")).is_file());
    }
    // Off is one reference for every value; the monitored figures move.
    assert_eq!(top["off"]["runs"], 2);
    let figures = |e: &Value| {
        ["brake", "limit"].map(|m| {
            (
                e["modes"][m]["intervention_fraction"].clone(),
                e["modes"][m]["progress_vs_off"].clone(),
            )
        })
    };
    assert_ne!(figures(&entries[0]), figures(&entries[1]));

    // The same value written into the scenario's [monitor] table.
    let sc07 = d.join("tiny07.toml");
    std::fs::write(
        &sc07,
        text.replace("[monitor]\n", "[monitor]\nrho_max = 0.7\n"),
    )
    .unwrap();
    let plain = d.join("plain");
    let (code, _, err) = campaign(&sc07, &plain, &[]);
    assert_eq!(code, 0, "{err}");
    let value_dir = swept.join("rho_max=0.7");
    assert_eq!(untimed_csv(&value_dir), untimed_csv(&plain));
    assert_eq!(untimed_summary(&value_dir), untimed_summary(&plain));
    let plain_summary: Value = serde_json::from_str(&read(&plain.join("summary.json"))).unwrap();
    for m in ["brake", "limit"] {
        let mut swept_m = untimed(entries[0]["modes"][m].clone());
        swept_m
            .as_object_mut()
            .unwrap()
            .remove("rollover_rate")
            .unwrap();
        assert_eq!(swept_m, untimed(plain_summary["modes"][m].clone()), "{m}");
    }

    // sweep.svg: one point per value per monitored mode, labelled.
    let svg = read(&swept.join("sweep.svg"));
    let texts = rollguard_plot::inspect::texts(&svg);
    for label in ["0.7", "0.8"] {
        let n = texts.iter().filter(|t| t.content == label).count();
        assert_eq!(n, 2, "label {label}: {texts:?}");
    }
    for m in ["brake", "limit"] {
        assert!(texts.iter().any(|t| t.content == m), "legend {m}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_bad_sweep_key_or_value_is_refused_before_anything_runs() {
    let d = scratch("bad");
    let sc = d.join("tiny.toml");
    std::fs::write(&sc, tiny(2024)).unwrap();
    let out = d.join("out");
    for (sweep, names) in [
        (
            "rho_maxx=0.7",
            &["rho_maxx", "unknown field", "rho_max"][..],
        ),
        ("rho_max=0.7,1.5", &["rho_max", "1.5", "must be in"][..]),
        ("rho_max=0.7,fast", &["rho_max", "`fast`", "number"][..]),
        (
            "limit_search_steps=2.5",
            &["limit_search_steps", "2.5", "u8"][..],
        ),
        ("mode=1", &["mode", "numeric"][..]),
        ("rho_max", &["KEY=V1,V2", "`rho_max`"][..]),
    ] {
        let (code, _, err) = campaign(&sc, &out, &["--sweep", sweep]);
        assert_eq!(code, 2, "{sweep}: {err}");
        for n in names {
            assert!(err.contains(n), "{sweep}: `{n}` not in {err}");
        }
        assert!(!out.exists(), "{sweep}: wrote {}", out.display());
    }
    let (code, _, err) = campaign(&sc, &out, &["--sweep", "rho_max=0.7", "--shard", "1/2"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--shard"), "{err}");
    let (code, _, err) = rollguard(&[
        "campaign",
        "--scenario",
        sc.to_str().unwrap(),
        "--monitor",
        "brake",
        "--sweep",
        "rho_max=0.7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("off"), "{err}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}

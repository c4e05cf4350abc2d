//! The Savitzky–Golay filter against scipy.signal.savgol_filter (mode
//! 'interp'), from values scipy computed (tests/python/savgol_reference.py;
//! CI regenerates the fixture with scipy and checks it is unchanged).

use rollguard_calibrate::savgol::savgol_filter;

#[test]
fn matches_scipy_to_1e9() {
    let text = include_str!("data/savgol_reference.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert!(cases.len() >= 30);
    let mut worst = 0.0f64;
    for c in cases {
        let x: Vec<f64> = v["signals"][c["signal"].as_str().unwrap()]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let want: Vec<f64> = c["out"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let w = c["window"].as_u64().unwrap() as usize;
        let o = c["order"].as_u64().unwrap() as usize;
        let d = c["deriv"].as_u64().unwrap() as usize;
        let delta = c["delta"].as_f64().unwrap();
        let got = savgol_filter(&x, w, o, d, delta).unwrap();
        for (i, (g, e)) in got.iter().zip(&want).enumerate() {
            let err = (g - e).abs() / (1.0 + e.abs());
            worst = worst.max(err);
            assert!(
                err < 1e-9,
                "{} w{w} o{o} d{d} at {i}: {g} vs scipy {e}",
                c["signal"]
            );
        }
    }
    println!("worst relative difference from scipy: {worst:e}");
}

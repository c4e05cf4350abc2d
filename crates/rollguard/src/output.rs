//! Shared helpers for parsing numbers and printing decisions.

use rollguard_core::Decision;
use serde_json::{json, Value};

/// A float for JSON: non-finite values become `null`.
pub fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else {
        Value::Null
    }
}

/// The decision as a JSON object.
pub fn decision_json(d: &Decision) -> Value {
    json!({
        "class": d.class.as_str(),
        "action": d.action.as_str(),
        "output": { "v": num(d.output.v_mps), "w": num(d.output.w_radps) },
        "limit_scale": num(d.limit_scale),
        "peak_index": num(d.peak_index),
        "peak_side": d.peak_side.as_str(),
        "output_peak_index": num(d.output_peak_index),
        "index_now": num(d.index_now),
        "index_now_side": d.index_now_side.as_str(),
        "margin": num(d.margin),
        "time_to_limit_s": d.time_to_limit_s.map(num).unwrap_or(Value::Null),
        "reason": d.reason.to_string(),
        "reason_code": d.reason.code(),
    })
}

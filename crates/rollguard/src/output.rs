//! Shared helpers for parsing numbers and printing decisions.

use rollguard_core::{Class, Decision, Side};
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
    let assessed = d.class != Class::Unknown;
    let side = |s: Side| {
        if assessed {
            json!(s.as_str())
        } else {
            Value::Null
        }
    };
    json!({
        "class": d.class.as_str(),
        "action": d.action.as_str(),
        "output": { "v": num(d.output.v_mps), "w": num(d.output.w_radps) },
        "limit_scale": num(d.limit_scale),
        "peak_index": num(d.peak_index),
        "peak_side": side(d.peak_side),
        "output_peak_index": num(d.output_peak_index),
        "index_now": num(d.index_now),
        "index_now_side": side(d.index_now_side),
        "margin": num(d.margin),
        "time_to_limit_s": d.time_to_limit_s.map(num).unwrap_or(Value::Null),
        "reason": d.reason.to_string(),
        "reason_code": d.reason.code(),
        "paper": d.paper.map(|p| json!({
            "v_p": num(p.v_p_mps),
            "w_p": num(p.w_p_radps),
            "ltr_predicted": num(p.ltr_predicted),
            "ltr_critical": num(p.ltr_critical),
            "v_critical": p.v_critical_mps.map(num).unwrap_or(Value::Null),
            "w_critical": p.w_critical_radps.map(num).unwrap_or(Value::Null),
        })).unwrap_or(Value::Null),
    })
}

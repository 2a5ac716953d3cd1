//! Shared by the tests that run `fuse` or `demo`: reading the scores out of
//! report.json (the layout of `skelfuse::formats::report::Report`).

// Each test binary uses only some of these.
#![allow(dead_code)]

use std::fs;
use std::path::Path;

use serde_json::Value;

/// report.json of a results folder.
pub fn read_report(out: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(out.join("report.json")).expect("report.json"))
        .expect("valid JSON")
}

/// (column, RMSE, C) of one method's joint angles.
pub fn scores(report: &Value, method: &str) -> Vec<(String, f64, f64)> {
    scores_in(report, "methods", method)
}

/// (column, RMSE, C) of one method in one table (`methods`, `velocities`).
pub fn scores_in(report: &Value, table: &str, method: &str) -> Vec<(String, f64, f64)> {
    report[table]
        .as_array()
        .expect("a table of methods")
        .iter()
        .find(|m| m["name"] == method)
        .unwrap_or_else(|| panic!("no method {method} in the report's {table}"))["scores"]
        .as_array()
        .expect("scores")
        .iter()
        .map(|s| {
            (
                s["column"].as_str().unwrap_or_default().to_string(),
                s["rmse_deg"].as_f64().unwrap_or(f64::NAN),
                s["pearson_c"].as_f64().unwrap_or(f64::NAN),
            )
        })
        .collect()
}

//! Helpers of the JSON reports.

use serde_json::Value;

/// Adds the keys of `extra` (an object) to `v` (an object).
pub fn merge(v: &mut Value, extra: Value) {
    if let (Some(a), Value::Object(b)) = (v.as_object_mut(), extra) {
        a.extend(b);
    }
}

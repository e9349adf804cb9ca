//! The JSON Schemas of the reports, generated from their typed structs
//! (`schemars`): `docs/report.md` is what `vservo report-schema` prints,
//! and a test keeps it current.

use serde_json::Value;

/// The reports with a schema: (name, the command that writes it, schema).
pub fn schemas() -> Vec<(&'static str, &'static str, Value)> {
    use crate::bench::{BenchReport, RatesReport, ResolutionsReport, SoakReport};
    use vservo_runtime::report::{RunReport, SimReport};
    vec![
        ("run", "vservo run --report FILE", of::<RunReport>()),
        ("sim", "vservo sim --report FILE", of::<SimReport>()),
        (
            "certify",
            "vservo certify --json FILE",
            of::<super::certify::CertifyReport>(),
        ),
        ("bench", "vservo bench --json FILE", of::<BenchReport>()),
        (
            "bench-rates",
            "vservo bench --rates R --json FILE",
            of::<RatesReport>(),
        ),
        (
            "bench-resolution",
            "vservo bench --resolution S --json FILE",
            of::<ResolutionsReport>(),
        ),
        (
            "bench-soak",
            "vservo bench --soak T --json FILE",
            of::<SoakReport>(),
        ),
        (
            "model",
            "vservo model --json FILE",
            of::<super::model::ModelReport>(),
        ),
        (
            "nodes",
            "vservo nodes (standard output)",
            of::<super::tools::NodesReport>(),
        ),
        (
            "doctor",
            "vservo doctor --json FILE",
            of::<crate::doctor::DoctorReport>(),
        ),
    ]
}

/// The schema of report type `T`, every number nullable.
fn of<T: schemars::JsonSchema>() -> Value {
    nullable_numbers(schemars::schema_for!(T).into())
}

/// Every `"type": "number"` becomes `["number", "null"]`: JSON has no NaN
/// or infinity, and the reports write a non-finite value as null.
fn nullable_numbers(mut v: Value) -> Value {
    fn walk(v: &mut Value) {
        match v {
            Value::Object(m) => {
                if m.get("type") == Some(&Value::from("number")) {
                    m.insert("type".into(), serde_json::json!(["number", "null"]));
                } else if let Some(Value::Array(types)) = m.get_mut("type")
                    && types.contains(&Value::from("number"))
                    && !types.contains(&Value::from("null"))
                {
                    types.push(Value::from("null"));
                }
                m.values_mut().for_each(walk);
            }
            Value::Array(a) => a.iter_mut().for_each(walk),
            _ => {}
        }
    }
    walk(&mut v);
    v
}

/// `docs/report.md`.
pub fn markdown() -> String {
    let mut out = String::from(
        "# Report schemas\n\n\
         The JSON Schemas (draft 2020-12) of the reports, generated from the\n\
         structs that write them (`vservo report-schema`; a test fails when\n\
         this file is out of date, and another validates real reports of\n\
         every kind against them). Keys are added, never renamed or dropped.\n\
         Every number may be null: JSON has no NaN or infinity, and a\n\
         non-finite value (‖ψ‖ without a certificate, a margin without a\n\
         limit) is written as null. `vservo bench --json` and `vservo sweep`\n\
         rows are described in [commands.md](commands.md).\n",
    );
    for (name, command, schema) in schemas() {
        out += &format!(
            "\n## {name}\n\nWritten by `{command}`.\n\n```json\n{}\n```\n",
            serde_json::to_string_pretty(&schema).expect("a schema serialises")
        );
    }
    out
}

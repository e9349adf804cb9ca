//! `vservo layout`: a Foxglove layout for a scenario's recordings, built
//! for its arm — one torque path per joint, ‖ψ‖ and the balls on a log
//! scale where the scenario is certified, millimetres and pixels on plots
//! of their own, the image with its overlay and calibration, and the arm
//! in 3-D (with its URDF where it has one).

use std::path::PathBuf;

use serde_json::{Value, json};
use vservo_model::Scenario;

use super::error::{BadInput, Failure};
use vservo_runtime::exit::EXIT_OK;

/// `vservo layout` flags.
#[derive(clap::Args)]
pub struct LayoutArgs {
    /// Built-in scenario name or path to a TOML file.
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Write the layout here (default: standard output); import it in
    /// Foxglove with Layout → Import from file.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One plotted path of `/vservo/plot`.
fn path(field: &str, label: &str) -> Value {
    json!({
        "value": format!("/vservo/plot.{field}"),
        "label": label,
        "enabled": true,
        "timestampMethod": "receiveTime",
    })
}

fn plot(title: &str, paths: Vec<Value>) -> Value {
    json!({
        "title": title,
        "paths": paths,
        "showLegend": true,
        "legendDisplay": "top",
        "isSynced": true,
        "xAxisVal": "timestamp",
    })
}

/// The layout for the recordings of `sc`.
pub fn layout(sc: &Scenario) -> Value {
    let serial = sc.is_serial();
    let n = if serial { sc.serial_n() } else { 2 };
    let certified = vservo_safety::certify(sc).certified();
    let mut frames = serde_json::Map::new();
    let shown = if serial {
        ["slave_camera", "target", "desired_camera"].as_slice()
    } else {
        ["slave_camera", "master_target"].as_slice()
    };
    for f in shown {
        frames.insert(format!("frame:{f}"), json!({ "visible": true }));
    }
    let mut layers = serde_json::Map::new();
    if sc.arm.urdf_xml.is_some() {
        // The file as the recording carries it on /robot_description, its
        // links placed by /tf.
        layers.insert(
            "urdf".into(),
            json!({
                "layerId": "foxglove.Urdf",
                "instanceId": "urdf",
                "label": "robot",
                "visible": true,
                "frameLocked": true,
                "sourceType": "topic",
                "topic": "/robot_description",
                "displayMode": "visual",
                "fallbackColor": "#b0b0b0",
                "order": 1,
            }),
        );
    }
    let psi = if certified {
        plot(
            "log10 ‖ψ‖ against log10 R1, R2 (floored at −6)",
            vec![
                path("log10_psi", "log10 ‖ψ‖"),
                path("log10_r1", "log10 R1"),
                path("log10_r2", "log10 R2"),
            ],
        )
    } else {
        plot(
            "feature error (px): no certificate, the monitor watches this",
            vec![path("feature_error_px", "‖ξd − ξ‖ (px)")],
        )
    };
    let torques = (0..n)
        .map(|i| path(&format!("tau[{i}]"), &format!("τ{} (N·m)", i + 1)))
        .collect();
    json!({
        "configById": {
            "Image!camera": {
                "imageMode": {
                    "imageTopic": "/vservo/camera/image",
                    "calibrationTopic": "/vservo/camera/calibration",
                    "annotations": { "/vservo/camera/annotations": { "visible": true } },
                },
            },
            "3D!arm": {
                "followTf": "world",
                "topics": {
                    "/vservo/scene": { "visible": true },
                    "/vservo/camera/calibration": { "visible": true },
                },
                "transforms": frames,
                "layers": layers,
            },
            "Plot!psi": psi,
            "Plot!tip": plot("tip error (mm)", vec![path("tip_error_mm", "tip error (mm)")]),
            "Plot!features": plot(
                "feature error (px)",
                vec![path("feature_error_px", "‖ξd − ξ‖ (px)")],
            ),
            "Plot!torques": plot(&format!("torques of the {n} joints (N·m)"), torques),
            "Plot!misses": plot(
                "deadline misses (realtime)",
                vec![path("deadline_misses", "misses so far")],
            ),
        },
        "globalVariables": {},
        "userNodes": {},
        "layout": {
            "direction": "row",
            "first": {
                "direction": "column",
                "first": "Image!camera",
                "second": "3D!arm",
                "splitPercentage": 50,
            },
            "second": {
                "direction": "column",
                "first": {
                    "direction": "column",
                    "first": "Plot!psi",
                    "second": "Plot!tip",
                },
                "second": {
                    "direction": "column",
                    "first": {
                        "direction": "column",
                        "first": "Plot!features",
                        "second": "Plot!torques",
                    },
                    "second": "Plot!misses",
                    "splitPercentage": 80,
                },
                "splitPercentage": 40,
            },
            "splitPercentage": 55,
        },
    })
}

/// Runs `vservo layout`.
pub fn run(a: LayoutArgs) -> Result<i32, Failure> {
    let sc = Scenario::load(&a.scenario).map_err(|e| BadInput(e.to_string()))?;
    let text = serde_json::to_string_pretty(&layout(&sc)).expect("a layout serialises") + "\n";
    match &a.out {
        Some(p) => {
            std::fs::write(p, text).map_err(|e| BadInput(format!("--out {}: {e}", p.display())))?
        }
        None => print!("{text}"),
    }
    Ok(EXIT_OK)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layouts in docs/ are what `vservo layout` writes today.
    #[test]
    fn the_layouts_in_the_docs_are_current() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        for (scenario, file) in [
            ("paper", "docs/foxglove-layout.json"),
            ("certified", "docs/foxglove-layout-certified.json"),
            ("puma560-3pt", "docs/foxglove-layout-puma560-3pt.json"),
            ("panda-3pt", "docs/foxglove-layout-panda-3pt.json"),
        ] {
            let want = serde_json::to_string_pretty(&layout(&Scenario::load(scenario).unwrap()))
                .unwrap()
                + "\n";
            let have = std::fs::read_to_string(root.join(file)).unwrap_or_default();
            assert!(
                have == want,
                "{file} is not what `vservo layout --scenario {scenario} --out {file}` writes: run it"
            );
        }
    }

    /// One torque path per joint; the log plot only where there is a
    /// certificate; the URDF layer only for an arm from a file.
    #[test]
    fn the_layout_fits_the_arm() {
        let puma = layout(&Scenario::load("puma560-3pt").unwrap());
        assert_eq!(
            puma["configById"]["Plot!torques"]["paths"]
                .as_array()
                .unwrap()
                .len(),
            6
        );
        assert!(puma["configById"]["3D!arm"]["layers"]["urdf"].is_null());
        let paper = layout(&Scenario::load("paper").unwrap());
        let psi = paper["configById"]["Plot!psi"]["paths"][0]["value"].clone();
        assert_eq!(
            psi, "/vservo/plot.feature_error_px",
            "paper has no certificate"
        );
        let certified = layout(&Scenario::load("certified").unwrap());
        let psi = certified["configById"]["Plot!psi"]["paths"][0]["value"].clone();
        assert_eq!(psi, "/vservo/plot.log10_psi");
        let panda = layout(&Scenario::load("panda-3pt").unwrap());
        assert_eq!(
            panda["configById"]["3D!arm"]["layers"]["urdf"]["topic"],
            "/robot_description"
        );
    }
}

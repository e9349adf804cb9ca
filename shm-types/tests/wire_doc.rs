//! `docs/wire.md` is the contract foreign stages are written from: every
//! sample's table there must give the offsets, sizes and type names the
//! Rust layout has, and every field must be in it.

use std::collections::BTreeMap;
use std::mem::{offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use vservo_shm_types::*;

/// (struct name → (type name, [(offset, size, field)], total size)) from the document.
type Tables = BTreeMap<String, (String, Vec<(usize, usize, String)>, usize)>;

fn tables() -> Tables {
    let text = include_str!("../../docs/wire.md");
    let mut out = Tables::new();
    let mut current: Option<String> = None;
    for line in text.lines() {
        if let Some(h) = line.strip_prefix("### ") {
            // A sample's heading: "### PlantState (`vservo::PlantState::v1`)".
            current = None;
            if let Some((name, rest)) = h.split_once(" (`vservo::") {
                let tname = format!("vservo::{}", rest.trim_end_matches("`)"));
                out.insert(name.to_string(), (tname, Vec::new(), 0));
                current = Some(name.to_string());
            }
        } else if let (Some(c), Some(row)) = (&current, line.strip_prefix("| ")) {
            let cells: Vec<&str> = row.split(" | ").collect();
            if let (Ok(off), Ok(size)) = (cells[0].parse(), cells[1].parse()) {
                let field = cells[2].trim_matches('`').to_string();
                out.get_mut(c).unwrap().1.push((off, size, field));
            }
        } else if let (Some(c), Some(rest)) = (&current, line.strip_prefix("Size ")) {
            let n = rest.split(' ').next().unwrap().parse().unwrap();
            out.get_mut(c).unwrap().2 = n;
            current = None;
        }
    }
    out
}

macro_rules! layout {
    ($t:ty, $($f:ident),+ $(,)?) => {{
        let v: Vec<(usize, usize, String)> = vec![$((
            offset_of!($t, $f),
            {
                let x: $t = bytemuck::Zeroable::zeroed();
                std::mem::size_of_val(&x.$f)
            },
            stringify!($f).to_string(),
        )),+];
        // SAFETY: type_name only returns a static string.
        let tname = unsafe { <$t as ZeroCopySend>::type_name() }.to_string();
        (tname, v, size_of::<$t>())
    }};
}

/// Every sample's layout as Rust has it.
fn rust_layout() -> Tables {
    [
        (
            "PlantState",
            layout!(
                PlantState,
                step,
                t_pub_ns,
                sim_time,
                tick_ns,
                q,
                qd,
                applied_torque,
                torque_rx_ns,
                hold,
                last,
                rejected_torques,
                joints,
                reserved
            ),
        ),
        (
            "GroundTruth",
            layout!(
                GroundTruth,
                step,
                t_pub_ns,
                master_q,
                master_qd,
                master_tip,
                master_tip_dot,
                master_tip_ddot,
                pi,
                pi_dot,
                pi_ddot,
                slave_tip,
                frame_dropped,
                pi_len,
                points,
                master_joints,
                reserved
            ),
        ),
        (
            "FrameHeader",
            layout!(
                FrameHeader,
                step,
                t_pub_ns,
                capture_step,
                width,
                height,
                dropped,
                reserved
            ),
        ),
        (
            "Features",
            layout!(
                Features,
                step,
                t_pub_ns,
                t_frame_rx_ns,
                t_vision_ns,
                points,
                depth,
                valid,
                blobs,
                count,
                reserved
            ),
        ),
        (
            "Torque",
            layout!(
                Torque,
                step,
                t_pub_ns,
                t_features_rx_ns,
                t_ctrl_ns,
                tau,
                saturated,
                held,
                joints,
                reserved
            ),
        ),
        ("Command", layout!(Command, seq, kind, reason)),
        (
            "SupervisorStatus",
            layout!(
                SupervisorStatus,
                step,
                t_pub_ns,
                state,
                reason,
                psi,
                r1,
                r2,
                feature_error,
                tip_error
            ),
        ),
        (
            "Hello",
            layout!(
                Hello,
                role,
                pid,
                protocol,
                state,
                step,
                t_ns,
                deadline_misses,
                cpu_ns,
                published,
                layout,
                scenario
            ),
        ),
    ]
    .into_iter()
    .map(|(n, l)| (n.to_string(), l))
    .collect()
}

#[test]
fn every_sample_is_documented_as_it_is_laid_out() {
    let doc = tables();
    let rust = rust_layout();
    assert_eq!(
        doc.keys().collect::<Vec<_>>(),
        rust.keys().collect::<Vec<_>>(),
        "the samples documented"
    );
    for (name, want) in &rust {
        assert_eq!(&doc[name], want, "{name} in docs/wire.md");
        // The fields cover the sample: no padding, none left out.
        let covered: usize = want.1.iter().map(|f| f.1).sum();
        assert_eq!(covered, want.2, "{name}");
    }
}

#[test]
fn the_documented_protocol_version_is_the_one_spoken() {
    let text = include_str!("../../docs/wire.md");
    assert!(
        text.contains(&format!("The protocol version is **{PROTOCOL_VERSION}**")),
        "docs/wire.md names another protocol version than {PROTOCOL_VERSION}"
    );
}

/// The C header, as cbindgen writes it from the Rust source.
fn generated_header() -> String {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/lib.rs");
    let mut out = Vec::new();
    let mut b = cbindgen::Builder::new();
    // No function uses them, so each sample is asked for by name.
    for t in [
        "PlantState",
        "GroundTruth",
        "FrameHeader",
        "Features",
        "Torque",
        "Command",
        "SupervisorStatus",
        "Hello",
    ] {
        b = b.include_item(t);
    }
    b.with_src(src)
        .with_language(cbindgen::Language::C)
        .with_include_guard("VSERVO_WIRE_H")
        .with_header(
            "/* The vservo wire samples (docs/wire.md), generated by cbindgen from\n \
             * shm-types/src/lib.rs: do not edit. Regenerate with\n \
             * VSERVO_WRITE_HEADER=1 cargo test -p vservo-shm-types --test wire_doc. */",
        )
        .with_no_includes()
        .with_sys_include("stdint.h")
        .generate()
        .expect("cbindgen parses the wire types")
        .write(&mut out);
    String::from_utf8(out).expect("a UTF-8 header")
}

#[test]
fn the_c_header_is_generated_from_the_samples_and_has_their_layout() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let path = root.join("include/vservo_wire.h");
    let header = generated_header();
    if std::env::var_os("VSERVO_WRITE_HEADER").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &header).unwrap();
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == header,
        "include/vservo_wire.h is not what cbindgen makes of shm-types; regenerate it with \
         VSERVO_WRITE_HEADER=1 cargo test -p vservo-shm-types --test wire_doc"
    );
    // A C program prints sizeof and offsetof of every sample and field.
    let rust = rust_layout();
    let dir = std::env::temp_dir().join(format!("vservo-c-layout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut c = String::from(
        "#include <stddef.h>\n#include <stdio.h>\n#include \"vservo_wire.h\"\nint main(void) {\n",
    );
    for (name, (_, fields, _)) in &rust {
        c += &format!("  printf(\"{name} %zu\\n\", sizeof({name}));\n");
        for (_, _, f) in fields {
            c += &format!(
                "  printf(\"{name}.{f} %zu %zu\\n\", offsetof({name}, {f}), sizeof((({name} *)0)->{f}));\n"
            );
        }
    }
    c += "  return 0;\n}\n";
    std::fs::write(dir.join("layout.c"), c).unwrap();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let built = std::process::Command::new(&cc)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(root.join("include"))
        .arg(dir.join("layout.c"))
        .arg("-o")
        .arg(dir.join("layout"))
        .output()
        .unwrap_or_else(|e| panic!("running the C compiler {cc}: {e}"));
    assert!(
        built.status.success(),
        "the header does not compile: {}",
        String::from_utf8_lossy(&built.stderr)
    );
    let out = std::process::Command::new(dir.join("layout"))
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let mut c_layout = BTreeMap::new();
    for line in text.lines() {
        let parts: Vec<&str> = line.split(' ').collect();
        c_layout.insert(parts[0].to_string(), parts[1..].join(" "));
    }
    for (name, (_, fields, size)) in &rust {
        assert_eq!(c_layout[name], size.to_string(), "sizeof({name})");
        for (off, sz, f) in fields {
            assert_eq!(
                c_layout[&format!("{name}.{f}")],
                format!("{off} {sz}"),
                "{name}.{f}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_fingerprinted_layouts_are_the_documented_ones() {
    let rust = rust_layout();
    for (name, fields) in SAMPLE_LAYOUTS {
        let want: Vec<(usize, usize, String)> = fields
            .iter()
            .map(|&(n, o, s)| (o, s, n.to_string()))
            .collect();
        assert_eq!(rust[name].1, want, "{name}");
    }
    // Swapping two fields of the same size changes the fingerprint.
    let mut swapped: Vec<FieldLayout> = SAMPLE_LAYOUTS[0].1.to_vec();
    let (q, qd) = (swapped[4].0, swapped[5].0);
    swapped[4].0 = qd;
    swapped[5].0 = q;
    assert_ne!(
        layout_fingerprint(&swapped),
        layout_fingerprint(SAMPLE_LAYOUTS[0].1)
    );
    let mut theirs = layout_fingerprints();
    assert!(layout_mismatches(ROLE_VISION, &theirs).is_empty());
    // A sample the role does not use is not compared.
    theirs[0] = 0;
    assert!(layout_mismatches(ROLE_VISION, &theirs).is_empty());
    assert_eq!(layout_mismatches(ROLE_PLANT, &theirs).len(), 1);
    theirs[3] ^= 1;
    let wrong = layout_mismatches(ROLE_VISION, &theirs);
    assert_eq!(wrong.len(), 1);
    assert!(
        wrong[0].starts_with("Features (expected step at 0 (8 bytes)"),
        "{}",
        wrong[0]
    );
}

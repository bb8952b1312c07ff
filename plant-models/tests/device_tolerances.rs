//! The fabrication tolerances of each device (`mems_core::device`, SPEC §3.9) are listed in the
//! device's README between the markers below, generated from the table: this test fails when
//! they differ. `UPDATE_README=1 cargo test -p plant-models --test device_tolerances` rewrites
//! the block.
use mems_core::device::{Spread, DEVICES};

const BEGIN: &str = "<!-- tolerances: generated from mems_core::device (plant-models/tests/device_tolerances.rs) -->";
const END: &str = "<!-- end of tolerances -->";

fn table(device: &str) -> String {
    let rows = DEVICES.iter().find(|(d, _)| *d == device).expect("device").1;
    let mut s = format!(
        "{BEGIN}\n| quantity (`device_seed` ≠ 0) | 1σ (each draw truncated at ±3σ) | source |\n|---|---|---|\n"
    );
    for t in rows {
        let spread = match t.spread {
            Spread::Relative(x) => format!("{} %", x * 100.0),
            Spread::Absolute(x) if t.unit == "1" => format!("{x} (absolute)"),
            Spread::Absolute(x) => format!("{x:e} {}", t.unit),
        };
        s += &format!("| `{}` | {spread} | {} |\n", t.key, t.source);
    }
    s + END
}

#[test]
fn each_device_readme_lists_its_tolerances() {
    let mut stale = vec![];
    for (device, _) in DEVICES {
        let path = plant_models::repo_mjcf().join(device).join("README.md");
        let text = std::fs::read_to_string(&path).expect("README");
        let want = table(device);
        let current = match (text.find(BEGIN), text.find(END)) {
            (Some(a), Some(b)) if b > a => Some((a, b + END.len())),
            _ => None,
        };
        if current.map(|(a, b)| &text[a..b]) == Some(want.as_str()) {
            continue;
        }
        if std::env::var_os("UPDATE_README").is_some() {
            let new = match current {
                Some((a, b)) => format!("{}{want}{}", &text[..a], &text[b..]),
                None => format!("{}\n## Fabrication tolerances\n\n{want}\n", text.trim_end()),
            };
            std::fs::write(&path, new).expect("write README");
        } else {
            stale.push(format!("{}:\n{want}", path.display()));
        }
    }
    assert!(
        stale.is_empty(),
        "tolerance tables differ from mems_core::device (UPDATE_README=1 rewrites them):\n{}",
        stale.join("\n\n")
    );
}

//! `ilc report DIR --export mat,npz`: the files load in SciPy (`scipy.io.loadmat`) and NumPy
//! (`numpy.load`), independent readers, and give back every signal and design value to the bit,
//! with its name and unit.
//!
//! The Python half needs `python3` with numpy and scipy: `.ci/run` installs them and sets
//! `ILC_REQUIRE_PYTHON=1` (CI fails rather than skips); elsewhere the test says it skipped it.

use ilc_core::report::{SignalTable, signal_file};
use std::path::Path;
use std::process::Command;

const SCRIPT: &str = r#"
import json, sys
import numpy as np, scipy.io
d = sys.argv[1]
bits = lambda a: np.asarray(a, dtype=np.float64).reshape(-1).view(np.uint64).tolist()
m = scipy.io.loadmat(d + "/run.mat", simplify_cells=True)
z = np.load(d + "/run.npz")
it = m["iterations"]
out = {"mat": {}, "npz": {}, "units": {}, "meta": json.loads(str(z["meta"]))}
for e in it:
    k = int(e["k"])
    for g, chans in e["signals"].items():
        for c, v in chans.items():
            out["mat"][f"{k}/{g}.{c}"] = bits(v)
            out["units"][f"{k}/{g}.{c}"] = e["units"][g][c]
for name in z.files:
    if name != "meta":
        out["npz"][name] = bits(z[name])
ch = m["design"]["channels"]
out["design_b"] = {c: bits(v["b"]) for c, v in ch.items()}
out["run"] = {"robot": m["run"]["robot"], "case": m["run"]["case_label"], "stop": m["run"]["stop"]}
print(json.dumps(out))
"#;

fn python_ok() -> bool {
    Command::new("python3")
        .args(["-c", "import numpy, scipy.io"])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn exports_load_in_scipy_and_numpy_to_the_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/gantry-tau/experiments/case2.toml"),
    )
    .unwrap()
    .replace("iterations = 10", "iterations = 2");
    let file = tmp.path().join("c2.toml");
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("run");
    let ilc = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_ilc")).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    ilc(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let said = ilc(&["report", out.to_str().unwrap(), "--export", "mat,npz"]);
    assert!(said.contains("run.mat") && said.contains("run.npz"), "{said}");
    let mat = std::fs::read(out.join("run.mat")).unwrap();
    assert!(mat.starts_with(b"MATLAB 5.0 MAT-file"));
    // The same folder exports the same bytes (no clock in either file).
    let npz = std::fs::read(out.join("run.npz")).unwrap();
    ilc(&["report", out.to_str().unwrap(), "--export", "npz,mat"]);
    assert_eq!(std::fs::read(out.join("run.mat")).unwrap(), mat);
    assert_eq!(std::fs::read(out.join("run.npz")).unwrap(), npz);
    // --export of a folder that is no run is refused.
    let o = Command::new(env!("CARGO_BIN_EXE_ilc"))
        .args(["report", tmp.path().to_str().unwrap(), "--export", "mat"])
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--export needs a run's folder"));

    if !python_ok() {
        assert!(
            std::env::var_os("ILC_REQUIRE_PYTHON").is_none(),
            "ILC_REQUIRE_PYTHON is set but python3 with numpy and scipy is missing"
        );
        eprintln!("skipped the SciPy / NumPy half: no python3 with numpy and scipy");
        return;
    }
    let o = Command::new("python3")
        .args(["-c", SCRIPT, out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let bits = |x: &serde_json::Value| -> Vec<u64> {
        x.as_array()
            .unwrap_or_else(|| panic!("not an array: {x}"))
            .iter()
            .map(|b| b.as_u64().unwrap())
            .collect()
    };
    let mut compared = 0;
    for k in 0..=2 {
        let t = SignalTable::read(&out.join("signals").join(signal_file(k))).unwrap();
        for (h, col) in t.header.iter().zip(&t.columns) {
            let want: Vec<u64> = col.iter().map(|x| x.to_bits()).collect();
            if h == "t_s" {
                assert_eq!(bits(&v["npz"][format!("iter_{k}/t_s")]), want);
                continue;
            }
            let (name, unit) = h.split_once(" [").unwrap();
            let key = format!("{k}/{name}");
            assert_eq!(bits(&v["mat"][&key]), want, "run.mat {key}");
            assert_eq!(bits(&v["npz"][format!("iter_{k}/{name}")]), want, "run.npz {key}");
            assert_eq!(v["units"][&key], unit.trim_end_matches(']'), "run.mat unit of {key}");
            assert_eq!(
                v["meta"]["units"][name],
                unit.trim_end_matches(']'),
                "run.npz unit of {key}"
            );
            compared += 1;
        }
    }
    assert!(compared >= 3 * 20, "{compared} signals compared");
    let design: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("design.json")).unwrap()).unwrap();
    for (i, ch) in ["x", "y"].iter().enumerate() {
        let b: Vec<u64> = design["identified"]["models"][i]["b"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().to_bits())
            .collect();
        assert_eq!(bits(&v["design_b"][ch]), b, "design.channels.{ch}.b");
    }
    assert_eq!(v["meta"]["design"], design, "run.npz meta.design is design.json");
    assert_eq!(v["run"]["robot"], "gantry-tau");
    assert_eq!(v["run"]["case"], "c2");
    assert_eq!(v["run"]["stop"], "completed");
    let k = bits(&v["npz"]["k"]);
    assert_eq!(k, [0.0f64, 1.0, 2.0].map(f64::to_bits));
}

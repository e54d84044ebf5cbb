//! Every reader of bytes from someone else — a run folder's manifest, staged commit list,
//! checkpoint, report.json and signal tables, a lab's command and log files, an EGM recording
//! and datagram, an experiment file — given mutations of a valid example (`tests/corpus/`) and
//! random bytes: it returns a value or an error, and never panics, hangs or writes outside the
//! folder (issue 29's must-show). Bounded: a fixed number of cases per reader, so CI's time is
//! fixed too (`PROPTEST_CASES` raises it for a longer local run).

use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn corpus(name: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus").join(name)).unwrap()
}

/// A mutation of `seed`: some bytes replaced, a cut, an insertion.
fn mutated(seed: Vec<u8>) -> impl Strategy<Value = Vec<u8>> {
    let n = seed.len().max(1);
    (
        prop::collection::vec((0..n, any::<u8>()), 0..8),
        prop::option::of(0..n),
        prop::option::of((0..n, prop::collection::vec(any::<u8>(), 1..16))),
    )
        .prop_map(move |(flips, cut, insert)| {
            let mut b = seed.clone();
            for (i, v) in flips {
                if i < b.len() {
                    b[i] = v;
                }
            }
            if let Some((i, extra)) = insert
                && i <= b.len()
            {
                b.splice(i..i, extra);
            }
            if let Some(c) = cut {
                b.truncate(c.max(1));
            }
            b
        })
}

fn bytes_of(name: &'static str) -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        3 => mutated(corpus(name)),
        1 => prop::collection::vec(any::<u8>(), 0..256),
    ]
}

fn cases() -> ProptestConfig {
    ProptestConfig {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(64),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn scratch() -> (tempfile::TempDir, PathBuf) {
    let top = tempfile::tempdir().unwrap();
    let run = top.path().join("a").join("run");
    std::fs::create_dir_all(&run).unwrap();
    (top, run)
}

/// Nothing appeared beside the run folder: a folder cannot write outside itself.
fn nothing_outside(top: &Path) {
    let names: Vec<_> = std::fs::read_dir(top)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("a")], "{names:?}");
    let inner: Vec<_> = std::fs::read_dir(top.join("a"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(inner, vec![std::ffi::OsString::from("run")], "{inner:?}");
}

proptest! {
    #![proptest_config(cases())]

    #[test]
    fn a_manifest_from_anyone(b in bytes_of("manifest.json")) {
        let (top, run) = scratch();
        std::fs::create_dir_all(run.join(".ilc")).unwrap();
        std::fs::write(run.join(".ilc/manifest.json"), &b).unwrap();
        if let Ok(mut f) = ilc::core::folder::RunFolder::open(&run, "fuzz") {
            let _ = f.remove_owned();
        }
        nothing_outside(top.path());
    }

    #[test]
    fn a_staged_commit_from_anyone(b in bytes_of("COMMIT")) {
        let (top, run) = scratch();
        let stage = run.join(".ilc/stage");
        std::fs::create_dir_all(stage.join("signals")).unwrap();
        std::fs::write(stage.join("checkpoint.json"), "{}").unwrap();
        std::fs::write(stage.join("signals/iter_0.csv"), "t_s\n0\n").unwrap();
        std::fs::write(stage.join("COMMIT"), &b).unwrap();
        let _ = ilc::core::folder::RunFolder::open(&run, "fuzz");
        nothing_outside(top.path());
    }

    #[test]
    fn a_checkpoint_from_anyone(b in bytes_of("checkpoint.json")) {
        let (_top, run) = scratch();
        let p = run.join("checkpoint.json");
        std::fs::write(&p, &b).unwrap();
        let _ = ilc::core::Checkpoint::load(&p);
    }

    #[test]
    fn a_report_from_anyone(b in bytes_of("report.json")) {
        let (_top, run) = scratch();
        let p = run.join("report.json");
        std::fs::write(&p, &b).unwrap();
        let _ = ilc::core::report::Report::load(&p);
    }

    #[test]
    fn a_signal_table_from_anyone(b in bytes_of("iter_0.csv")) {
        let (_top, run) = scratch();
        let p = run.join("iter_0.csv");
        std::fs::write(&p, &b).unwrap();
        let _ = ilc::core::report::SignalTable::read(&p);
    }

    #[test]
    fn a_command_file_from_anyone(b in bytes_of("command_0.csv")) {
        let (_top, run) = scratch();
        let p = run.join("command_0.csv");
        std::fs::write(&p, &b).unwrap();
        let _ = ilc::core::file_plant::read_command(&p);
    }

    #[test]
    fn a_lab_log_from_anyone(b in bytes_of("command_0.csv")) {
        // A log has the command file's shape: a header of `# key = value` lines, then a table.
        let (_top, run) = scratch();
        let cmd_path = run.join("command_0.csv");
        std::fs::write(&cmd_path, corpus("command_0.csv")).unwrap();
        let cmd = ilc::core::file_plant::read_command(&cmd_path).unwrap();
        let info = ilc::core::PlantInfo {
            name: "lab".into(),
            sample_time_s: 0.004,
            injection_points: vec![cmd.injection],
            measured: vec![ilc::core::ChannelSpec::new("x", "m")],
            truth: vec![],
        };
        let plant = ilc::core::file_plant::FilePlant::new(&run, info);
        let p = run.join("log_0.csv");
        let text = String::from_utf8_lossy(&b).replace("# ilc command", "# ilc log");
        std::fs::write(&p, text).unwrap();
        let _ = plant.read_log(&p, &cmd);
    }

    #[test]
    fn an_egm_recording_from_anyone(b in bytes_of("head.egmrec")) {
        let (_top, run) = scratch();
        let p = run.join("x.egmrec");
        std::fs::write(&p, &b).unwrap();
        let _ = ilc::egm::EgmPlant::replay(&p);
    }

    #[test]
    fn an_egm_datagram_from_anyone(b in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = ilc::egm::wire::RobotView::decode(&b);
        let _ = ilc::egm::codec::decode_robot(&b);
        let _ = ilc::egm::codec::decode_sensor(&b);
    }

    #[test]
    fn an_experiment_file_from_anyone(b in bytes_of("experiment.toml")) {
        let (_top, run) = scratch();
        let p = run.join("exp.toml");
        std::fs::write(&p, &b).unwrap();
        let registry = ilc::experiment::Registry::new().with(gantry_tau::GantryTauPlugin);
        let _ = ilc::experiment::load(&p, &registry);
    }
}

//! The prost code committed in `src/proto/` is what `proto/*.proto` generates.
//!
//! The generated code is committed so that building the adapter needs only `prost` (a user who
//! never talks to a robot compiles no protobuf toolchain). After editing a .proto file:
//! `ILC_REGENERATE=1 cargo test -p ilc-egm --test generated`.

use std::path::Path;

#[test]
fn the_committed_generated_code_is_current() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = tempfile_dir();
    let descriptors =
        protox::compile(["proto/egm.proto", "proto/sensor.proto"], ["proto"]).expect("the .proto files compile");
    prost_build::Config::new()
        .out_dir(&out)
        .compile_fds(descriptors)
        .expect("prost generates");
    let regenerate = std::env::var_os("ILC_REGENERATE").is_some();
    for file in ["abb.egm.rs", "ilc.sensor.rs"] {
        let fresh = std::fs::read_to_string(out.join(file)).unwrap();
        let committed_path = root.join("src/proto").join(file);
        if regenerate {
            std::fs::write(&committed_path, &fresh).unwrap();
            continue;
        }
        let committed = std::fs::read_to_string(&committed_path).unwrap_or_default();
        assert!(
            committed == fresh,
            "src/proto/{file} is not what the .proto files generate: run \
             `ILC_REGENERATE=1 cargo test -p ilc-egm --test generated` and commit the result"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// A fresh directory under the target's temporary folder (this test's own; removed after).
fn tempfile_dir() -> std::path::PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("egm-generated-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

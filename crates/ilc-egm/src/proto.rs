//! Generated protobuf types (prost, from `proto/*.proto` compiled by protox in `build.rs`).
//! Field documentation lives in the .proto files.

/// ABB EGM, package `abb.egm`.
#[allow(missing_docs, clippy::all)]
pub mod egm {
    include!(concat!(env!("OUT_DIR"), "/abb.egm.rs"));
}

/// This project's external sensor stream, package `ilc.sensor`.
#[allow(missing_docs, clippy::all)]
pub mod sensor {
    include!(concat!(env!("OUT_DIR"), "/ilc.sensor.rs"));
}

//! Compiles the .proto files with protox (pure Rust, no `protoc`) and generates prost types.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let files = ["proto/egm.proto", "proto/sensor.proto"];
    for f in files {
        println!("cargo:rerun-if-changed={f}");
    }
    let descriptors = protox::compile(files, ["proto"])?;
    prost_build::Config::new().compile_fds(descriptors)?;
    Ok(())
}

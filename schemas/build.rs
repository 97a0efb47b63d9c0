//! Compiles the protobuf schemas with protox (pure Rust, no system `protoc`) and prost-build, and
//! writes one self-contained FileDescriptorSet per MCAP schema (the message's file plus every
//! file it imports) into OUT_DIR, embedded by `src/lib.rs`.

use std::path::PathBuf;

/// (schema name, proto file) for every channel schema: the episode file's (sessions) and a
/// recorded camera sequence's (perception).
const SCHEMAS: [(&str, &str); 7] = [
    ("sadp.Frame", "sadp/Frame.proto"),
    ("foxglove.PointCloud", "foxglove/PointCloud.proto"),
    ("foxglove.PoseInFrame", "foxglove/PoseInFrame.proto"),
    ("foxglove.RawImage", "foxglove/RawImage.proto"),
    ("foxglove.Log", "foxglove/Log.proto"),
    (
        "foxglove.CameraCalibration",
        "foxglove/CameraCalibration.proto",
    ),
    ("foxglove.FrameTransform", "foxglove/FrameTransform.proto"),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let files: Vec<&str> = SCHEMAS.iter().map(|(_, f)| *f).collect();

    let fds = protox::compile(&files, ["proto"])?;
    prost_build::Config::new().compile_fds(fds)?;

    for (name, file) in SCHEMAS {
        let mut compiler = protox::Compiler::new(["proto"])?;
        compiler
            .include_imports(true)
            .include_source_info(false)
            .open_file(file)?;
        std::fs::write(
            out.join(format!("{name}.fds")),
            compiler.encode_file_descriptor_set(),
        )?;
    }
    Ok(())
}

//! Wiring from environment variables: the UR5e backend, the camera source `--robot ur5e`
//! takes its target points from, and where the simulator's come from (`SADP_SIM_POINTS`). The driver and perception crates take typed configuration only.
//! [`ENVIRONMENT`] is the one table of every variable `sadp-tui` reads that is not an option's
//! `env=` (those are listed beside their option); `--help` prints it.

pub(crate) mod perception;
pub(crate) mod sim;
pub(crate) mod ur5e;

/// Every environment variable read outside clap, with what it does (shown by `--help`).
pub(crate) const ENVIRONMENT: &[(&str, &str)] = &[
    (
        "SADP_SIM_POINTS",
        "--robot sim: target points from `truth` (default), `camera` (the simulated D435 through perception) or `camera:ideal` (no depth noise)",
    ),
    (
        "SADP_UR_HOST",
        "--robot ur5e: the controller's address (default 127.0.0.1)",
    ),
    (
        "SADP_UR_PORT_BASE",
        "--robot ur5e: dashboard port, RTDE = base + 5, control = base + 6 (default 29999)",
    ),
    (
        "SADP_UR_POINTS",
        "--robot ur5e: target points from `ursim`, `replay:FILE` or `realsense[:SERIAL]`",
    ),
    (
        "SADP_UR_LATE_MS",
        "--robot ur5e: ms without an RTDE package before motion is held (default 100)",
    ),
    (
        "SADP_UR_POWER_ON",
        "--robot ur5e: 1 lets the workstation power the arm on",
    ),
    (
        "SADP_UR_MAX_STEP",
        "--robot ur5e: the largest servo step in metres (0.001..=0.1)",
    ),
    (
        "SADP_UR_GRIPPER",
        "--robot ur5e: `robotiq` (URCap server, position feedback; default) or `digital[:PIN]`",
    ),
    (
        "SADP_UR_PICK",
        "perception: object=index,… picks clusters of the first frame",
    ),
    (
        "SADP_PERCEPTION_MAX_AGE",
        "perception: the stale-frame limit in seconds (default 0.5)",
    ),
    (
        "SADP_CAMERA_CALIBRATION",
        "perception: the eye-to-hand calibration file (JSON)",
    ),
    (
        "SADP_SEGMENTER_URL",
        "perception: an open-vocabulary segmenter (http://…), default off",
    ),
    (
        "SADP_LLM_URL",
        "--planner llm: an OpenAI-compatible endpoint",
    ),
    ("SADP_LLM_MODEL", "--planner llm: the model name"),
    (
        "OPENAI_API_KEY",
        "--planner llm: the key, sent only over https or to a loopback address",
    ),
    (
        "SADP_CONFIG",
        "the planner's config file (default $XDG_CONFIG_HOME/sadp/config.toml)",
    ),
    (
        "SADP_PYTHON",
        "the sidecars' Python (default: the assets' .venv/bin/python, else python3)",
    ),
    (
        "ORT_DYLIB_PATH",
        "libonnxruntime.so (default: the onnxruntime wheel in the assets' .venv)",
    ),
    (
        "SADP_TRAIN",
        "train, export --zarr: the sadp-train executable (train --sadp-train)",
    ),
    (
        "SADP_LEROBOT",
        "export --lerobot, import lerobot: the sadp-lerobot executable (default: the assets' .venv-lerobot)",
    ),
    ("SADP_FONT", "the TrueType font of metrics plots"),
    (
        "RUST_LOG",
        "log filter (default warn,sadp_tui=info); the TUI logs to <data>/logs/sadp-tui.log",
    ),
    (
        "XDG_DATA_HOME",
        "the default data folder is $XDG_DATA_HOME/sadp (else ~/.local/share/sadp)",
    ),
    (
        "XDG_CONFIG_HOME",
        "keymap.toml and config.toml are read from $XDG_CONFIG_HOME/sadp",
    ),
];

/// The `--help` section listing [`ENVIRONMENT`].
pub(crate) fn environment_help() -> String {
    let width = ENVIRONMENT.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    let mut text = String::from("Environment (besides the [env: …] of each option):\n");
    for (name, what) in ENVIRONMENT {
        text += &format!("  {name:width$}  {what}\n");
    }
    text
}

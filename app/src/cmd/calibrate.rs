//! `sadp-tui calibrate`: the guided eye-to-hand calibration (paper §IV-A1, Tsai–Lenz). The arm
//! holds the chessboard through planned poses with a progress bar (optionally confirming each),
//! the camera images it at each, OpenCV detects it and solves, a residual table per pose is
//! printed, and the extrinsic (camera serial, date, residuals) is saved — unless the solve is
//! refused (too few poses with the board, residual above the limits).
//!
//! `--robot sim` uses the simulator with its camera rendering the board (the true camera pose is
//! known, so the error against it is printed too); `--robot ur5e` needs a real camera.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressStyle};
use sadp_perception::calibration::{
    Board, BoardCamera, Calibration, CalibrationError, CalibrationSettings, Detection,
    LiveBoardCamera, MoveSettings, PosePlan, Progress, Sample, Sidecar, SimBoardCamera, capture,
    detect, distance, estimate, plan_poses, rotation_angle,
};
use sadp_robot::camera::{Intrinsics, PinholeCamera};
use sadp_robot::kinematics::{Transform, Ur5eKinematics};

use crate::config::GlobalArgs;
use crate::robots::RobotKind;

/// Which camera images the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum CameraArg {
    /// The simulator's for --robot sim, the RealSense otherwise.
    Auto,
    /// The simulator camera rendering the board at the robot's measured TCP.
    Sim,
    /// The attached RealSense D435.
    Realsense,
}

/// Options of `sadp-tui calibrate` (the robot is the global `--robot`: `sim` or `ur5e`).
#[derive(Debug, clap::Args)]
pub(crate) struct CalibrateArgs {
    /// Camera of the board images.
    #[arg(long, value_enum, default_value_t = CameraArg::Auto)]
    pub(crate) camera: CameraArg,
    /// Where to save the extrinsic [default: <data dir>/calibration/<camera serial>.json].
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Number of board poses.
    #[arg(long, default_value_t = 14)]
    pub(crate) poses: usize,
    /// Fewest poses that must detect the board.
    #[arg(long, default_value_t = 8)]
    pub(crate) min_poses: usize,
    /// Largest accepted RMS translation residual (mm).
    #[arg(long, default_value_t = 5.0)]
    pub(crate) max_residual_mm: f64,
    /// Largest accepted RMS rotation residual (degrees).
    #[arg(long, default_value_t = 1.0)]
    pub(crate) max_residual_deg: f64,
    /// Chessboard inner corners, COLSxROWS (one odd, one even).
    #[arg(long, default_value = "9x6")]
    pub(crate) corners: String,
    /// Chessboard square side (mm).
    #[arg(long, default_value_t = 25.0)]
    pub(crate) square_mm: f64,
    /// TCP offset from the flange along its z axis (m), for planning reachable poses.
    #[arg(long, default_value_t = 0.15)]
    pub(crate) tool_length: f64,
    /// Approximate camera position in the base frame, X,Y,Z (m): the poses face it.
    #[arg(long, default_value = "1.15,0,0.65", value_parser = parse_xyz)]
    pub(crate) camera_at: [f64; 3],
    /// Point the camera looks at, X,Y,Z (m).
    #[arg(long, default_value = "0.45,0,0.05", value_parser = parse_xyz)]
    pub(crate) camera_look_at: [f64; 3],
    /// Centre of the board positions, X,Y,Z (m).
    #[arg(long, default_value = "0.55,0,0.30", value_parser = parse_xyz)]
    pub(crate) board_centre: [f64; 3],
    /// Seed of the pose planner.
    #[arg(long, default_value_t = 7)]
    pub(crate) plan_seed: u64,
    /// Ask before the arm moves to each pose (Enter: go, `n`: stop).
    #[arg(long)]
    pub(crate) confirm: bool,
}

fn parse_xyz(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e} (expected X,Y,Z in metres)"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(format!("{s:?}: expected three finite numbers X,Y,Z")),
    }
}

fn parse_board(corners: &str, square_mm: f64) -> Result<Board> {
    let (c, r) = corners
        .split_once(['x', 'X'])
        .ok_or_else(|| anyhow!("--corners {corners:?}: expected COLSxROWS, e.g. 9x6"))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<u32>()
            .with_context(|| format!("--corners {corners:?}"))
    };
    let board = Board {
        cols: parse(c)?,
        rows: parse(r)?,
        square: square_mm / 1000.0,
        ..Board::default()
    };
    board
        .validate()
        .map_err(|e| anyhow!("--corners/--square-mm: {e}"))?;
    Ok(board)
}

pub(crate) fn run(global: &GlobalArgs, args: CalibrateArgs) -> Result<()> {
    let settings = CalibrationSettings {
        min_poses: args.min_poses,
        max_residual_mm: args.max_residual_mm,
        max_residual_deg: args.max_residual_deg,
        ..CalibrationSettings::default()
    };
    settings.validate()?;
    let board = parse_board(&args.corners, args.square_mm)?;
    let nominal = PinholeCamera::looking_at(
        Intrinsics::d435_like(1280, 720),
        args.camera_at,
        args.camera_look_at,
    );
    // The camera first: without one the arm must not move.
    let camera_kind = match (args.camera, global.robot) {
        (CameraArg::Auto, RobotKind::Sim) => CameraArg::Sim,
        (CameraArg::Auto, _) => CameraArg::Realsense,
        (other, _) => other,
    };
    let (mut camera, truth): (Box<dyn BoardCamera>, Option<Transform>) = match camera_kind {
        CameraArg::Sim | CameraArg::Auto => {
            let cam = SimBoardCamera {
                camera: nominal,
                board,
                ..SimBoardCamera::scene_default()
            };
            let truth = cam.camera.extrinsics;
            (Box::new(cam), Some(truth))
        }
        CameraArg::Realsense => (open_realsense()?, None),
    };
    let (backend, unavailable) = crate::robots::open(global.robot);
    let mut robot = backend.robot;
    if let Some(why) = unavailable {
        bail!("calibration needs a robot: {why}");
    }
    let start = robot
        .observe()
        .context("reading the arm's joints")?
        .proprio
        .joint_positions;
    let kin =
        Ur5eKinematics::new().with_tool(Transform::from_translation([0.0, 0.0, args.tool_length]));
    let plan = PosePlan {
        count: args.poses,
        centre: args.board_centre,
        seed: args.plan_seed,
        ..PosePlan::default()
    };
    let mount = sadp_perception::calibration::default_mount();
    let poses = plan_poses(&kin, start, &nominal, &board, &mount, &plan)?;
    let serial = camera.serial();
    eprintln!(
        "calibrate: camera {serial}, robot {}, {} poses, board {}x{} corners of {} mm",
        robot.kind(),
        poses.len(),
        board.cols,
        board.rows,
        args.square_mm
    );
    let bar = ProgressBar::new(poses.len() as u64).with_style(
        ProgressStyle::with_template("calibrate {msg} {bar:40} {pos}/{len} poses")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let confirm = args.confirm;
    let mut on_progress = |p: Progress| -> Result<(), CalibrationError> {
        match p {
            Progress::Moving { index, total } => {
                bar.set_message(format!("moving to pose {}", index + 1));
                if confirm && !ask(&bar, index, total) {
                    return Err(CalibrationError::Planning(format!(
                        "stopped by the operator before pose {} of {total}",
                        index + 1
                    )));
                }
            }
            Progress::AtPose { .. } => {
                bar.set_message("imaging".to_owned());
                bar.inc(1);
            }
            _ => {}
        }
        Ok(())
    };
    let captured = capture(
        robot.as_mut(),
        camera.as_mut(),
        &poses,
        &MoveSettings::default(),
        &mut on_progress,
    );
    bar.finish_and_clear();
    let _ = robot.stop();
    let captured = captured?;
    let sidecar = Sidecar::new(crate::assets::current().python());
    let t0 = Instant::now();
    let samples = detect(&sidecar, &board, &captured, settings.max_reprojection_px)?;
    let detect_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let calib = match estimate(&sidecar, &samples, &settings) {
        Ok(c) => c,
        Err(e) => {
            print_table(&samples, None);
            return Err(e.into());
        }
    };
    let solve_s = t1.elapsed().as_secs_f64();
    print_table(&samples, Some(&calib));
    println!(
        "residual (RMS over {} poses): {:.3} mm / {:.4}°; detection {:.2} s for {} images, Tsai–Lenz solve {:.3} s",
        calib.poses.len(),
        calib.residual_mm,
        calib.residual_deg,
        detect_s,
        samples.len(),
        solve_s
    );
    if let Some(truth) = truth {
        println!(
            "simulator ground truth: camera position off by {:.3} mm, rotation by {:.4}°",
            distance(calib.base_t_camera.translation, truth.translation) * 1000.0,
            rotation_angle(&calib.base_t_camera, &truth).to_degrees()
        );
    }
    calib.check_limits(&settings)?;
    let out = args.out.unwrap_or_else(|| {
        global
            .data_dir()
            .join("calibration")
            .join(format!("{}.json", file_stem(&serial)))
    });
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let ext = calib.extrinsic(&serial, &crate::time::rfc3339_now());
    ext.save(&out)?;
    let t = ext.base_t_camera.translation;
    println!(
        "saved {} (camera {serial} at [{:.4}, {:.4}, {:.4}] m in the base frame)",
        out.display(),
        t[0],
        t[1],
        t[2]
    );
    Ok(())
}

/// The attached RealSense (colour at 1280 × 720) as a board camera, or the adapter's one-line
/// reason there is none.
fn open_realsense() -> Result<Box<dyn BoardCamera>> {
    use sadp_perception::{RealSenseCamera, RealSenseConfig};
    use sadp_robot::camera::Camera;
    let config = RealSenseConfig {
        python: crate::assets::current().python(),
        width: 1280,
        height: 720,
        ..RealSenseConfig::default()
    };
    let camera = RealSenseCamera::open(config, std::sync::Arc::new(sadp_core::SystemClock::new()))
        .context("calibration camera")?;
    let serial = camera.serial().unwrap_or_else(|| "realsense".into());
    Ok(Box::new(LiveBoardCamera { camera, serial }))
}

/// Prints one row per pose: detected or why not, reprojection error, residuals.
fn print_table(samples: &[Sample], calib: Option<&Calibration>) {
    println!("pose  board  reproj px  residual mm  residual deg");
    for (i, s) in samples.iter().enumerate() {
        match &s.detection {
            Detection::Found {
                reprojection_px, ..
            } => {
                let r = calib.and_then(|c| c.poses.iter().find(|p| p.pose == i));
                let (mm, deg) = r.map_or(("-".to_owned(), "-".to_owned()), |r| {
                    (format!("{:.3}", r.mm), format!("{:.4}", r.deg))
                });
                println!(
                    "{:>4}  found  {reprojection_px:>9.3}  {mm:>11}  {deg:>12}",
                    i + 1
                );
            }
            Detection::Missing { reason } => println!("{:>4}  none   ({reason})", i + 1),
            _ => println!("{:>4}  ?", i + 1),
        }
    }
}

/// Asks on the terminal whether to move to pose `index`; Enter or `y` goes on.
fn ask(bar: &ProgressBar, index: usize, total: usize) -> bool {
    bar.suspend(|| {
        eprint!("move the arm to pose {} of {total}? [Y/n] ", index + 1);
        let _ = std::io::stderr().flush();
        let mut line = String::new();
        if std::io::stdin().lock().read_line(&mut line).is_err() {
            return false;
        }
        !line.trim().eq_ignore_ascii_case("n")
    })
}

/// A serial as a file name (letters, digits, `-` and `_` kept).
fn file_stem(serial: &str) -> String {
    let s: String = serial
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "camera".into() } else { s }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use sadp_perception::CameraExtrinsic;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        global: GlobalArgs,
        #[command(subcommand)]
        cmd: Cmd,
    }

    #[derive(clap::Subcommand)]
    enum Cmd {
        Calibrate(CalibrateArgs),
    }

    /// `sadp-tui --robot sim calibrate ARGS` (`--robot` is not global: it precedes the subcommand).
    fn parse(args: &[&str]) -> (GlobalArgs, CalibrateArgs) {
        let cli = Cli::parse_from(
            ["sadp-tui", "--robot", "sim", "calibrate"]
                .iter()
                .chain(args),
        );
        let Cmd::Calibrate(c) = cli.cmd;
        (cli.global, c)
    }

    /// The whole procedure on the simulator (needs the workspace .venv's OpenCV, `make setup`):
    /// the file lands in the data folder under the camera serial and holds the known camera pose.
    #[test]
    fn sim_calibration_saves_the_extrinsic_under_the_serial() {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().to_str().unwrap();
        let (global, args) = parse(&["--store", store, "--poses", "10"]);
        run(&global, args).unwrap();
        let path = dir.path().join("calibration/sim.json");
        let ext = CameraExtrinsic::load_for(&path, "sim").unwrap();
        let truth = PinholeCamera::looking_at(
            Intrinsics::d435_like(1280, 720),
            [1.15, 0.0, 0.65],
            [0.45, 0.0, 0.05],
        )
        .extrinsics;
        let mm = distance(ext.base_t_camera.translation, truth.translation) * 1000.0;
        assert!(mm < 2.0, "{mm} mm");
        assert!(rotation_angle(&ext.base_t_camera, &truth).to_degrees() < 0.2);
        assert!(ext.residual_mm < 5.0 && ext.date.ends_with('Z'));
    }

    #[test]
    fn a_residual_limit_below_what_the_poses_give_refuses_and_saves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().to_str().unwrap();
        let (global, args) = parse(&[
            "--store",
            store,
            "--poses",
            "8",
            "--max-residual-mm",
            "0.00001",
        ]);
        let err = format!("{:#}", run(&global, args).unwrap_err());
        assert!(
            err.contains("calibration refused: residual") && err.contains("0.00001 mm"),
            "{err}"
        );
        assert!(!dir.path().join("calibration/sim.json").exists());
    }

    /// No RealSense is attached here: the adapter's error comes back before any robot is opened.
    #[test]
    fn without_a_camera_the_arm_does_not_move() {
        let dir = tempfile::tempdir().unwrap();
        let store = dir.path().to_str().unwrap();
        let (global, args) = parse(&["--store", store, "--camera", "realsense"]);
        let err = format!("{:#}", run(&global, args).unwrap_err());
        assert!(
            err.starts_with("calibration camera: ") && !err.contains('\n'),
            "{err}"
        );
        assert!(!err.contains("calibrate: camera"), "{err}");
        assert!(!dir.path().join("calibration").exists());
    }

    #[test]
    fn bad_options_are_named() {
        let (global, args) = parse(&["--corners", "8x6"]);
        let err = format!("{:#}", run(&global, args).unwrap_err());
        assert!(err.contains("one count must be odd"), "{err}");
        // --camera is a closed set: clap refuses others and lists the values.
        let err = Cli::try_parse_from(["sadp-tui", "calibrate", "--camera", "webcam"])
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("webcam") && err.contains("auto, sim, realsense"),
            "{err}"
        );
        assert_eq!(
            parse_xyz("1,2").unwrap_err(),
            "\"1,2\": expected three finite numbers X,Y,Z"
        );
    }
}

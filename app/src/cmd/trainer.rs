//! The venv's `sadp-train` (the Python trainer) as a subprocess — one mechanism for every command
//! that needs it: `train` runs `sadp-train fit`, `export --zarr` runs `sadp-train export-zarr`
//! (and `export --lerobot` / `import lerobot` run `sadp-lerobot` the same way).
//! Where the executable is, its JSON-lines progress (`--progress jsonl`) drawn as a bar, its
//! stderr passed through, and its failure as one line (the trainer's own `sadp-train: …` line).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use crate::config::GlobalArgs;

/// The environment variable that names the executable (also `train --sadp-train`).
pub(crate) const SADP_TRAIN_ENV: &str = "SADP_TRAIN";

/// The sadp-train executable: `explicit` (an option), else `$SADP_TRAIN`, else the assets'
/// `.venv/bin/sadp-train`, else `sadp-train` on PATH.
pub(crate) fn executable(global: &GlobalArgs, explicit: Option<&Path>) -> PathBuf {
    explicit
        .map(Path::to_path_buf)
        .or_else(|| {
            std::env::var_os(SADP_TRAIN_ENV)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
        })
        .unwrap_or_else(|| global.assets().sadp_train())
}

/// An output a sidecar writes after the export (`flag` names the option, `what` the kind of
/// export): refused in one line when `path` exists (never overwritten) or its folder does not.
pub(crate) fn check_fresh_output(flag: &str, what: &str, path: &Path) -> Result<()> {
    if path.exists() {
        bail!(
            "{flag} {}: already exists (a {what} export is never overwritten)",
            path.display()
        );
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(dir) = parent.filter(|d| !d.is_dir()) {
        bail!("{flag} {}: no folder {}", path.display(), dir.display());
    }
    Ok(())
}

/// Refuses a sidecar executable given as a path that is not there (a bare name is looked up on
/// PATH): `{flag} needs {needs}, and … does not exist (run make setup, or set {env})`.
pub(crate) fn check_executable(flag: &str, needs: &str, env: &str, exe: &Path) -> Result<()> {
    if exe.components().count() > 1 && !exe.is_file() {
        bail!(
            "{flag} needs {needs}, and {} does not exist (run `make setup`, or set {env})",
            exe.display()
        );
    }
    Ok(())
}

/// Runs `cmd` (a sadp-train command line with `--progress jsonl`) to its end: step events move a
/// bar drawn with `template` (indicatif), other events are printed above it, other stdout lines
/// pass through. A non-zero exit is an error naming the trainer's `sadp-train: …` line.
pub(crate) fn run(mut cmd: Command, template: &str) -> Result<()> {
    let exe = PathBuf::from(cmd.get_program());
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = cmd
        .spawn()
        .with_context(|| format!("cannot start {} (run `make setup`)", exe.display()))?;
    let stderr = child.stderr.take().context("no stderr pipe")?;
    let bar = ProgressBar::new(0).with_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // The trainer's stderr goes through; its last lines name the failure.
    let err_bar = bar.clone();
    let tail = std::thread::spawn(move || {
        let mut last: Vec<String> = Vec::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            err_bar.suspend(|| eprintln!("{line}"));
            last.push(line);
            if last.len() > 8 {
                last.remove(0);
            }
        }
        last
    });
    if let Some(stdout) = child.stdout.take() {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            match progress_event(&line) {
                Some(Event::Step {
                    step,
                    total,
                    message,
                }) => {
                    bar.set_length(total);
                    bar.set_position(step);
                    bar.set_message(message);
                }
                Some(Event::Line(text)) => bar.suspend(|| eprintln!("{text}")),
                None => bar.suspend(|| println!("{line}")),
            }
        }
    }
    // sadp-train, sadp-lerobot: each fails with one `<name>: <Error>: …` line.
    let name = exe
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| n.starts_with("sadp-"))
        .unwrap_or_else(|| "sadp-train".into());
    let status = child
        .wait()
        .with_context(|| format!("waiting for {name}"))?;
    bar.finish_and_clear();
    let last = tail.join().unwrap_or_default();
    if !status.success() {
        let why = last
            .iter()
            .rev()
            .find(|l| l.starts_with(&format!("{name}:")))
            .or(last.last())
            .cloned()
            .unwrap_or_default();
        bail!("{name} exited with {status}: {why}");
    }
    Ok(())
}

/// One line of the trainer's JSON-lines progress.
#[derive(Debug, Clone, PartialEq)]
enum Event {
    /// A step of the work: the bar's position, length and message.
    Step {
        step: u64,
        total: u64,
        message: String,
    },
    /// A line printed above the bar (start, gate, checkpoint, bundle).
    Line(String),
}

fn progress_event(line: &str) -> Option<Event> {
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    let num = |k: &str| v.get(k).and_then(serde_json::Value::as_f64).unwrap_or(0.0);
    let count = |k: &str| num(k).max(0.0) as u64;
    Some(match v.get("event")?.as_str()? {
        "step" => Event::Step {
            step: count("step"),
            total: count("total"),
            // export-zarr says what it did; fit's steps carry its losses.
            message: match v.get("message").and_then(|m| m.as_str()) {
                Some(m) => m.to_owned(),
                None => format!(
                    "epoch {}  action {:.4}  continuation {:.4}  {:.0} samples/s",
                    num("epoch"),
                    num("loss_action"),
                    num("loss_cont"),
                    num("samples_per_s")
                ),
            },
        },
        "start" => Event::Line(format!(
            "training {} on {} samples ({} episodes), {} steps, {} process(es)",
            v.get("variant").and_then(|s| s.as_str()).unwrap_or("?"),
            num("samples"),
            num("episodes"),
            num("steps"),
            num("world_size")
        )),
        // The trainer's open-loop gate on held-out demonstrations (first action, continuation).
        "gate" => {
            let mut line = format!(
                "gate at step {}: first action {:.1} mm median, {:.1} mm p90, {:.0} % over 30 mm, gripper {:.0} %",
                num("step"),
                num("pos_err_mm_median"),
                num("pos_err_mm_p90"),
                100.0 * num("over_30mm"),
                100.0 * num("gripper_agreement")
            );
            if let Some(bacc) = v.get("bacc").and_then(serde_json::Value::as_f64) {
                line += &format!(
                    "; continuation BAcc {bacc:.2}, F1 {:.2} at tau {:.2}",
                    num("f1_switch"),
                    num("tau")
                );
            }
            Event::Line(line)
        }
        other => Event::Line(format!(
            "{other}: {}",
            v.get("path").and_then(|s| s.as_str()).unwrap_or("")
        )),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn progress_lines_are_parsed() {
        let t = progress_event(
            r#"{"event":"step","step":5,"total":10,"epoch":1,"loss_action":0.5,"loss_cont":0.01,"samples_per_s":100}"#,
        );
        assert_eq!(
            t,
            Some(Event::Step {
                step: 5,
                total: 10,
                message: "epoch 1  action 0.5000  continuation 0.0100  100 samples/s".into()
            })
        );
        assert_eq!(
            progress_event(r#"{"event":"step","step":100,"total":114,"message":"frames 100/114"}"#),
            Some(Event::Step {
                step: 100,
                total: 114,
                message: "frames 100/114".into()
            })
        );
        assert!(progress_event("not json").is_none());
        assert_eq!(
            progress_event(r#"{"event":"bundle","path":"/x/bundle"}"#),
            Some(Event::Line("bundle: /x/bundle".into()))
        );
        let g = progress_event(
            r#"{"event":"gate","step":40,"pos_err_mm_median":4.25,"pos_err_mm_p90":12.0,"over_30mm":0.02,"gripper_agreement":0.97,"tau":0.2,"bacc":0.81,"f1_switch":0.7}"#,
        );
        assert_eq!(
            g,
            Some(Event::Line(
                "gate at step 40: first action 4.2 mm median, 12.0 mm p90, 2 % over 30 mm, gripper 97 %; continuation BAcc 0.81, F1 0.70 at tau 0.20".into()
            ))
        );
    }

    #[test]
    fn a_failing_trainer_is_one_line_naming_its_reason() {
        let mut cmd = Command::new("sh");
        cmd.args([
            "-c",
            "echo '{\"event\":\"step\",\"step\":1,\"total\":2,\"message\":\"m\"}'; \
             echo noise >&2; echo 'sadp-train: DatasetError: x not found' >&2; exit 1",
        ]);
        let err = run(cmd, "{bar} {pos}/{len}")
            .err()
            .map(|e| format!("{e:#}"))
            .unwrap_or_default();
        assert!(
            err.starts_with(
                "sadp-train exited with exit status: 1: sadp-train: DatasetError: x not found"
            ),
            "{err}"
        );
        let err = run(Command::new("/nonexistent/sadp-train"), "{bar}")
            .err()
            .map(|e| format!("{e:#}"))
            .unwrap_or_default();
        assert!(
            err.contains("cannot start /nonexistent/sadp-train"),
            "{err}"
        );
    }
}

//! The embedded scene over the control channel (port base + 6), one request line, one reply line:
//!
//! | request                | reply                                                     |
//! |------------------------|-----------------------------------------------------------|
//! | `points a,b`           | `points x,y,z x,y,z …` (base frame, metres)               |
//! | `reset TASK SEED`      | `start q1,…,q6` (joints to move to, radians) or `start none` |
//! | `success`              | `success true` / `success false` / `success unknown`      |
//! | `aabb NAME`            | `aabb x,y,z x,y,z` (min, max) or `aabb none`              |
//! | `drop NAME`            | `drop x,y,z` or `drop none`                               |
//! | `drawer`               | `drawer F` (opening fraction) or `drawer none`            |
//! | `complete PRIM TARGET` | `complete true` / `complete false` (the subgoal predicate) |
//! | `opening`              | `opening F` (the scene's fingers, 0 closed … 1 open)      |
//!
//! The last five are the privileged view of the scripted executor and the oracle (`generate
//! --robot ur5e`, `eval --switch oracle` through the emulator); a real table has none.
//! Any request may be answered `error <why>` (no scene embedded, unknown object or task, …).
//! The client side is [`crate::RemoteScenePoints`].

use sadp_core::{Primitive, Subgoal, TaskId};

use sadp_robot::{RobotError, SceneSpec};

use super::{Shared, lock};

/// The reply to a scene request, or `None` when `cmd` is not one.
pub(super) fn reply(shared: &Shared, cmd: &str) -> Option<String> {
    if let Some(names) = cmd.strip_prefix("points") {
        return Some(points_reply(shared, names));
    }
    if cmd == "success" {
        return Some(match super::scene::task_success(shared) {
            Ok(Some(true)) => "success true".into(),
            Ok(Some(false)) => "success false".into(),
            Ok(None) => "success unknown".into(),
            Err(e) => format!("error {e}"),
        });
    }
    if let Some(reply) = privileged(shared, cmd) {
        return Some(reply);
    }
    let args = cmd.strip_prefix("reset ")?;
    Some(
        match parse_scene(args).and_then(|s| super::scene::reset(shared, s)) {
            Ok(Some(q)) => {
                let q: Vec<String> = q.iter().map(f64::to_string).collect();
                format!("start {}", q.join(","))
            }
            Ok(None) => "start none".into(),
            Err(e) => format!("error {e}"),
        },
    )
}

fn xyz(p: [f64; 3]) -> String {
    format!("{},{},{}", p[0], p[1], p[2])
}

/// The privileged requests (see the module docs), or `None` when `cmd` is not one.
fn privileged(shared: &Shared, cmd: &str) -> Option<String> {
    let mut words = cmd.split_whitespace();
    let verb = words.next()?;
    let args: Vec<&str> = words.collect();
    let reply = match (verb, args.as_slice()) {
        ("aabb", [name]) => super::scene::with_demo(shared, |d| match d.object_aabb(name) {
            Some((lo, hi)) => format!("aabb {} {}", xyz(lo), xyz(hi)),
            None => "aabb none".into(),
        }),
        ("drop", [name]) => super::scene::with_demo(shared, |d| match d.drop_point(name) {
            Some(p) => format!("drop {}", xyz(p)),
            None => "drop none".into(),
        }),
        ("drawer", []) => super::scene::with_demo(shared, |d| match d.drawer_opening() {
            Some(f) => format!("drawer {f}"),
            None => "drawer none".into(),
        }),
        ("complete", [prim, target]) => match prim.parse::<Primitive>() {
            Ok(primitive) => {
                let subgoal = Subgoal {
                    text: String::new(),
                    primitive,
                    target: (*target).to_owned(),
                };
                super::scene::with_demo(shared, |d| {
                    format!("complete {}", d.primitive_complete(&subgoal))
                })
            }
            Err(e) => Ok(format!("error {e}")),
        },
        ("opening", []) => match lock(&shared.scene).scene.as_mut() {
            Some(s) => Ok(match s.gripper_opening() {
                Some(f) => format!("opening {f}"),
                None => "error the embedded scene models no fingers".into(),
            }),
            None => Ok("error sadp-ursim has no scene embedded".into()),
        },
        _ => return None,
    };
    Some(reply.unwrap_or_else(|e| format!("error {e}")))
}

/// Parses `x,y,z` (three finite numbers).
fn parse_xyz(t: &str) -> Option<[f64; 3]> {
    let v: Vec<f64> = t.split(',').filter_map(|x| x.trim().parse().ok()).collect();
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Some([x, y, z]),
        _ => None,
    }
}

fn bad_reply(word: &str, b: &str) -> RobotError {
    RobotError::Other(format!("{word} reply {b:?}: malformed"))
}

/// An axis-aligned box: (min, max) corners, base frame, metres.
pub type Aabb = ([f64; 3], [f64; 3]);

/// Parses an `aabb x,y,z x,y,z` / `aabb none` reply.
pub fn parse_aabb_reply(line: &str) -> Result<Option<Aabb>, RobotError> {
    let b = body(line, "aabb ")?.trim();
    if b == "none" {
        return Ok(None);
    }
    let mut it = b.split_whitespace().map(parse_xyz);
    match (it.next(), it.next(), it.next()) {
        (Some(Some(lo)), Some(Some(hi)), None) => Ok(Some((lo, hi))),
        _ => Err(bad_reply("aabb", b)),
    }
}

/// Parses a `drop x,y,z` / `drop none` reply.
pub fn parse_drop_reply(line: &str) -> Result<Option<[f64; 3]>, RobotError> {
    let b = body(line, "drop ")?.trim();
    if b == "none" {
        return Ok(None);
    }
    parse_xyz(b).map(Some).ok_or_else(|| bad_reply("drop", b))
}

/// Parses a `drawer F` / `drawer none` reply, or an `opening F` one (`word` says which).
pub fn parse_fraction_reply(line: &str, word: &str) -> Result<Option<f64>, RobotError> {
    let b = body(line, &format!("{word} "))?.trim();
    if b == "none" {
        return Ok(None);
    }
    match b.parse::<f64>() {
        Ok(f) if f.is_finite() => Ok(Some(f)),
        _ => Err(bad_reply(word, b)),
    }
}

/// Parses a `complete true|false` reply.
pub fn parse_complete_reply(line: &str) -> Result<bool, RobotError> {
    match body(line, "complete ")?.trim() {
        "true" => Ok(true),
        "false" => Ok(false),
        other => Err(bad_reply("complete", other)),
    }
}

/// `TASK SEED` (a simulator task name and an unsigned seed).
pub fn parse_scene(args: &str) -> Result<SceneSpec, RobotError> {
    let mut words = args.split_whitespace();
    let (Some(task), Some(seed), None) = (words.next(), words.next(), words.next()) else {
        return Err(RobotError::InvalidAction(format!(
            "scene {args:?}: expected TASK SEED"
        )));
    };
    let task: TaskId = task
        .parse()
        .map_err(|e: sadp_core::CoreError| RobotError::InvalidAction(e.to_string()))?;
    let seed = seed.parse::<u64>().map_err(|_| {
        RobotError::InvalidAction(format!("scene seed {seed:?} is not an unsigned integer"))
    })?;
    Ok(SceneSpec { task, seed })
}

fn points_reply(shared: &Shared, names: &str) -> String {
    let objects: Vec<String> = names
        .split(',')
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(str::to_owned)
        .collect();
    match super::scene::points(shared, &objects) {
        Ok(pts) => {
            let mut out = String::from("points");
            for p in pts {
                out.push_str(&format!(" {},{},{}", p[0], p[1], p[2]));
            }
            out
        }
        Err(e) => format!("error {e}"),
    }
}

/// The body after `word` of a reply, or the error an `error …` reply names.
fn body<'a>(line: &'a str, word: &str) -> Result<&'a str, RobotError> {
    let line = line.trim();
    if let Some(why) = line.strip_prefix("error ") {
        return Err(RobotError::NotReady(format!("sadp-ursim scene: {why}")));
    }
    line.strip_prefix(word)
        .ok_or_else(|| RobotError::Other(format!("unexpected {word} reply {line:?}")))
}

/// Parses a `points …` reply; `error …` becomes the error it names.
pub fn parse_points_reply(line: &str) -> Result<Vec<[f32; 3]>, RobotError> {
    body(line, "points")?
        .split_whitespace()
        .map(|t| {
            let v: Vec<f32> = t.split(',').filter_map(|x| x.parse().ok()).collect();
            match v[..] {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
                _ => Err(RobotError::Other(format!(
                    "bad point {t:?} in points reply"
                ))),
            }
        })
        .collect()
}

/// Parses a `start q1,…,q6` reply (`start none`: a fixed world, no start pose).
pub fn parse_start_reply(line: &str) -> Result<Option<[f64; 6]>, RobotError> {
    let b = body(line, "start ")?;
    if b.trim() == "none" {
        return Ok(None);
    }
    let q: Result<Vec<f64>, _> = b.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match q.map(<[f64; 6]>::try_from) {
        Ok(Ok(q)) if q.iter().all(|v| v.is_finite()) => Ok(Some(q)),
        _ => Err(RobotError::Other(format!(
            "start reply {b:?}: expected 6 finite joint angles"
        ))),
    }
}

/// Parses a `success true|false|unknown` reply.
pub fn parse_success_reply(line: &str) -> Result<Option<bool>, RobotError> {
    match body(line, "success ")?.trim() {
        "true" => Ok(Some(true)),
        "false" => Ok(Some(false)),
        "unknown" => Ok(None),
        other => Err(RobotError::Other(format!(
            "success reply {other:?}: expected true, false or unknown"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replies_parse_and_errors_name_the_cause() {
        assert_eq!(
            parse_points_reply("points 1,2,3 0.5,-1,0\n").unwrap(),
            vec![[1.0, 2.0, 3.0], [0.5, -1.0, 0.0]]
        );
        assert!(parse_points_reply("points 1,2").is_err());
        let q = parse_start_reply("start 0,-1.5,1.5,-1.5,-1.5,0.25\n").unwrap();
        assert_eq!(q.map(|q| q[5]), Some(0.25));
        assert_eq!(parse_start_reply("start none").unwrap(), None);
        assert!(parse_start_reply("start 0,1").is_err());
        assert!(parse_start_reply("start 0,1,2,3,4,5,x").is_err());
        assert!(parse_start_reply("start 0,1,2,3,4,NaN").is_err());
        assert_eq!(parse_success_reply("success true").unwrap(), Some(true));
        assert_eq!(parse_success_reply("success unknown").unwrap(), None);
        let e = parse_success_reply("error no scene").unwrap_err();
        assert!(e.to_string().contains("no scene"), "{e}");
        let s = parse_scene("open_drawer 7").unwrap();
        assert_eq!((s.task, s.seed), (TaskId::OpenDrawer, 7));
        let e = parse_scene("fly_away 1").unwrap_err();
        assert!(e.to_string().contains("fly_away"), "{e}");
        assert!(parse_scene("open_drawer -1").is_err());
        assert!(parse_scene("open_drawer").is_err());
        let (lo, hi) = parse_aabb_reply("aabb 0,1,2 3,4,5\n").unwrap().unwrap();
        assert_eq!((lo[2], hi[0]), (2.0, 3.0));
        assert_eq!(parse_aabb_reply("aabb none").unwrap(), None);
        assert!(parse_aabb_reply("aabb 0,1 3,4,5").is_err());
        assert_eq!(
            parse_drop_reply("drop 1,2,3").unwrap(),
            Some([1.0, 2.0, 3.0])
        );
        assert_eq!(
            parse_fraction_reply("drawer 0.25", "drawer").unwrap(),
            Some(0.25)
        );
        assert_eq!(
            parse_fraction_reply("opening 1", "opening").unwrap(),
            Some(1.0)
        );
        assert!(parse_fraction_reply("drawer NaN", "drawer").is_err());
        assert!(parse_complete_reply("complete true").unwrap());
        assert!(parse_complete_reply("complete maybe").is_err());
        assert!(parse_complete_reply("error no scene").is_err());
    }
}

//! The headless script language (docs/SCRIPTS.md): one action per line, `#` comments, words
//! separated by spaces, "double quotes" around text with spaces. `name` is a unit action,
//! `name arg` and `name arg1 arg2 …` pass arguments; the names and arguments are those of the
//! `Action` enum (snake_case), so scripts and keymaps can never disagree with the app.

use anyhow::{Result, anyhow, bail};
use serde_json::Value;

use crate::action::Action;

/// One parsed line: its 1-based line number, its text and the action.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ScriptLine {
    pub(crate) line: usize,
    pub(crate) text: String,
    pub(crate) action: Action,
}

/// Parses a whole script; the error names the line.
pub(crate) fn parse(text: &str) -> Result<Vec<ScriptLine>> {
    let mut out = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = strip_comment(raw).trim();
        if line.is_empty() {
            continue;
        }
        let action = parse_line(line).map_err(|e| anyhow!("line {}: {line:?}: {e}", i + 1))?;
        out.push(ScriptLine {
            line: i + 1,
            text: line.to_owned(),
            action,
        });
    }
    Ok(out)
}

fn strip_comment(line: &str) -> &str {
    let mut quoted = false;
    for (i, c) in line.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '#' if !quoted => return &line[..i],
            _ => {}
        }
    }
    line
}

/// Splits on spaces, keeping "quoted text" (with \" and \\ escapes) as one word.
fn words(line: &str) -> Result<Vec<(String, bool)>> {
    let mut out = Vec::new();
    let mut chars = line.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_whitespace() {
            chars.next();
            continue;
        }
        if c == '"' {
            chars.next();
            let mut w = String::new();
            loop {
                match chars.next() {
                    Some('\\') => match chars.next() {
                        Some(e) => w.push(e),
                        None => bail!("a backslash ends the line"),
                    },
                    Some('"') => break,
                    Some(ch) => w.push(ch),
                    None => bail!("unclosed quote"),
                }
            }
            out.push((w, true));
        } else {
            let mut w = String::new();
            while let Some(&ch) = chars.peek() {
                if ch.is_whitespace() {
                    break;
                }
                w.push(ch);
                chars.next();
            }
            out.push((w, false));
        }
    }
    Ok(out)
}

/// Parses one line into an action.
pub(crate) fn parse_line(line: &str) -> Result<Action> {
    let mut ws = words(line)?;
    if ws.is_empty() {
        bail!("empty line");
    }
    let (name, _) = ws.remove(0);
    let typed: Vec<Value> = ws
        .iter()
        .map(|(w, quoted)| {
            if *quoted {
                return Value::String(w.clone());
            }
            if let Ok(i) = w.parse::<i64>() {
                return Value::from(i);
            }
            if let Ok(b) = w.parse::<bool>() {
                return Value::from(b);
            }
            match w.parse::<f64>() {
                Ok(f) if f.is_finite() => Value::from(f),
                _ => Value::String(w.clone()),
            }
        })
        .collect();
    let strings: Vec<Value> = ws.iter().map(|(w, _)| Value::String(w.clone())).collect();
    let joined = Value::String(
        ws.iter()
            .map(|(w, _)| w.as_str())
            .collect::<Vec<_>>()
            .join(" "),
    );
    let shape = |args: &[Value]| {
        let value = match args.len() {
            0 => return Value::String(name.clone()),
            1 => args[0].clone(),
            _ => Value::Array(args.to_vec()),
        };
        let mut map = serde_json::Map::new();
        map.insert(name.clone(), value);
        Value::Object(map)
    };
    let mut first_err = None;
    let candidates = [
        shape(&typed),
        shape(&strings),
        shape(std::slice::from_ref(&joined)),
    ];
    for candidate in candidates {
        match serde_json::from_value::<Action>(candidate) {
            Ok(a) => return Ok(a),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    Err(anyhow!(
        "not an action ({}); see docs/SCRIPTS.md",
        first_err.map(|e| e.to_string()).unwrap_or_default()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_design_examples() {
        let s = parse(
            "# demo\nset_task \"put the rubbish in the bin\"\nplan\nplan_accept\nstep 20  # twenty\n\
             run_until_done 150\nsave_episode\nopen_episode latest\nboundary_move 2 -3\n\
             queue_episode\nsnapshot after-edit\nopen_episode 12\ntwist 0.05 0 0 0 0 0\nquit\n",
        )
        .unwrap();
        let actions: Vec<Action> = s.into_iter().map(|l| l.action).collect();
        assert_eq!(
            actions[0],
            Action::SetTask("put the rubbish in the bin".into())
        );
        assert_eq!(actions[3], Action::Step(20));
        assert_eq!(actions[7], Action::BoundaryMove(2, -3));
        assert_eq!(actions[9], Action::Snapshot("after-edit".into()));
        assert_eq!(actions[10], Action::OpenEpisode("12".into()));
        assert_eq!(actions[11], Action::Twist(0.05, 0.0, 0.0, 0.0, 0.0, 0.0));
        assert_eq!(actions[12], Action::Quit);
    }

    #[test]
    fn unquoted_text_and_errors() {
        assert_eq!(
            parse_line("set_task open the drawer").unwrap(),
            Action::SetTask("open the drawer".into())
        );
        let err = parse("plan\nfly away\n").unwrap_err().to_string();
        assert!(err.starts_with("line 2"), "{err}");
        let err = parse("set_task \"open").unwrap_err().to_string();
        assert!(err.contains("unclosed quote"), "{err}");
        // Internal actions cannot be scripted.
        assert!(parse_line("input_char x").is_err());
        // Camera picks: the object, then the cluster number as listed.
        assert_eq!(
            parse_line("pick bin 1").unwrap(),
            Action::Pick("bin".into(), 1)
        );
        assert_eq!(
            parse_line("screen perception").unwrap(),
            Action::Screen(sadp_panes::Screen::Perception)
        );
        let err = parse_line("pick bin").unwrap_err().to_string();
        assert!(err.contains("not an action"), "{err}");
    }

    proptest::proptest! {
        /// The script fuzz target: a real script, mutated, parses or gives one error naming
        /// its line, never a panic. 256 cases in `make test`; the fuzz run sets
        /// `PROPTEST_CASES=1000000` (docs/RELIABILITY.md, "Fuzzing").
        #[test]
        fn script_fuzz_mutated_scripts_never_panic(
            edits in proptest::collection::vec(
                (proptest::prelude::any::<usize>(), 0usize..12, proptest::sample::select(vec![
                    "", "\"", "#", "\n", " ", "-1", "1e999", "18446744073709551616", "NaN",
                    "step", "twist", "boundary_move", "set_task", "\u{feff}", "\t", "\\",
                ])),
                1..5,
            )
        ) {
            let mut text = String::from(
                "# demo\nset_task \"put the rubbish in the bin\"\nplan\nplan_accept\nstep 20\n\
                 run_until_done 150\nboundary_move 2 -3\nsnapshot after-edit\n\
                 twist 0.05 0 0 0 0 0\nquit\n",
            );
            for (at, len, lit) in &edits {
                let mut at = at % (text.len() + 1);
                while !text.is_char_boundary(at) {
                    at -= 1;
                }
                let mut end = (at + len).min(text.len());
                while !text.is_char_boundary(end) {
                    end += 1;
                }
                text.replace_range(at..end, lit);
            }
            if let Err(e) = parse(&text) {
                let msg = e.to_string();
                proptest::prop_assert!(msg.starts_with("line "), "{}", msg);
            }
        }
    }
}

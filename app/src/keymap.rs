//! Keymaps are data: the defaults are compiled in (default_keymap.toml), a user TOML file
//! overrides any subset, and the help line is generated from the bindings so it cannot drift.

use std::path::Path;

use anyhow::{Context, Result, bail};
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

use crate::action::Action;

const DEFAULTS: &str = include_str!("default_keymap.toml");

/// The sections of a keymap (one per input mode).
pub(crate) const MODES: [&str; 10] = [
    "global",
    "text",
    "log",
    "plan",
    "rollout",
    "teleop",
    "episodes",
    "annotate",
    "queue",
    "perception",
];

/// A key with modifiers, as written in the TOML (`ctrl-c`, `enter`, `K`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Key {
    code: KeyCode,
    ctrl: bool,
    alt: bool,
}

impl Key {
    /// Parses `ctrl-c`, `alt-x`, `enter`, `f5`, `K`, `space`, …
    pub(crate) fn parse(text: &str) -> Result<Self> {
        let mut rest = text;
        let (mut ctrl, mut alt) = (false, false);
        loop {
            if let Some(r) = rest.strip_prefix("ctrl-") {
                ctrl = true;
                rest = r;
            } else if let Some(r) = rest.strip_prefix("alt-") {
                alt = true;
                rest = r;
            } else {
                break;
            }
        }
        let code = match rest {
            "enter" => KeyCode::Enter,
            "esc" => KeyCode::Esc,
            "tab" => KeyCode::Tab,
            "backtab" => KeyCode::BackTab,
            "backspace" => KeyCode::Backspace,
            "space" => KeyCode::Char(' '),
            "up" => KeyCode::Up,
            "down" => KeyCode::Down,
            "left" => KeyCode::Left,
            "right" => KeyCode::Right,
            "pageup" => KeyCode::PageUp,
            "pagedown" => KeyCode::PageDown,
            "home" => KeyCode::Home,
            "end" => KeyCode::End,
            "delete" => KeyCode::Delete,
            f if f.len() > 1 && f.starts_with('f') && f[1..].parse::<u8>().is_ok() => {
                KeyCode::F(f[1..].parse().unwrap_or(1))
            }
            c if c.chars().count() == 1 => KeyCode::Char(c.chars().next().unwrap_or(' ')),
            other => bail!("unknown key {other:?} in {text:?}"),
        };
        Ok(Self { code, ctrl, alt })
    }

    /// The key of a terminal event (shift is part of the character).
    pub(crate) fn from_event(ev: &KeyEvent) -> Self {
        Self {
            code: ev.code,
            ctrl: ev.modifiers.contains(KeyModifiers::CONTROL),
            alt: ev.modifiers.contains(KeyModifiers::ALT),
        }
    }

    /// The label shown in the help line.
    pub(crate) fn label(&self) -> String {
        let base = match self.code {
            KeyCode::Enter => "⏎".into(),
            KeyCode::Esc => "esc".into(),
            KeyCode::Tab => "tab".into(),
            KeyCode::BackTab => "S-tab".into(),
            KeyCode::Backspace => "⌫".into(),
            KeyCode::Char(' ') => "space".into(),
            KeyCode::Up => "↑".into(),
            KeyCode::Down => "↓".into(),
            KeyCode::Left => "←".into(),
            KeyCode::Right => "→".into(),
            KeyCode::PageUp => "PgUp".into(),
            KeyCode::PageDown => "PgDn".into(),
            KeyCode::F(n) => format!("F{n}"),
            KeyCode::Char(c) => c.to_string(),
            other => format!("{other:?}"),
        };
        match (self.ctrl, self.alt) {
            (true, _) => format!("^{base}"),
            (_, true) => format!("M-{base}"),
            _ => base,
        }
    }
}

/// The user's keymap file the defaults promise: `$XDG_CONFIG_HOME/sadp/keymap.toml` (else
/// `~/.config/sadp/keymap.toml`).
pub(crate) fn user_file() -> std::path::PathBuf {
    crate::config::config_dir().join("keymap.toml")
}

/// Bindings per mode, in file order (so the help line reads like the file).
#[derive(Debug, Clone)]
pub(crate) struct Keymap {
    modes: Vec<(String, Vec<(Key, Action)>)>,
}

impl Keymap {
    /// The compiled-in defaults.
    pub(crate) fn defaults() -> Result<Self> {
        Self::from_toml(DEFAULTS).context("the compiled-in keymap")
    }

    /// Defaults overridden by the user file: `path` (`--keymap`, which must exist), else
    /// [`user_file`] when it exists. A malformed file is an error naming it.
    pub(crate) fn load(path: Option<&Path>) -> Result<Self> {
        Self::load_from(path, &user_file())
    }

    fn load_from(explicit: Option<&Path>, user_default: &Path) -> Result<Self> {
        let mut map = Self::defaults()?;
        let path = match explicit {
            Some(path) => path,
            None if user_default.is_file() => user_default,
            None => return Ok(map),
        };
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading keymap {}", path.display()))?;
        let user = Self::from_toml(&text).with_context(|| format!("keymap {}", path.display()))?;
        map.merge(user);
        Ok(map)
    }

    /// Parses a keymap TOML.
    pub(crate) fn from_toml(text: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            let line = e.span().map_or(1, |span| {
                text[..span.start.min(text.len())].lines().count().max(1)
            });
            anyhow::anyhow!("not valid TOML at line {line}: {}", e.message().trim())
        })?;
        let mut modes = Vec::new();
        for (mode, bindings) in table {
            if !MODES.contains(&mode.as_str()) {
                bail!(
                    "unknown section [{mode}] (expected one of {})",
                    MODES.join(", ")
                );
            }
            let toml::Value::Table(bindings) = bindings else {
                bail!("[{mode}] must be a table of key = action");
            };
            let mut list = Vec::new();
            for (key, value) in bindings {
                let k = Key::parse(&key).with_context(|| format!("[{mode}] {key:?}"))?;
                let action: Action = value.clone().try_into().with_context(|| {
                    format!("[{mode}] {key:?} = {value}: not a bindable action")
                })?;
                list.push((k, action));
            }
            modes.push((mode, list));
        }
        Ok(Self { modes })
    }

    fn merge(&mut self, user: Self) {
        for (mode, bindings) in user.modes {
            let idx = match self.modes.iter().position(|(m, _)| *m == mode) {
                Some(i) => i,
                None => {
                    self.modes.push((mode, Vec::new()));
                    self.modes.len() - 1
                }
            };
            let list = &mut self.modes[idx].1;
            for (key, action) in bindings {
                match list.iter_mut().find(|(k, _)| *k == key) {
                    Some(slot) => slot.1 = action,
                    None => list.push((key, action)),
                }
            }
        }
    }

    fn mode(&self, mode: &str) -> &[(Key, Action)] {
        self.modes
            .iter()
            .find(|(m, _)| m == mode)
            .map_or(&[], |(_, b)| b.as_slice())
    }

    /// The action bound to `key` in `mode`, falling back to the global bindings (except while
    /// typing, where only the text bindings apply).
    pub(crate) fn lookup(&self, mode: &str, key: Key) -> Option<Action> {
        let find = |m: &str| {
            self.mode(m)
                .iter()
                .find(|(k, _)| *k == key)
                .map(|(_, a)| a.clone())
        };
        if mode == "text" {
            return find("text");
        }
        find(mode).or_else(|| find("global"))
    }

    /// The label of the first key bound to `action` in `mode` (for hints such as the status
    /// line's `l log`).
    pub(crate) fn key_for(&self, mode: &str, action: &Action) -> Option<String> {
        self.mode(mode)
            .iter()
            .find(|(_, a)| a == action)
            .map(|(k, _)| k.label())
    }

    /// The help line of a mode: `key action` pairs from the bindings.
    pub(crate) fn help(&self, mode: &str) -> String {
        let mut parts: Vec<String> = self
            .mode(mode)
            .iter()
            .map(|(k, a)| format!("{} {}", k.label(), action_label(a)))
            .collect();
        if mode != "text" {
            parts.push("tab next-screen".into());
            parts.push("q quit".into());
        }
        parts.join(" · ")
    }
}

/// Short label of an action for the help line, from its snake_case name and arguments.
fn action_label(action: &Action) -> String {
    crate::action::label(action)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossterm::event::{KeyEvent, KeyModifiers};

    fn ev(code: KeyCode, m: KeyModifiers) -> Key {
        Key::from_event(&KeyEvent::new(code, m))
    }

    #[test]
    fn defaults_parse_and_look_up_per_mode() {
        let map = Keymap::defaults().unwrap();
        let none = KeyModifiers::NONE;
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('s'), none)),
            Some(Action::StepOnce)
        );
        assert_eq!(
            map.lookup("plan", ev(KeyCode::Char('a'), none)),
            Some(Action::PlanAccept)
        );
        // Global fallback, but not while typing.
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('q'), none)),
            Some(Action::Quit)
        );
        assert_eq!(map.lookup("text", ev(KeyCode::Char('q'), none)), None);
        assert_eq!(
            map.lookup("text", ev(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Some(Action::Quit)
        );
        assert_eq!(
            map.lookup("teleop", ev(KeyCode::Left, none)),
            Some(Action::Jog("x-".into()))
        );
        assert_eq!(
            map.lookup("annotate", ev(KeyCode::Char('L'), KeyModifiers::SHIFT)),
            Some(Action::Cursor(10))
        );
    }

    /// The event log opens with the same key from every screen (no screen binds it to
    /// something else), and recover, unlock and e-stop work while it is open.
    #[test]
    fn the_log_key_is_free_on_every_screen_and_the_log_view_can_recover() {
        let map = Keymap::defaults().unwrap();
        let none = KeyModifiers::NONE;
        for mode in MODES.iter().filter(|m| !matches!(**m, "text")) {
            assert_eq!(
                map.lookup(mode, ev(KeyCode::Char('l'), none)),
                Some(Action::ToggleLog),
                "[{mode}]"
            );
        }
        assert_eq!(
            map.key_for("global", &Action::ToggleLog).as_deref(),
            Some("l")
        );
        assert_eq!(
            map.lookup("log", ev(KeyCode::Char('R'), none)),
            Some(Action::Recover)
        );
        assert_eq!(
            map.lookup("log", ev(KeyCode::Char('U'), none)),
            Some(Action::UnlockProtectiveStop)
        );
        assert_eq!(
            map.lookup("log", ev(KeyCode::Char('!'), none)),
            Some(Action::Estop)
        );
        assert_eq!(
            map.lookup("log", ev(KeyCode::Home, none)),
            Some(Action::LogHome)
        );
        assert_eq!(
            map.lookup("log", ev(KeyCode::Esc, none)),
            Some(Action::CloseLog)
        );
        let help = map.help("log");
        assert!(help.contains("e log_errors_only"), "{help}");
    }

    #[test]
    fn user_file_overrides_a_subset_and_the_help_follows() {
        let mut map = Keymap::defaults().unwrap();
        let user =
            Keymap::from_toml("[rollout]\n\"enter\" = { step = 10 }\n\"s\" = \"pause\"\n").unwrap();
        map.merge(user);
        let none = KeyModifiers::NONE;
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Enter, none)),
            Some(Action::Step(10))
        );
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('s'), none)),
            Some(Action::Pause)
        );
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('r'), none)),
            Some(Action::Run)
        );
        let help = map.help("rollout");
        assert!(help.contains("⏎ step 10"), "{help}");
        assert!(help.contains("s pause"), "{help}");
        assert!(!help.contains("step_once"), "{help}");
    }

    #[test]
    fn the_xdg_keymap_is_read_when_present_and_a_malformed_one_is_named() {
        let t = tempfile::tempdir().unwrap();
        let user = t.path().join("sadp/keymap.toml");
        let none = KeyModifiers::NONE;
        // Absent: the defaults.
        let map = Keymap::load_from(None, &user).unwrap();
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('s'), none)),
            Some(Action::StepOnce)
        );
        std::fs::create_dir_all(user.parent().unwrap()).unwrap();
        std::fs::write(&user, "[rollout]\n\"s\" = \"pause\"\n").unwrap();
        let map = Keymap::load_from(None, &user).unwrap();
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('s'), none)),
            Some(Action::Pause)
        );
        // --keymap wins over it.
        let flag = t.path().join("mine.toml");
        std::fs::write(&flag, "[rollout]\n\"s\" = \"run\"\n").unwrap();
        let map = Keymap::load_from(Some(&flag), &user).unwrap();
        assert_eq!(
            map.lookup("rollout", ev(KeyCode::Char('s'), none)),
            Some(Action::Run)
        );
        // Malformed: one error naming the file and the problem.
        std::fs::write(&user, "[rollout\n").unwrap();
        let err = format!("{:#}", Keymap::load_from(None, &user).unwrap_err());
        assert!(
            err.contains(&user.display().to_string()) && err.contains("not valid TOML at line"),
            "{err}"
        );
        assert!(!err.contains('\n'), "one line: {err}");
        // The promised path.
        assert!(user_file().ends_with("sadp/keymap.toml"));
    }

    #[test]
    fn bad_files_name_the_problem() {
        let err = format!(
            "{:#}",
            Keymap::from_toml("[rollout]\n\"s\" = \"fly\"\n").unwrap_err()
        );
        assert!(err.contains("[rollout] \"s\""), "{err}");
        let err = format!("{:#}", Keymap::from_toml("[nope]\n").unwrap_err());
        assert!(err.contains("unknown section [nope]"), "{err}");
        let err = format!(
            "{:#}",
            Keymap::from_toml("[plan]\n\"ctrl-\" = \"plan\"\n").unwrap_err()
        );
        assert!(err.contains("unknown key"), "{err}");
        // Internal actions cannot be bound.
        assert!(Keymap::from_toml("[plan]\n\"x\" = { input_char = \"x\" }\n").is_err());
    }
}

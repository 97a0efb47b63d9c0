//! Which evaluation scenes (and `metrics --predict` episodes) a bundle has seen. Episode e of
//! evaluation seed s runs scene seed s·100,000 + e. A bundle trained since 2026-12-21 (noon)
//! records the scene seeds of its training episodes per task (`policy.json`
//! `provenance.data_report.scenes`, parsed with the bundle: `PolicyInfo::trained_scenes`,
//! docs/FORMATS.md): eval warns of exactly those. An older bundle does not say; it is warned of
//! evaluation seed 0, whose scene seeds 0…E−1 are those `generate --seed 0` (every shipped
//! bundle's data) records.

use sadp_core::TaskId;

/// The scene seed of episode `episode` of evaluation seed `seed`.
pub(crate) fn scene_seed(seed: u64, episode: u32) -> u64 {
    seed * 100_000 + u64::from(episode)
}

/// Whether scene seed `seed` is among `trained` (`PolicyInfo::trained_scenes`).
pub(crate) fn is_trained_scene(trained: &[(u64, u64)], seed: u64) -> bool {
    trained.iter().any(|&(a, b)| (a..=b).contains(&seed))
}

/// The warning for `metrics --predict` when some of its episodes (`seen`, by name, of `total`)
/// were recorded on scenes their bundle was trained on.
pub(crate) fn seen_episodes_note(seen: &[String], total: usize) -> Option<String> {
    let (first, rest) = seen.split_first()?;
    let more = match rest.len() {
        0 => String::new(),
        n => format!(" and {n} more"),
    };
    Some(format!(
        "{} of {total} episodes were recorded on scenes their bundle was trained on ({first}{more}): \
         their scores are not on held-out demonstrations",
        seen.len()
    ))
}

/// The warning for `task`'s evaluation scenes that its bundle has seen (`trained`:
/// `PolicyInfo::trained_scenes`), or `None` when all are unseen.
pub(crate) fn seen_scenes_note(
    task: TaskId,
    trained: Option<&[(u64, u64)]>,
    seeds: &[u64],
    episodes: u32,
) -> Option<String> {
    let Some(trained) = trained else {
        return seeds.contains(&0).then(|| {
            format!(
                "eval seed 0 runs scene seeds 0-{}, the scenes `generate --seed 0` records as \
                 demonstrations (the shipped bundles were trained on them): its success is not on \
                 unseen scenes; seeds 1 and up are",
                episodes.saturating_sub(1)
            )
        });
    };
    let seen: Vec<u64> = seeds
        .iter()
        .flat_map(|&s| (0..episodes).map(move |e| scene_seed(s, e)))
        .filter(|&v| is_trained_scene(trained, v))
        .collect();
    if seen.is_empty() {
        return None;
    }
    let total = seeds.len() as u64 * u64::from(episodes);
    Some(format!(
        "{}: {} of {total} evaluation scenes are scenes of the bundle's training set (scene seeds \
         {}): its success there is not on unseen scenes",
        task.name(),
        seen.len(),
        ranges_text(&seen)
    ))
}

/// Sorted seeds as `a-b, c, …` (at most four ranges, then how many more there are).
fn ranges_text(seeds: &[u64]) -> String {
    let mut ranges: Vec<(u64, u64)> = Vec::new();
    for &s in seeds {
        match ranges.last_mut() {
            Some((_, b)) if *b + 1 == s => *b = s,
            _ => ranges.push((s, s)),
        }
    }
    let mut parts: Vec<String> = ranges
        .iter()
        .take(4)
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}-{b}")
            }
        })
        .collect();
    if ranges.len() > 4 {
        parts.push(format!("and {} more", ranges.len() - 4));
    }
    parts.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bundle_that_records_its_scenes_is_warned_of_exactly_those() {
        let task = TaskId::OpenDrawer;
        let trained = [(0, 39), (100_005, 100_009)];
        // Seed 1's scenes 100005-100009 were demonstrations of this task; seeds 2 and 3 none.
        let note = seen_scenes_note(task, Some(&trained), &[1, 2, 3], 20).unwrap();
        assert_eq!(
            note,
            "open_drawer: 5 of 60 evaluation scenes are scenes of the bundle's training set \
             (scene seeds 100005-100009): its success there is not on unseen scenes"
        );
        // Seed 0 is seen only through the recorded seeds, not by rule.
        assert_eq!(seen_scenes_note(task, Some(&trained), &[2, 3], 20), None);
        let note = seen_scenes_note(task, Some(&trained), &[0], 50).unwrap();
        assert!(note.starts_with("open_drawer: 40 of 50 "), "{note}");
        // Scenes apart are named apart, and a long list is cut short.
        let note = seen_scenes_note(task, Some(&trained), &[0, 1], 8).unwrap();
        assert!(note.contains("(scene seeds 0-7, 100005-100007)"), "{note}");
        assert!(is_trained_scene(&trained, 100_005) && !is_trained_scene(&trained, 100_010));
        assert_eq!(seen_episodes_note(&[], 4), None);
        assert_eq!(
            seen_episodes_note(&["a.mcap".into(), "b.mcap".into()], 4).as_deref(),
            Some(
                "2 of 4 episodes were recorded on scenes their bundle was trained on (a.mcap and \
                 1 more): their scores are not on held-out demonstrations"
            )
        );
        assert_eq!(
            ranges_text(&[1, 3, 5, 7, 9, 10, 11]),
            "1, 3, 5, 7, and 1 more"
        );
        // A task the bundle has no demonstrations of has seen none of its scenes.
        assert_eq!(
            seen_scenes_note(TaskId::SlideBlockToTarget, Some(&[]), &[0], 20),
            None
        );
    }

    #[test]
    fn an_older_bundle_is_warned_of_seed_0() {
        assert_eq!(
            seen_scenes_note(TaskId::OpenDrawer, None, &[1, 2, 3], 20),
            None
        );
        let note = seen_scenes_note(TaskId::OpenDrawer, None, &[2, 0], 20).unwrap();
        assert!(
            note.starts_with("eval seed 0 runs scene seeds 0-19, the"),
            "{note}"
        );
    }
}

//! Markdown reports: paper Table I (success mean ± std over seeds per task) and Table III
//! (continuation prediction). Every report names the bundle, the dataset and the seeds.

use std::fmt::Write as _;

use crate::ContinuationMetrics;

/// What a report was computed from; printed at the top of every report.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Provenance {
    /// Policy bundle (path or id, and its hash when known).
    pub bundle: String,
    /// Dataset: the episode folder, store or export the episodes came from.
    pub dataset: String,
    /// Seeds (evaluation seeds, or the training seed of the bundle).
    pub seeds: Vec<u64>,
    /// Extra lines (label source, switching mode, episodes per seed, …).
    pub notes: Vec<String>,
}

impl Provenance {
    /// The provenance block, as Markdown bullet lines.
    pub fn markdown(&self) -> String {
        let seeds = if self.seeds.is_empty() {
            "none given".to_owned()
        } else {
            self.seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut s = format!(
            "- bundle: `{}`\n- dataset: `{}`\n- seeds: {seeds}\n",
            self.bundle, self.dataset
        );
        for n in &self.notes {
            let _ = writeln!(s, "- {n}");
        }
        s
    }
}

fn pct(x: f64) -> String {
    format!("{:.1}", 100.0 * x)
}

/// The header of Table III.
pub fn table3_header() -> String {
    "| Task | BAcc | P | R | F1 | Exact | Early | Missed |\n|---|---|---|---|---|---|---|---|\n"
        .to_owned()
}

/// One Table III row (percentages, one decimal).
pub fn table3_row(task: &str, m: &ContinuationMetrics) -> String {
    format!(
        "| {task} | {} | {} | {} | {} | {} | {} | {} |",
        pct(m.balanced_accuracy),
        pct(m.precision),
        pct(m.recall),
        pct(m.f1),
        pct(m.exact),
        pct(m.early),
        pct(m.missed)
    )
}

/// Table III with one row per task and, for several tasks, the Average row (mean of the task
/// rows, as in the paper).
pub fn table3(rows: &[(String, ContinuationMetrics)]) -> String {
    let mut s = table3_header();
    for (task, m) in rows {
        s.push_str(&table3_row(task, m));
        s.push('\n');
    }
    if rows.len() > 1 {
        let n = rows.len() as f64;
        let avg =
            |f: fn(&ContinuationMetrics) -> f64| rows.iter().map(|(_, m)| f(m)).sum::<f64>() / n;
        let _ = writeln!(
            s,
            "| Average | {} | {} | {} | {} | {} | {} | {} |",
            pct(avg(|m| m.balanced_accuracy)),
            pct(avg(|m| m.precision)),
            pct(avg(|m| m.recall)),
            pct(avg(|m| m.f1)),
            pct(avg(|m| m.exact)),
            pct(avg(|m| m.early)),
            pct(avg(|m| m.missed))
        );
    }
    s
}

/// Successes of one seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedSuccess {
    pub seed: u64,
    pub successes: u32,
    pub episodes: u32,
}

impl SeedSuccess {
    /// Success rate in percent (0 for no episodes).
    pub fn rate(&self) -> f64 {
        if self.episodes == 0 {
            0.0
        } else {
            100.0 * f64::from(self.successes) / f64::from(self.episodes)
        }
    }
}

/// Mean and sample standard deviation (n - 1; 0 for fewer than two values), as the paper's
/// "mean ± std over 3 seeds" (93.3 ± 7.6 is 85, 95, 100).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// Success of a model on one task over seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSuccess {
    pub task: String,
    pub seeds: Vec<SeedSuccess>,
}

impl TaskSuccess {
    /// Mean ± std of the per-seed success rates, in percent.
    pub fn mean_std(&self) -> (f64, f64) {
        mean_std(&self.seeds.iter().map(SeedSuccess::rate).collect::<Vec<_>>())
    }
}

/// Table I for one model: a column per task and the Average of the task means.
pub fn table1(model: &str, tasks: &[TaskSuccess]) -> String {
    let mut s = String::from("| Model |");
    for t in tasks {
        let _ = write!(s, " {} |", t.task);
    }
    s.push_str(" Average |\n|---|");
    s.push_str(&"---|".repeat(tasks.len() + 1));
    s.push('\n');
    s.push_str(&table1_row(model, tasks));
    s.push('\n');
    s
}

/// One Table I row: `| model | 93.3 ± 7.6 | … | average |`.
pub fn table1_row(model: &str, tasks: &[TaskSuccess]) -> String {
    let mut s = format!("| {model} |");
    let mut means = Vec::with_capacity(tasks.len());
    for t in tasks {
        let (m, sd) = t.mean_std();
        means.push(m);
        let _ = write!(s, " {m:.1} ± {sd:.1} |");
    }
    let (avg, _) = mean_std(&means);
    let _ = write!(s, " {avg:.1} |");
    s
}

/// Per-seed detail lines of an evaluation.
pub fn seed_table(tasks: &[TaskSuccess]) -> String {
    let mut s =
        String::from("| Task | Seed | Successes | Episodes | Success % |\n|---|---|---|---|---|\n");
    for t in tasks {
        for r in &t.seeds {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.1} |",
                t.task,
                r.seed,
                r.successes,
                r.episodes,
                r.rate()
            );
        }
    }
    s
}

/// The continuation-metrics report (`sadp-tui metrics`).
pub fn metrics_report(
    prov: &Provenance,
    rows: &[(String, ContinuationMetrics)],
    figures: &[(String, String)],
) -> String {
    let mut s = String::from("# Continuation prediction (paper Table III)\n\n");
    s.push_str(&prov.markdown());
    if let Some((_, m)) = rows.first() {
        let _ = writeln!(s, "- tau: {:.2}", m.tau);
    }
    s.push_str("\n## Table III (%)\n\n");
    s.push_str(&table3(rows));
    s.push_str("\n## Counts\n\n| Task | Episodes | Frames | TP | FP | FN | TN | Segments | Frames within ±0.05 of tau |\n|---|---|---|---|---|---|---|---|---|\n");
    for (task, m) in rows {
        let c = m.confusion;
        let t = m.timing;
        let _ = writeln!(
            s,
            "| {task} | {} | {} | {} | {} | {} | {} | {} | {:.2} % |",
            m.episodes,
            m.frames,
            c.tp,
            c.fp,
            c.fn_,
            c.tn,
            t.exact + t.early + t.missed,
            100.0 * m.near_threshold
        );
    }
    s.push_str(
        "\nPositive class: boundary frames (y = 0); predicted positive: p_t < tau. Timing per \
         segment: the trigger is the segment's first frame with p_t < tau; exact = on the \
         boundary frame, early = before it, missed = none in the segment. Scores are teacher-forced \
         (the labelled subgoal is active on every frame).\n",
    );
    if !figures.is_empty() {
        s.push_str("\n## Figures\n\n");
        for (caption, file) in figures {
            let _ = writeln!(s, "![{caption}]({file})\n");
        }
    }
    s
}

/// Where a task's rollouts got to: for each subgoal of the plan, how many episodes reached it
/// (its completion predicate held, the subgoals before it having held in order) and how many
/// ended with the policy's active subgoal on it. Separates an action failure (the predicate never
/// holds) from a switching failure (the policy moved on early, or stayed on a finished subgoal).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SubgoalProgress {
    pub task: String,
    /// The plan's subgoal texts, in order.
    pub subgoals: Vec<String>,
    /// Episodes whose subgoal `k` was reached (`reached[k]` never exceeds `reached[k - 1]`).
    pub reached: Vec<u32>,
    /// Episodes that ended with subgoal `k` active; the last entry (index `subgoals.len()`)
    /// counts the episodes whose policy finished the plan.
    pub active_at_end: Vec<u32>,
    pub episodes: u32,
}

impl SubgoalProgress {
    /// No episode counted yet.
    pub fn new(task: &str, subgoals: Vec<String>) -> Self {
        let n = subgoals.len();
        Self {
            task: task.to_owned(),
            subgoals,
            reached: vec![0; n],
            active_at_end: vec![0; n + 1],
            episodes: 0,
        }
    }

    /// Counts one episode: `reached` subgoals held in order, `active` the policy's subgoal
    /// index at the end (`subgoals.len()` when it finished the plan; larger values clamp).
    pub fn add(&mut self, reached: usize, active: usize) {
        for r in self.reached.iter_mut().take(reached) {
            *r += 1;
        }
        let last = self.active_at_end.len() - 1;
        self.active_at_end[active.min(last)] += 1;
        self.episodes += 1;
    }

    /// The first subgoal that most episodes did not reach: `(index, episodes that stopped
    /// before it)`, or `None` when every episode reached every subgoal.
    pub fn bottleneck(&self) -> Option<(usize, u32)> {
        let mut before = self.episodes;
        let mut worst: Option<(usize, u32)> = None;
        for (k, &r) in self.reached.iter().enumerate() {
            let lost = before - r.min(before);
            if lost > 0 && worst.is_none_or(|(_, w)| lost > w) {
                worst = Some((k, lost));
            }
            before = r.min(before);
        }
        worst
    }
}

/// The subgoal-progress table of the evaluation report.
pub fn progress_table(progress: &[SubgoalProgress]) -> String {
    let mut s = String::from(
        "| Task | # | Subgoal | Reached | Active at the end |\n|---|---|---|---|---|\n",
    );
    for p in progress {
        for (k, text) in p.subgoals.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {}/{} | {} |",
                p.task,
                k + 1,
                text.replace('|', "\\|"),
                p.reached[k],
                p.episodes,
                p.active_at_end[k]
            );
        }
        let _ = writeln!(
            s,
            "| {} | end | (plan finished) | | {} |",
            p.task,
            p.active_at_end[p.subgoals.len()]
        );
    }
    s
}

/// The evaluation report (`sadp-tui eval`); `progress` may be empty (a robot without subgoal
/// predicates).
pub fn eval_report(
    prov: &Provenance,
    model: &str,
    tasks: &[TaskSuccess],
    progress: &[SubgoalProgress],
) -> String {
    let mut s = String::from("# Task success (paper Table I)\n\n");
    s.push_str(&prov.markdown());
    s.push_str("\n## Table I (success %, mean ± std over seeds)\n\n");
    s.push_str(&table1(model, tasks));
    s.push_str("\n## Per seed\n\n");
    s.push_str(&seed_table(tasks));
    if !progress.is_empty() {
        s.push_str(
            "\n## Where episodes got to\n\nReached: the simulator's completion predicate of \
             the subgoal held, every earlier one having held before it (checked every step, \
             whatever the policy's active subgoal). Active at the end: the policy's subgoal when \
             the episode ended. Reached ≫ active means a missed switch; active ≫ reached, an \
             early one.\n\n",
        );
        s.push_str(&progress_table(progress));
    }
    s
}

//! One-shot planning jobs: a thread per request, so an LLM round trip never blocks the UI.

use std::sync::Arc;
use std::sync::mpsc::Sender;

use sadp_planner::Planner;

use crate::report::{Event, Report};

/// Plans `instruction` over `objects` on a new thread; the answer is one final
/// [`Event::PlanReady`].
pub(crate) fn spawn(
    planner: Arc<dyn Planner>,
    instruction: String,
    objects: Vec<String>,
    tx: Sender<Report>,
) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("sadp-planner".into())
        .spawn(move || {
            let result = planner
                .plan(&instruction, &objects)
                .map_err(|e| e.to_string());
            let _ = tx.send(Report::done(Event::PlanReady(result)));
        })
        .map(drop)
}

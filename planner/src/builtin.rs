//! The built-in planner (the embedded default, no network): recognises instructions of the nine
//! task families in varied wording and returns the family's plan; refuses anything else with a
//! message that lists what it understands.

use sadp_core::{Plan, TaskId};

use crate::families::plan_for_task;
use crate::planner::{check_scene_objects, excerpt};
use crate::{PlanError, Planner};

/// Object concepts and the phrases that name them. Longer phrases are matched first, so
/// "rubbish bin" is a bin and "toy box" a box.
const CONCEPTS: &[(Concept, &[&str])] = &[
    (
        Concept::Rubbish,
        &[
            "rubbish",
            "trash",
            "garbage",
            "litter",
            "waste",
            "junk",
            "crumpled paper",
            "paper ball",
        ],
    ),
    (
        Concept::Bin,
        &[
            "bin",
            "dustbin",
            "trash can",
            "garbage can",
            "wastebasket",
            "waste basket",
            "rubbish bin",
            "trash bin",
            "waste bin",
            "garbage bin",
            "litter bin",
            "trashcan",
        ],
    ),
    (Concept::Block, &["block", "cube", "brick"]),
    (
        Concept::Target,
        &[
            "target", "goal", "marker", "mark", "spot", "square", "zone", "pad",
        ],
    ),
    (
        Concept::Meat,
        &[
            "meat", "chicken", "steak", "sausage", "burger", "patty", "beef", "pork",
        ],
    ),
    (Concept::Grill, &["grill", "barbecue", "bbq", "griddle"]),
    (Concept::Drawer, &["drawer", "drawers"]),
    (Concept::Handle, &["handle", "drawer handle"]),
    (Concept::Item, &["item", "object", "thing"]),
    (Concept::Sponge, &["sponge"]),
    (Concept::Plate, &["plate", "dish", "saucer"]),
    (
        Concept::Toy,
        &[
            "toy",
            "teddy",
            "teddy bear",
            "doll",
            "plush",
            "stuffed animal",
        ],
    ),
    (
        Concept::Box,
        &["box", "toy box", "toybox", "container", "crate", "chest"],
    ),
    (Concept::Lid, &["lid", "cover"]),
];

const NEGATIONS: &[&str] = &["not", "don't", "dont", "never", "without", "nor"];
const OPEN_WORDS: &[&str] = &["open", "opened", "opening", "pull", "unclose"];
const CLOSE_WORDS: &[&str] = &["close", "closed", "closing", "shut", "push"];
const PUT_WORDS: &[&str] = &[
    "put", "place", "store", "stow", "drop", "insert", "pack", "deposit", "set", "move",
    "transfer", "tidy",
];
const OFF_WORDS: &[&str] = &[
    "off", "remove", "take", "clear", "from", "away", "lift", "get", "unload",
];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Concept {
    Rubbish,
    Bin,
    Block,
    Target,
    Meat,
    Grill,
    Drawer,
    Handle,
    Item,
    Sponge,
    Plate,
    Toy,
    Box,
    Lid,
}

/// The embedded rule-based planner for the nine task families.
#[derive(Debug, Clone, Copy, Default)]
pub struct BuiltinPlanner;

impl BuiltinPlanner {
    pub fn new() -> Self {
        Self
    }

    /// The task family an instruction asks for, or why it cannot tell.
    pub fn classify(&self, instruction: &str) -> Result<TaskId, PlanError> {
        let refuse = |reason: &str| PlanError::Unrecognised {
            instruction: instruction.trim().to_owned(),
            reason: reason.to_owned(),
            understood: understood(),
        };
        let words = words(instruction);
        if words.is_empty() {
            return Err(refuse("the instruction is empty"));
        }
        if words.iter().any(|w| NEGATIONS.contains(&w.as_str())) {
            return Err(refuse(
                "negated instructions are not supported; say what to do",
            ));
        }
        let concepts = concepts(&words);
        let has = |c: Concept| concepts.contains(&c);
        let any_word = |set: &[&str]| words.iter().any(|w| set.contains(&w.as_str()));
        let rubbish = has(Concept::Rubbish) || has(Concept::Bin);
        let slide = has(Concept::Block) || has(Concept::Target);
        let meat = has(Concept::Meat) || has(Concept::Grill);
        let sponge = has(Concept::Sponge) || has(Concept::Plate);
        let toy = has(Concept::Toy) || has(Concept::Box) || has(Concept::Lid);
        let drawer = has(Concept::Drawer) || has(Concept::Handle);
        let groups = [rubbish, slide, meat, sponge, toy, drawer]
            .iter()
            .filter(|g| **g)
            .count();
        // The toy families combine the toy with a box or a drawer.
        if has(Concept::Toy) && drawer && !has(Concept::Box) && !has(Concept::Lid) && groups == 2 {
            return Ok(TaskId::ToyInDrawerClose);
        }
        if groups > 1 {
            return Err(refuse(
                "it names objects of more than one task; give one task at a time",
            ));
        }
        if rubbish {
            if any_word(&["from", "empty", "out"])
                && has(Concept::Bin)
                && !any_word(&["throw", "toss"])
            {
                return Err(refuse("only putting rubbish into the bin is supported"));
            }
            return Ok(TaskId::PutRubbishInBin);
        }
        if slide {
            return Ok(TaskId::SlideBlockToTarget);
        }
        if meat {
            if !any_word(OFF_WORDS) {
                return Err(refuse("only taking the meat off the grill is supported"));
            }
            return Ok(TaskId::MeatOffGrill);
        }
        if sponge {
            return Ok(TaskId::SpongeInPlate);
        }
        if toy {
            if !has(Concept::Toy) && !any_word(PUT_WORDS) {
                return Err(refuse("say what goes into the box (the toy)"));
            }
            return Ok(TaskId::ToyInBoxClose);
        }
        if drawer {
            if has(Concept::Item) || any_word(PUT_WORDS) {
                return Ok(TaskId::PutItemInDrawer);
            }
            return match (
                verb_used(&words, OPEN_WORDS),
                verb_used(&words, CLOSE_WORDS),
            ) {
                (true, false) => Ok(TaskId::OpenDrawer),
                (false, true) => Ok(TaskId::CloseDrawer),
                (true, true) => Err(refuse("it asks to both open and close the drawer")),
                (false, false) => Err(refuse("say whether to open or close the drawer")),
            };
        }
        if has(Concept::Item) {
            return Err(refuse("say where the item goes (the drawer)"));
        }
        Err(refuse(&format!(
            "no known object in {}",
            excerpt(instruction, 80)
        )))
    }
}

impl Planner for BuiltinPlanner {
    fn name(&self) -> String {
        "builtin".to_owned()
    }

    fn plan(&self, instruction: &str, scene_objects: &[String]) -> Result<Plan, PlanError> {
        let task = self.classify(instruction)?;
        let plan = plan_for_task(task, instruction)?;
        check_scene_objects(&plan, scene_objects)?;
        Ok(plan)
    }
}

/// The canonical instruction of every family, for refusal messages.
fn understood() -> String {
    TaskId::ALL
        .iter()
        .map(|t| format!("{:?}", t.instruction()))
        .collect::<Vec<_>>()
        .join(", ")
        + " (and rewordings of these)"
}

/// Whether one of `verbs` occurs as a verb, not as an adjective after an article ("close the
/// open drawer" closes it).
fn verb_used(words: &[String], verbs: &[&str]) -> bool {
    const ARTICLES: &[&str] = &["the", "a", "an", "this", "that"];
    words.iter().enumerate().any(|(i, w)| {
        verbs.contains(&w.as_str()) && (i == 0 || !ARTICLES.contains(&words[i - 1].as_str()))
    })
}

/// Lower-case words; punctuation other than apostrophes separates words.
fn words(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !(c.is_alphanumeric() || c == '\''))
        .filter(|w| !w.is_empty())
        .map(|w| w.trim_matches('\'').to_owned())
        .filter(|w| !w.is_empty())
        .collect()
}

/// The object concepts named in `words`, longest phrase first, each word used once.
fn concepts(words: &[String]) -> Vec<Concept> {
    let mut phrases: Vec<(Concept, Vec<&str>)> = CONCEPTS
        .iter()
        .flat_map(|(c, names)| names.iter().map(move |n| (*c, n.split(' ').collect())))
        .collect();
    phrases.sort_by_key(|(_, p)| std::cmp::Reverse(p.len()));
    let mut found = Vec::new();
    let mut i = 0;
    'outer: while i < words.len() {
        for (concept, phrase) in &phrases {
            let end = i + phrase.len();
            if end <= words.len()
                && words[i..end]
                    .iter()
                    .zip(phrase)
                    .all(|(w, p)| w == p || singular(w) == *p)
            {
                found.push(*concept);
                i = end;
                continue 'outer;
            }
        }
        i += 1;
    }
    found
}

/// "blocks" → "block" (plural of a single-word name).
fn singular(word: &str) -> &str {
    word.strip_suffix('s').unwrap_or(word)
}

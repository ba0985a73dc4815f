//! The scenario files' old spellings: still read, and noted once.
//!
//! The two tasks are `stereo` and `eye-in-hand`; "Kim" and "Malis" name
//! only the papers' laws, and a law is named by what it does, not by an
//! equation number. Files written before the vocabulary was settled use
//! `[kim]`, `[malis]`, `task.kind = "wrist"` and `hybrid-26`-style law
//! names. They load as before (serde aliases); this module finds those
//! spellings in the parsed TOML, before it is deserialised, so that a
//! file's author is told the new one (`log::warn!`, once per note and
//! process: a benchmark loads one file for every case).

use std::collections::HashSet;
use std::fmt;
use std::path::Path;
use std::sync::{Mutex, OnceLock};

/// The tables that were renamed: (old, new).
const RENAMED_TABLES: [(&str, &str); 2] = [("kim", "stereo"), ("malis", "eye_in_hand")];

/// The task kind that was renamed.
const RENAMED_TASK_KIND: (&str, &str) = ("wrist", "eye-in-hand");

/// The eye-in-hand laws that were named by Malis's equation numbers.
pub(crate) const RENAMED_LAWS: [(&str, &str); 3] = [
    ("hybrid-26", "malis-transpose"),
    ("hybrid-22", "malis-decoupled"),
    ("hybrid-26-planned", "malis-transpose-planned"),
];

/// An old spelling found in a scenario (or a `--set`): what it says and
/// what to write instead.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Deprecation {
    /// As written, e.g. `[kim]` or `task.kind = "wrist"`.
    pub old: String,
    /// The spelling to use, e.g. `[stereo]`.
    pub new: String,
}

impl fmt::Display for Deprecation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} is deprecated (read as {}): write {}",
            self.old, self.new, self.new
        )
    }
}

/// The table a scenario's top-level `name` is read as: its new name if it
/// is an old one (`kim` is read as `stereo`), else itself.
pub(crate) fn modern_table(name: &str) -> &str {
    RENAMED_TABLES
        .iter()
        .find(|(old, _)| *old == name)
        .map_or(name, |(_, new)| new)
}

/// The new name of a law named by an equation number (`hybrid-26`), if
/// `name` is one.
pub(crate) fn renamed_law(name: &str) -> Option<&'static str> {
    RENAMED_LAWS
        .iter()
        .find(|(old, _)| *old == name)
        .map(|(_, new)| *new)
}

/// The old spellings in a parsed scenario file.
pub(crate) fn deprecations_in(table: &toml::Table) -> Vec<Deprecation> {
    let mut found = Vec::new();
    for (old, new) in RENAMED_TABLES {
        if let Some(section) = table.get(old) {
            found.push(Deprecation {
                old: format!("[{old}]"),
                new: format!("[{new}]"),
            });
            let law = section.get("law").and_then(toml::Value::as_str);
            found.extend(law.and_then(|law| law_deprecation(new, law)));
        }
    }
    if let Some(law) = table
        .get("eye_in_hand")
        .and_then(|section| section.get("law"))
        .and_then(toml::Value::as_str)
    {
        found.extend(law_deprecation("eye_in_hand", law));
    }
    let kind = table
        .get("task")
        .and_then(|task| task.get("kind"))
        .and_then(toml::Value::as_str);
    if kind == Some(RENAMED_TASK_KIND.0) {
        found.push(task_kind_deprecation());
    }
    found
}

fn law_deprecation(table: &str, law: &str) -> Option<Deprecation> {
    renamed_law(law).map(|new| Deprecation {
        old: format!("{table}.law = \"{law}\""),
        new: format!("{table}.law = \"{new}\""),
    })
}

fn task_kind_deprecation() -> Deprecation {
    let (old, new) = RENAMED_TASK_KIND;
    Deprecation {
        old: format!("task.kind = \"{old}\""),
        new: format!("task.kind = \"{new}\""),
    }
}

/// A `--set key=value` with its key in the new spelling (`kim.law=...`
/// becomes `stereo.law=...`: the scenario it applies to is written in the
/// new one), and the note, if it used an old spelling.
pub(crate) fn modernise_override(assignment: &str) -> (String, Vec<Deprecation>) {
    let Some((key, value)) = assignment.split_once('=') else {
        return (assignment.to_owned(), Vec::new());
    };
    let (key, value) = (key.trim(), value.trim());
    let unquoted = value.trim_matches(|c| c == '"' || c == '\'');
    let mut found = Vec::new();
    let mut key = key.to_owned();
    if let Some((head, rest)) = key.split_once('.')
        && let Some((_, new)) = RENAMED_TABLES.iter().find(|(old, _)| *old == head)
    {
        found.push(Deprecation {
            old: format!("--set {head}.{rest}"),
            new: format!("--set {new}.{rest}"),
        });
        key = format!("{new}.{rest}");
    }
    if key == "eye_in_hand.law"
        && let Some(new) = renamed_law(unquoted)
    {
        found.push(Deprecation {
            old: format!("--set {key}={unquoted}"),
            new: format!("--set {key}={new}"),
        });
    }
    if key == "task.kind" && unquoted == RENAMED_TASK_KIND.0 {
        found.push(Deprecation {
            old: format!("--set task.kind={unquoted}"),
            new: format!("--set task.kind={}", RENAMED_TASK_KIND.1),
        });
    }
    (format!("{key}={value}"), found)
}

/// Logs each note about `file` once per process (`log::warn!`: the CLI
/// prints it on stderr, Python raises it as a `DeprecationWarning`).
pub(crate) fn note(file: &Path, deprecations: &[Deprecation]) {
    static NOTED: OnceLock<Mutex<HashSet<String>>> = OnceLock::new();
    let mut noted = NOTED
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    for deprecation in deprecations {
        let message = format!("{}: {deprecation}", file.display());
        if noted.insert(message.clone()) {
            log::warn!(target: "servocell::deprecated", "{message}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn every_old_spelling_in_a_file_is_found_and_the_new_ones_are_not() {
        let old = table(
            "[task]\nkind = \"wrist\"\n[kim]\nlaw = \"global-newton\"\n[malis]\nlaw = \"hybrid-26-planned\"\n",
        );
        let found: Vec<String> = deprecations_in(&old)
            .iter()
            .map(|d| d.old.clone())
            .collect();
        assert_eq!(
            found,
            [
                "[kim]",
                "[malis]",
                "eye_in_hand.law = \"hybrid-26-planned\"",
                "task.kind = \"wrist\""
            ]
        );
        let new = table(
            "[task]\nkind = \"eye-in-hand\"\n[stereo]\nlaw = \"global-newton\"\n[eye_in_hand]\nlaw = \"malis-transpose-planned\"\n",
        );
        assert!(deprecations_in(&new).is_empty());
        let law_only = table("[eye_in_hand]\nlaw = \"hybrid-22\"\n");
        assert_eq!(
            deprecations_in(&law_only)[0].to_string(),
            "eye_in_hand.law = \"hybrid-22\" is deprecated (read as eye_in_hand.law = \"malis-decoupled\"): write eye_in_hand.law = \"malis-decoupled\""
        );
    }

    #[test]
    fn an_old_override_key_is_rewritten_and_noted() {
        let (set, found) = modernise_override("kim.error_angle_deg = 8");
        assert_eq!(set, "stereo.error_angle_deg=8");
        assert_eq!(found[0].new, "--set stereo.error_angle_deg");
        let (set, found) = modernise_override("malis.law='hybrid-26'");
        assert_eq!(set, "eye_in_hand.law='hybrid-26'");
        assert_eq!(found.len(), 2);
        assert_eq!(found[1].new, "--set eye_in_hand.law=malis-transpose");
        let (set, found) = modernise_override("task.kind=wrist");
        assert_eq!((set.as_str(), found.len()), ("task.kind=wrist", 1));
        let (set, found) = modernise_override("stereo.kim_like=1");
        assert_eq!((set.as_str(), found.len()), ("stereo.kim_like=1", 0));
        assert_eq!(modernise_override("no assignment").0, "no assignment");
    }
}

//! Targets 1 and 2: the scenario file and the `--set` parser, both run as
//! `servocell run [FILE] --set ... --out out`.

use crate::mutate::{self, Gen};
use crate::{Case, Seeds};

/// What keeps a `run` cheap: a 0.2 s simulation and no saved frames.
pub const CHEAP: [&str; 4] = [
    "--set",
    "task.duration_s=0.2",
    "--set",
    "runtime.frame_stride=0",
];

/// The dotted keys of the schema with their default values, read from
/// `assets/default.toml` (section headers and `key =` lines, commented-out
/// keys included) plus `arm.urdf`.
pub fn schema_keys(default_toml: &str) -> Vec<(String, String)> {
    let mut keys = vec![("arm.urdf".to_owned(), "\"servocell_arm.urdf\"".to_owned())];
    let mut section = String::new();
    for line in default_toml.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix('[') {
            section = rest.trim_end_matches(']').trim().to_owned();
            continue;
        }
        let body = line.trim_start_matches('#').trim_start();
        let Some((key, value)) = body.split_once('=') else {
            continue;
        };
        // the value without a trailing comment
        let value = match value.find(" #") {
            Some(at) => &value[..at],
            None => value,
        }
        .trim()
        .to_owned();
        let key = key.trim();
        if key.is_empty()
            || !key
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        {
            continue;
        }
        let full = if section.is_empty() {
            key.to_owned()
        } else {
            format!("{section}.{key}")
        };
        if !keys.iter().any(|(k, _)| *k == full) {
            keys.push((full, value));
        }
    }
    keys
}

/// Target 1: a mutated scenario file.
pub fn scenario_case(g: &mut Gen, seeds: &Seeds) -> Case {
    let (_, base) = g.pick(&seeds.scenarios);
    let mut text = base.clone();
    let rounds = *g.skewed(&[1usize, 1, 2, 3, 5, 8]);
    let mut raw: Option<Vec<u8>> = None;
    for _ in 0..rounds {
        mutate_scenario(g, &mut text, seeds);
    }
    if g.chance(0.08) {
        let mut bytes = text.clone().into_bytes();
        for _ in 0..g.below(4) + 1 {
            mutate::mutate_bytes(g, &mut bytes);
        }
        raw = Some(bytes);
    }
    let mut args: Vec<String> = vec!["run".into(), "input.toml".into()];
    args.extend(CHEAP.iter().map(|s| s.to_string()));
    args.extend(["--out".into(), "out".into()]);
    Case {
        target: crate::Target::Scenario,
        files: vec![(
            "input.toml".into(),
            raw.unwrap_or_else(|| text.into_bytes()),
        )],
        args,
        out_dir: Some("out".into()),
        staged: Vec::new(),
    }
}

fn mutate_scenario(g: &mut Gen, text: &mut String, seeds: &Seeds) {
    let mut lines = mutate::lines(text);
    // indices of `key = value` lines and of section headers
    let values: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#') && !l.starts_with('[') && l.contains('=')
        })
        .collect();
    let headers: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i].trim_start().starts_with('['))
        .collect();
    let commented: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            l.starts_with("# ")
                && l[2..].split_once('=').is_some_and(|(k, _)| {
                    let k = k.trim();
                    !k.is_empty() && !k.contains(' ')
                })
        })
        .collect();
    match g.below(16) {
        // a value replaced by an edge number, an odd type or a word
        0..=3 if !values.is_empty() => {
            let i = *g.pick(&values);
            let (key, _) = lines[i].split_once('=').unwrap();
            lines[i] = format!("{key}= {}\n", mutate::toml_value(g));
        }
        // one number anywhere replaced or scaled
        4..=5 => {
            mutate::replace_number(g, text);
            return;
        }
        // a line deleted or duplicated
        6 if !lines.is_empty() => {
            let i = g.below(lines.len());
            lines.remove(i);
        }
        7 if !lines.is_empty() => {
            let i = g.below(lines.len());
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        // an unknown key in a section, or an unknown section
        8 => {
            let at = if headers.is_empty() {
                lines.len()
            } else {
                *g.pick(&headers) + 1
            };
            let key = if g.chance(0.5) {
                format!(
                    "{} = {}\n",
                    g.pick(&["bogus", "Duration_s", "task", "law ", "urdf", "z"]),
                    mutate::toml_value(g)
                )
            } else {
                format!(
                    "[{}]\nx = 1\n",
                    g.pick(&["bogus", "Task", "arm.extra", "task.stereo", "stereo.law"])
                )
            };
            lines.insert(at.min(lines.len()), key);
        }
        // a commented-out key switched on
        9 if !commented.is_empty() => {
            let i = *g.pick(&commented);
            lines[i] = lines[i].trim_start()[2..].to_owned();
        }
        // a key given a valid value of another key (e.g. a law name)
        10 if !values.is_empty() => {
            let i = *g.pick(&values);
            let (key, _) = lines[i].split_once('=').unwrap();
            let (_, other) = lines[*g.pick(&values)].split_once('=').unwrap();
            lines[i] = format!("{key}={other}");
        }
        // a truncated file
        11 => {
            let n = mutate::floor_boundary(text, g.below(text.len() + 1));
            text.truncate(n);
            return;
        }
        // deep nesting: values, headers, dotted keys
        12 => {
            let depth = *g.skewed(mutate::DEPTHS);
            let line = match g.below(3) {
                0 => format!("deep = {}\n", mutate::deep_toml_value(g, depth)),
                1 => format!("[{}a]\n", "a.".repeat(depth)),
                _ => format!("{}a = 1\n", "a.".repeat(depth)),
            };
            let at = g.below(lines.len() + 1);
            lines.insert(at, line);
        }
        // a section header renamed, duplicated or turned into an array of tables
        13 if !headers.is_empty() => {
            let i = *g.pick(&headers);
            let name = lines[i]
                .trim()
                .trim_matches(|c| c == '[' || c == ']')
                .to_owned();
            lines[i] = match g.below(4) {
                0 => format!("[[{name}]]\n"),
                1 => format!(
                    "[{}]\n",
                    g.pick(&[
                        "arm", "task", "kim", "malis", "runtime", "faults", "cameras", "markers"
                    ])
                ),
                2 => format!("{name} = 5\n"),
                _ => format!("[{name}]\n[{name}]\n"),
            };
        }
        // the arm's URDF pointed somewhere odd
        14 => {
            let at = headers
                .iter()
                .copied()
                .find(|&i| lines[i].trim() == "[arm]");
            let path = g.pick(&[
                "\"\"",
                "\".\"",
                "\"input.toml\"",
                "\"/dev/null\"",
                "\"missing.urdf\"",
                "\"/\"",
                "\"../../urdf/servocell_arm.urdf\"",
                "\"\\u0000\"",
                "5",
            ]);
            match at {
                Some(i) => lines.insert(i + 1, format!("urdf = {path}\n")),
                None => lines.push(format!("[arm]\nurdf = {path}\n")),
            }
        }
        // a --set style key in a file, or garbage text
        _ => {
            let at = g.below(lines.len() + 1);
            let line = if g.chance(0.5) {
                format!("{} = {}\n", g.pick(&seeds.keys).0, mutate::toml_value(g))
            } else {
                format!("{}\n", mutate::garbage_text(g, 40))
            };
            lines.insert(at, line);
        }
    }
    *text = lines.concat();
}

/// Target 2: random `--set` assignments, with or without a scenario file.
pub fn set_case(g: &mut Gen, seeds: &Seeds) -> Case {
    let mut args: Vec<String> = vec!["run".into()];
    let mut files = Vec::new();
    if g.below(4) != 0 {
        let (_, text) = g.pick(&seeds.scenarios);
        files.push(("scenario.toml".to_owned(), text.clone().into_bytes()));
        args.push("scenario.toml".into());
    }
    let mut sets = Vec::new();
    for _ in 0..*g.skewed(&[1usize, 1, 2, 3, 4, 6, 10]) {
        sets.push("--set".to_owned());
        sets.push(assignment(g, seeds));
    }
    // The cheap overrides usually come last (they win), sometimes first so
    // that the fuzzed duration and stride are the ones validated.
    if g.chance(0.7) {
        args.extend(sets);
        args.extend(CHEAP.iter().map(|s| s.to_string()));
    } else {
        args.extend(CHEAP.iter().map(|s| s.to_string()));
        args.extend(sets);
    }
    args.extend(["--out".into(), "out".into()]);
    Case {
        target: crate::Target::Set,
        files,
        args,
        out_dir: Some("out".into()),
        staged: Vec::new(),
    }
}

fn assignment(g: &mut Gen, seeds: &Seeds) -> String {
    if g.chance(0.4) {
        // a real key with its default value, one number in it changed: the
        // values that pass the parser and reach validation and the run
        let (key, value) = g.pick(&seeds.keys).clone();
        let mut value = value;
        if !mutate::replace_number(g, &mut value) && g.chance(0.5) {
            value = format!("\"{}\"", g.pick(mutate::DICTIONARY));
        }
        return format!("{key}={value}");
    }
    let key = match g.below(10) {
        0..=6 => g.pick(&seeds.keys).0.clone(),
        7 => {
            // a real key made wrong
            let k = g.pick(&seeds.keys).0.clone();
            match g.below(7) {
                0 => format!("{k}.x"),
                1 => format!(".{k}"),
                2 => format!("{k}."),
                3 => k.replace('.', ".."),
                4 => format!("{k}[0]"),
                5 => k.to_uppercase(),
                _ => format!(" {k} "),
            }
        }
        8 => g
            .pick(&[
                "",
                ".",
                "..",
                "a",
                "task",
                "arm",
                "☃",
                "é.ü",
                "a b",
                "a=b",
                "#",
                "\"task\".duration_s",
                "task.\"duration_s\"",
                "name.x",
                "seed.x",
            ])
            .to_string(),
        _ => {
            // deep dotted keys, up to what fits in one argument
            let depth = *g.skewed(&[2usize, 10, 100, 1000, 20000, 40000, 59000]);
            let part = if depth > 1000 {
                "a"
            } else {
                g.pick(&["a", "task", "kim"])
            };
            vec![part; depth].join(".")
        }
    };
    if key.len() > 100_000 {
        // such a key leaves room for a short value only
        return format!("{key}={}", g.pick(mutate::EDGE_NUMBERS));
    }
    let value = match g.below(10) {
        0..=5 => mutate::toml_value(g),
        6 => g.pick(mutate::DICTIONARY).to_string(),
        7 => mutate::garbage_text(g, 20),
        8 => {
            // nesting, within the 128 KiB limit of one argument (6 bytes a level at most)
            let depth = (*g.skewed(mutate::DEPTHS)).min(20000);
            mutate::deep_toml_value(g, depth)
        }
        _ => g
            .pick(&[
                "", " ", "=", "==", "1=2", "[", "]", "{", "\"", "'''", "1 2", "[1,", "\n",
                "x\ny = 2", "# c",
            ])
            .to_string(),
    };
    let assignment = match g.below(12) {
        0 => key.clone(), // no `=` at all
        1 => format!("{key}={value}={value}"),
        2 => format!("{key} = {value}"),
        _ => format!("{key}={value}"),
    };
    // one argument may not pass the kernel's 128 KiB
    match assignment.len() {
        0..=120_000 => assignment,
        _ if key.len() + value.len() < 120_000 => format!("{key}={value}"),
        _ => format!("a={value}"),
    }
}

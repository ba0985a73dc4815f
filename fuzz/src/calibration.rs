//! Target 5: calibration files (OpenCV's `cv::FileStorage` YAML, with and
//! without its `%YAML:1.0` line, and XML; ROS's `camera_info` YAML), the
//! samples of `tests/data/calibration/` mutated, and given to a camera of
//! the built-in scenario (or of `wrist`) by `--set
//! cameras.N[.believed].intrinsics={ calibration = "input.yaml", ... }`,
//! run as `servocell render` (its one frame per camera is the cheapest use
//! of a camera) or `servocell run` with the cheap overrides.

use crate::mutate::{self, Gen};
use crate::scenario::CHEAP;
use crate::{Case, Seeds, Target};

/// Numbers at the edges as a calibration file spells them: zeros, signs,
/// subnormals, overflow, YAML's and XML's spellings of NaN and infinity,
/// image sizes around the 8..8192 px bounds and past u32, focal lengths in
/// metres (0.0042) and around the 1..100000 px bounds, coefficients around
/// the ±1000 bound, numbers in other bases and with separators.
const EDGE_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "0.0",
    "-0.0",
    "0.",
    "1",
    "-1",
    "1e-300",
    "-1e-300",
    "5e-324",
    "1e300",
    "-1e300",
    "1e400",
    ".nan",
    ".NaN",
    "nan",
    "NaN",
    ".inf",
    "-.inf",
    "inf",
    "-inf",
    "0.0042",
    "0.0036",
    "7",
    "8",
    "9",
    "8192",
    "8193",
    "65535",
    "65536",
    "4294967295",
    "4294967296",
    "18446744073709551616",
    "-640",
    "-480",
    "100000",
    "100000.1",
    "0.999",
    "1000",
    "1000.0001",
    "-1000.0001",
    "-0.9",
    "-0.3",
    "900",
    "1e200",
    "0x280",
    "0o1200",
    "+640",
    "6.4e2",
    "640.0",
    "640.5",
    "1_000",
    "~",
    "null",
    "640px",
    "6 40",
];

/// Values of the wrong type or shape, in YAML.
const ODD_YAML: &[&str] = &[
    "",
    "~",
    "[]",
    "[1, 2]",
    "{}",
    "{rows: 1}",
    "\"640\"",
    "'640'",
    "true",
    "x",
    "!!str 640",
    "!!binary AAAA",
    "!!float 640",
    "!!int 1.5",
    "!!map {}",
    "!!python/object:os.system ls",
    "|\n  640",
    ">\n  640",
    "[[1, 2], [3, 4]]",
    "- 1\n- 2",
    "2001-12-14",
    "\"\\u0000\"",
    "☃",
];

/// What an element's text may be instead of a number, in XML.
const ODD_XML: &[&str] = &[
    "",
    " ",
    "x",
    "1 2",
    "nan",
    "NaN",
    "inf",
    "<![CDATA[640]]>",
    "&amp;",
    "&#x36;40",
    "&#0;",
    "<a>640</a>",
    "\"640\"",
    "<!-- c -->640",
    "640<!-- c -->",
];

/// Distortion models: the ones read, their other spellings, and others.
const MODELS: &[&str] = &[
    "plumb_bob",
    "equidistant",
    "fisheye",
    "rational_polynomial",
    "thin_prism",
    "none",
    "",
    "Plumb_Bob",
    "FISHEYE",
    "plumb_bob ",
    "~",
    "[plumb_bob]",
    "5",
    "\"plumb_bob\"",
];

/// Depths of nesting: past the 16 levels allowed, and far past.
const DEPTHS: &[usize] = &[15, 16, 17, 64, 128, 1000, 10_000, 100_000];

/// Target 5: a mutated calibration file for one camera.
pub fn calibration_case(g: &mut Gen, seeds: &Seeds) -> Case {
    let (name, base) = g.pick(&seeds.calibrations);
    let xml = name.ends_with(".xml");
    let mut text = base.clone();
    let rounds = *g.skewed(&[1usize, 1, 2, 3, 5, 8]);
    for _ in 0..rounds {
        if xml {
            mutate_xml(g, &mut text);
        } else {
            mutate_yaml(g, &mut text);
        }
    }
    let mut bytes = text.into_bytes();
    match g.below(40) {
        0 => bytes.splice(0..0, [0xEF, 0xBB, 0xBF]).for_each(drop),
        1 => {
            bytes = String::from_utf8_lossy(&bytes)
                .replace('\n', "\r\n")
                .into_bytes()
        }
        2..=4 => {
            for _ in 0..g.below(4) + 1 {
                mutate::mutate_bytes(g, &mut bytes);
            }
        }
        // at, just past and well past the 1 MiB a calibration file may be
        5 => {
            let size = (1usize << 20) + g.below(3) - 1 + g.below(2) * (1 << 20);
            let pad = size.saturating_sub(bytes.len() + 2);
            let comment = if xml { "<!--" } else { "#" };
            bytes.extend_from_slice(b"\n");
            bytes.extend_from_slice(comment.as_bytes());
            bytes.extend(std::iter::repeat_n(b'x', pad.saturating_sub(8)));
            if xml {
                bytes.extend_from_slice(b"-->");
            }
            bytes.push(b'\n');
        }
        _ => {}
    }
    // the file's name decides XML or YAML: usually its own format's
    let file = match g.below(12) {
        0 => {
            if xml {
                "input.yaml"
            } else {
                "input.xml"
            }
        }
        1 => g.pick(&[
            "input.yml",
            "input",
            "input.XML",
            "input.json",
            "input.yaml.xml",
        ]),
        _ if xml => "input.xml",
        _ => "input.yaml",
    }
    .to_owned();
    let mut files = vec![(file.clone(), bytes)];
    let path = if g.chance(0.03) {
        // no file, a folder, a device
        g.pick(&["", ".", "/", "missing.yaml", "/dev/null", "/dev/zero"])
            .to_string()
    } else {
        file
    };
    let (args, out) = calibration_args(g, &path, &mut files, seeds);
    Case {
        target: Target::Calibration,
        files,
        args,
        out_dir: Some(out),
        staged: Vec::new(),
    }
}

/// The command: which camera, TRUE or BELIEVED, the file alone or with
/// keys beside it, through `--set` or a scenario file, `render` or `run`.
fn calibration_args(
    g: &mut Gen,
    path: &str,
    files: &mut Vec<(String, Vec<u8>)>,
    seeds: &Seeds,
) -> (Vec<String>, String) {
    let quoted = format!("\"{}\"", path.replace('\\', "\\\\").replace('"', "\\\""));
    let beside = match g.below(8) {
        0 => ", fx = 500.0",
        1 => ", width = 640, height = 480",
        2 => ", distortion = { model = \"fisheye\" }",
        3 => ", cx = 0.0, cy = 0.0",
        _ => "",
    };
    let camera = *g.skewed(&[0usize, 1, 2]);
    let believed = if g.chance(0.25) { "believed." } else { "" };
    let assignment = if g.chance(0.15) {
        // beside the scenario's own keys, which replace the file's values
        format!("cameras.{camera}.{believed}intrinsics.calibration={quoted}")
    } else {
        format!("cameras.{camera}.{believed}intrinsics={{ calibration = {quoted}{beside} }}")
    };
    let mut args: Vec<String> = Vec::new();
    let run = g.chance(0.3);
    args.push(if run { "run" } else { "render" }.into());
    if g.chance(0.15) {
        // the path relative to a scenario file (here the same folder)
        let (_, default) = &seeds.scenarios[0];
        let scenario = default.replacen(
            "intrinsics = { width = 640, height = 480, fx = 420.0, fy = 420.0 }",
            &format!("intrinsics = {{ calibration = {quoted}{beside} }}"),
            1,
        );
        files.push(("scenario.toml".into(), scenario.into_bytes()));
        args.push("scenario.toml".into());
    } else {
        if g.chance(0.2) {
            // the eye-in-hand task's camera (cameras.2) is the one its laws use
            args.push("wrist".into());
        }
        args.extend(["--set".into(), assignment]);
    }
    if run {
        args.extend(CHEAP.iter().map(|s| s.to_string()));
    }
    args.extend(["--out".into(), "out".into()]);
    (args, "out".into())
}

/// The line indices whose text (trimmed) starts with `prefix`.
fn lines_starting(lines: &[String], prefix: &str) -> Vec<usize> {
    (0..lines.len())
        .filter(|&i| lines[i].trim_start().starts_with(prefix))
        .collect()
}

/// `n` numbers for a coefficient list: realistic ones, zeros or edges.
fn coefficients(g: &mut Gen, n: usize, separator: &str) -> String {
    (0..n)
        .map(|_| match g.below(4) {
            0 => "0.".to_owned(),
            1 => g.pick(EDGE_NUMBERS).to_string(),
            _ => format!("{:.4}", g.f64_in(-0.3, 0.3)),
        })
        .collect::<Vec<_>>()
        .join(separator)
}

/// Lengths of a coefficient list: the 4 and 5 read, and every other.
const LENGTHS: &[usize] = &[0, 1, 2, 3, 4, 5, 6, 8, 12, 14, 16, 17, 100];

fn mutate_yaml(g: &mut Gen, text: &mut String) {
    let mut lines = mutate::lines(text);
    let keyed: Vec<usize> = (0..lines.len())
        .filter(|&i| {
            let l = lines[i].trim_start();
            !l.starts_with('#') && !l.starts_with('%') && l.contains(": ")
        })
        .collect();
    match g.below(18) {
        // a number replaced or scaled
        0..=3 => {
            if !replace_calibration_number(g, text) {
                mutate::replace_number(g, text);
            }
            return;
        }
        // a value replaced by one of the wrong type
        4 if !keyed.is_empty() => {
            let i = *g.pick(&keyed);
            let (key, _) = lines[i].split_once(": ").expect("a keyed line");
            lines[i] = format!("{key}: {}\n", g.pick(ODD_YAML));
        }
        // a line deleted (a key dropped) or duplicated (a key given twice)
        5 if !lines.is_empty() => {
            let i = g.below(lines.len());
            lines.remove(i);
        }
        6 if !lines.is_empty() => {
            let i = g.below(lines.len());
            let line = lines[i].clone();
            lines.insert(i, line);
        }
        // a top-level key and its block dropped
        7 => {
            let tops: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].contains(':') && !lines[i].starts_with([' ', '#', '%']))
                .collect();
            if !tops.is_empty() {
                let i = *g.pick(&tops);
                let mut end = i + 1;
                while end < lines.len() && lines[end].starts_with(' ') {
                    end += 1;
                }
                lines.drain(i..end);
            }
        }
        // the distortion coefficients of another length, cols following or not
        8 | 9 => {
            let n = *g.pick(LENGTHS);
            let data = format!("[ {} ]", coefficients(g, n, ", "));
            replace_block_value(&mut lines, "distortion_coefficients", "data", &data);
            if g.chance(0.7) {
                let cols = if g.chance(0.8) {
                    n.to_string()
                } else {
                    "1".into()
                };
                replace_block_value(&mut lines, "distortion_coefficients", "cols", &cols);
            }
        }
        // the distortion model set, changed or added
        10 => {
            let model = g.pick(MODELS);
            let at = lines_starting(&lines, "distortion_model:");
            match at.first() {
                Some(&i) => lines[i] = format!("distortion_model: {model}\n"),
                None => lines.push(format!("distortion_model: {model}\n")),
            }
        }
        // the camera matrix of another shape, or its last row changed
        11 => {
            let key = if g.chance(0.5) { "rows" } else { "cols" };
            let value = g.pick(&["1", "9", "0", "-3", "17", "3.0", "4", "2"]);
            replace_block_value(&mut lines, "camera_matrix", key, value);
            if g.chance(0.5) {
                let n = *g.pick(&[0usize, 8, 9, 10, 12]);
                let data = format!("[ {} ]", coefficients(g, n, ", "));
                replace_block_value(&mut lines, "camera_matrix", "data", &data);
            }
        }
        // anchors and aliases: one reused, or a "billion laughs"
        12 => {
            if g.chance(0.5) {
                let at = lines_starting(&lines, "camera_matrix:");
                if let Some(&i) = at.first() {
                    lines[i] = lines[i].replacen("camera_matrix:", "camera_matrix: &k", 1);
                    lines.push("distortion_coefficients: *k\n".into());
                }
            } else {
                let levels = *g.skewed(&[3usize, 5, 9, 12]);
                let mut laughs = String::from(
                    "a0: &a0 [\"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\", \"lol\"]\n",
                );
                for level in 1..=levels {
                    let refs = vec![format!("*a{}", level - 1); 9].join(", ");
                    laughs.push_str(&format!("a{level}: &a{level} [{refs}]\n"));
                }
                let at = if g.chance(0.5) { lines.len() } else { 0 };
                let at = if lines.first().is_some_and(|l| l.starts_with('%')) {
                    at.max(2).min(lines.len())
                } else {
                    at
                };
                lines.insert(at, laughs);
            }
        }
        // deep nesting: flow lists and mappings, or block mappings
        13 => {
            let depth = *g.skewed(DEPTHS);
            let line = match g.below(3) {
                0 => format!("deep: {}1{}\n", "[".repeat(depth), "]".repeat(depth)),
                1 => format!("deep: {}1{}\n", "{a: ".repeat(depth), "}".repeat(depth)),
                _ => {
                    let depth = depth.min(2000);
                    (0..depth)
                        .map(|d| format!("{}a:\n", "  ".repeat(d)))
                        .collect::<String>()
                        + &format!("{}1\n", "  ".repeat(depth))
                }
            };
            let at = g.below(lines.len() + 1);
            let at = if lines.first().is_some_and(|l| l.starts_with('%')) {
                at.max(2).min(lines.len())
            } else {
                at
            };
            lines.insert(at, line);
        }
        // the header and tags: OpenCV's directive, YAML's, documents, tags
        14 => match g.below(6) {
            0 => lines.insert(
                0,
                g.pick(&[
                    "%YAML:1.0\n",
                    "%YAML:2.0\n",
                    "%YAML 1.1\n",
                    "%YAML:\n",
                    "%TAG ! tag:x,2000:\n",
                    "%YAML:1.0",
                ])
                .to_string(),
            ),
            1 => {
                let at = lines_starting(&lines, "---");
                if let Some(&i) = at.first() {
                    lines.remove(i);
                }
            }
            2 => lines.push(
                g.pick(&["...\n", "---\nimage_width: 1\n", "--- !!str\n"])
                    .to_string(),
            ),
            3 => {
                *text = lines.concat().replace(
                    "!!opencv-matrix",
                    g.pick::<&str>(&[
                        "",
                        "!!binary",
                        "!!seq",
                        "!<tag:yaml.org,2002:str>",
                        "!!opencv-matrix !!map",
                        "!",
                    ]),
                );
                return;
            }
            4 => lines.insert(0, "---\nother: document\n".into()),
            _ => {
                *text = lines.concat().replacen("\n", "\n\t", 2);
                return;
            }
        },
        // the whole file in flow style, or a list instead of a mapping
        15 => {
            *text = match g.below(3) {
                0 => "{image_width: 640, image_height: 480, camera_matrix: {rows: 3, cols: 3, data: [612.5, 0, 318.25, 0, 610.75, 241.5, 0, 0, 1]}}\n".to_owned(),
                1 => "- image_width: 640\n- image_height: 480\n".to_owned(),
                _ => g.pick(&["", "\n", "640\n", "~\n", "[]\n", "\"text\"\n", "---\n", "%YAML:1.0\n"]).to_string(),
            };
            return;
        }
        // a truncated file
        16 => {
            let n = mutate::floor_boundary(text, g.below(text.len() + 1));
            text.truncate(n);
            return;
        }
        // garbage text on a line of its own
        _ => {
            let at = g.below(lines.len() + 1);
            lines.insert(at, format!("{}\n", mutate::garbage_text(g, 30)));
        }
    }
    *text = lines.concat();
}

/// Replaces the value of `key:` inside the block of the top-level `block:`
/// (its following indented lines), values spread over continuation lines
/// included; false when there is none.
fn replace_block_value(lines: &mut Vec<String>, block: &str, key: &str, value: &str) -> bool {
    let Some(start) = lines
        .iter()
        .position(|l| l.starts_with(&format!("{block}:")))
    else {
        return false;
    };
    let mut i = start + 1;
    while i < lines.len() && lines[i].starts_with(' ') {
        let trimmed = lines[i].trim_start();
        if let Some(rest) = trimmed.strip_prefix(&format!("{key}:")) {
            let indent = &lines[i][..lines[i].len() - trimmed.len()];
            // a flow list spread over lines: up to its closing bracket
            let mut end = i + 1;
            if rest.contains('[') && !rest.contains(']') {
                while end < lines.len() && !lines[end - 1].contains(']') {
                    end += 1;
                }
            }
            let line = format!("{indent}{key}: {value}\n");
            lines.splice(i..end, [line]);
            return true;
        }
        i += 1;
    }
    false
}

/// Replaces one number of `text` with an edge value in a calibration
/// file's spelling.
fn replace_calibration_number(g: &mut Gen, text: &mut String) -> bool {
    let spans = mutate::number_spans(text);
    if spans.is_empty() {
        return false;
    }
    let (a, b) = *g.pick(&spans);
    text.replace_range(a..b, g.pick::<&str>(EDGE_NUMBERS));
    true
}

/// The tags of OpenCV's XML, and others a file might have.
const XML_TAGS: &[&str] = &[
    "image_width",
    "image_height",
    "camera_matrix",
    "distortion_coefficients",
    "distortion_model",
    "rows",
    "cols",
    "dt",
    "data",
];

fn mutate_xml(g: &mut Gen, text: &mut String) {
    match g.below(16) {
        0..=3 => {
            if !replace_calibration_number(g, text) {
                mutate::replace_number(g, text);
            }
        }
        // an element's text replaced
        4 | 5 => {
            let tag = g.pick(XML_TAGS);
            let odd = g.pick(ODD_XML);
            let value = if g.chance(0.3) {
                g.pick(EDGE_NUMBERS)
            } else {
                odd
            };
            set_element_text(text, tag, value);
        }
        // an element dropped or given twice
        6 => {
            let tag = g.pick(XML_TAGS);
            if let Some((a, b)) = element_span(text, tag) {
                if g.chance(0.5) {
                    text.replace_range(a..b, "");
                } else {
                    let copy = text[a..b].to_owned();
                    text.insert_str(b, &copy);
                }
            }
        }
        // the coefficients of another length, cols following or not
        7 | 8 => {
            let n = *g.pick(LENGTHS);
            let data = coefficients(g, n, " ");
            if let Some((a, b)) = element_span(text, "distortion_coefficients") {
                let mut block = text[a..b].to_owned();
                set_element_text(&mut block, "data", &data);
                if g.chance(0.7) {
                    set_element_text(&mut block, "cols", &n.to_string());
                }
                text.replace_range(a..b, &block);
            }
        }
        // the distortion model
        9 => {
            let model = g.pick(MODELS).trim_matches('"');
            let element = format!("<distortion_model>{model}</distortion_model>\n");
            match text.find("</opencv_storage>") {
                Some(at) => text.insert_str(at, &element),
                None => text.push_str(&element),
            }
        }
        // entities: one used for a size, a "billion laughs", an external one
        10 => {
            let dtd = match g.below(3) {
                0 => "<!DOCTYPE opencv_storage [<!ENTITY w \"640\">]>\n".to_owned(),
                1 => {
                    let levels = *g.skewed(&[3usize, 5, 9, 12]);
                    let mut d = String::from("<!DOCTYPE opencv_storage [\n<!ENTITY w0 \"lol\">\n");
                    for level in 1..=levels {
                        let refs = format!("&w{};", level - 1).repeat(10);
                        d.push_str(&format!("<!ENTITY w{level} \"{refs}\">\n"));
                    }
                    d.push_str(&format!("<!ENTITY w \"&w{levels};\">\n]>\n"));
                    d
                }
                _ => {
                    "<!DOCTYPE opencv_storage [<!ENTITY w SYSTEM \"/etc/hostname\">]>\n".to_owned()
                }
            };
            let at = text.find("<opencv_storage").unwrap_or(0);
            text.insert_str(at, &dtd);
            set_element_text(text, "image_width", "&w;");
        }
        // deep nesting of elements
        11 => {
            let depth = *g.skewed(DEPTHS);
            let deep = format!("{}1{}", "<a>".repeat(depth), "</a>".repeat(depth));
            match text.find("</opencv_storage>") {
                Some(at) => text.insert_str(at, &deep),
                None => text.push_str(&deep),
            }
        }
        // the root renamed or namespaced, the declaration changed
        12 => {
            let new = g.pick(&[
                "opencv_storag",
                "cv:opencv_storage xmlns:cv=\"urn:x\"",
                "OPENCV_STORAGE",
                "opencv_storage type_id=\"opencv-matrix\"",
            ]);
            *text = text.replacen("<opencv_storage>", &format!("<{new}>"), 1);
            if g.chance(0.5) {
                *text = text.replacen(
                    "<?xml version=\"1.0\"?>",
                    g.pick::<&str>(&[
                        "<?xml version=\"1.1\"?>",
                        "<?xml version=\"1.0\" encoding=\"UTF-16\"?>",
                        "<?xml version=\"1.0\" encoding=\"latin1\"?>\u{e9}",
                        "",
                        "<?xml?>",
                    ]),
                    1,
                );
            }
        }
        // the matrix's type or element type
        13 => {
            *text = text.replacen(
                g.pick(&["type_id=\"opencv-matrix\"", "<dt>d</dt>"]),
                g.pick::<&str>(&[
                    "type_id=\"opencv-nd-matrix\"",
                    "",
                    "<dt>f</dt>",
                    "<dt>3d</dt>",
                    "<dt></dt>",
                    "type_id=\"\"",
                ]),
                1,
            );
        }
        14 => {
            let n = mutate::floor_boundary(text, g.below(text.len() + 1));
            text.truncate(n);
        }
        _ => {
            let at = mutate::floor_boundary(text, g.below(text.len() + 1));
            let garbage = if g.chance(0.5) {
                mutate::garbage_text(g, 30)
            } else {
                g.pick(&[
                    "<", "</data>", "<data>", "&", "&bogus;", "]]>", "<!--", "<?pi?>", "\u{0}",
                ])
                .to_string()
            };
            text.insert_str(at, &garbage);
        }
    }
}

/// The span of the first `<tag ...>...</tag>` element of `text`.
fn element_span(text: &str, tag: &str) -> Option<(usize, usize)> {
    let open = format!("<{tag}");
    let close = format!("</{tag}>");
    let mut from = 0;
    while let Some(at) = text[from..].find(&open) {
        let start = from + at;
        let after = start + open.len();
        if matches!(text[after..].chars().next(), Some('>' | ' ')) {
            let end = text[start..].find(&close)? + start + close.len();
            return Some((start, end));
        }
        from = after;
    }
    None
}

/// Replaces the text of the first `<tag>` element (one without child
/// elements: `rows`, `data`, ...) with `value`.
fn set_element_text(text: &mut String, tag: &str, value: &str) {
    if let Some((start, end)) = element_span(text, tag)
        && let Some(gt) = text[start..end].find('>')
    {
        let inner_start = start + gt + 1;
        let inner_end = end - format!("</{tag}>").len();
        if inner_start <= inner_end && !text[inner_start..inner_end].contains('<') {
            text.replace_range(inner_start..inner_end, value);
        }
    }
}

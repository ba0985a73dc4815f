//! Target 3: the URDF loader, through `servocell inspect FILE` and now and
//! then `servocell run --set arm.urdf=FILE`.

use crate::mutate::{self, Gen};
use crate::{Case, Seeds, Target};

pub fn urdf_case(g: &mut Gen, seeds: &Seeds) -> Case {
    let mut text = seeds.urdf.clone();
    let mut extra: Vec<(String, Vec<u8>)> = Vec::new();
    let rounds = *g.skewed(&[1usize, 1, 2, 3, 5, 8]);
    for _ in 0..rounds {
        mutate_urdf(g, &mut text, &mut extra);
    }
    let mut bytes = text.into_bytes();
    if g.chance(0.08) {
        for _ in 0..g.below(4) + 1 {
            mutate::mutate_bytes(g, &mut bytes);
        }
    }
    let mut files = vec![("input.urdf".to_owned(), bytes)];
    files.extend(extra);
    let (args, out_dir) = if g.chance(0.2) {
        let mut args: Vec<String> = vec!["run".into()];
        if g.chance(0.3) {
            // the eye-in-hand task loads the camera link and more of the chain
            let (_, wrist) = seeds
                .scenarios
                .iter()
                .find(|(n, _)| n == "wrist.toml")
                .unwrap_or(&seeds.scenarios[0]);
            files.push(("scenario.toml".into(), wrist.clone().into_bytes()));
            args.push("scenario.toml".into());
        }
        // both the scenario's folder and the cwd are the case folder
        args.extend(["--set".into(), "arm.urdf=input.urdf".into()]);
        args.extend(crate::scenario::CHEAP.iter().map(|s| s.to_string()));
        args.extend(["--out".into(), "out".into()]);
        (args, Some("out".to_owned()))
    } else {
        let mut args: Vec<String> = vec!["inspect".into(), "input.urdf".into()];
        if g.chance(0.3) {
            let n = *g.skewed(&[6usize, 0, 1, 5, 7, 12, 100]);
            // most lists are all numbers; some have one odd value
            let odd = if g.chance(0.7) { 0.0 } else { 0.3 };
            let values: Vec<String> = (0..n)
                .map(|_| {
                    if !g.chance(odd) {
                        format!("{:.3}", g.f64_in(-4.0, 4.0))
                    } else {
                        g.pick(&[
                            "nan", "inf", "-inf", "1e300", "", "a", "0x1", "1e-320", "--",
                        ])
                        .to_string()
                    }
                })
                .collect();
            args.push(format!("--joints={}", values.join(",")));
        }
        if g.chance(0.2) {
            args.push("--tip".into());
            args.push(
                g.pick(&[
                    "gripper_marker",
                    "base_link",
                    "camera_mount",
                    "tool_flange",
                    "nope",
                    "",
                    "☃",
                    "wrist_2_link",
                ])
                .to_string(),
            );
        }
        (args, None)
    };
    Case {
        target: Target::Urdf,
        files,
        args,
        out_dir,
        staged: Vec::new(),
    }
}

/// The spans of elements named `tag` (`<tag .../>` or `<tag ...>...</tag>`,
/// the first closing tag: the shipped arm does not nest an element in one
/// of its own name).
fn elements(text: &str, tag: &str) -> Vec<(usize, usize)> {
    let open = format!("<{tag}");
    let close = format!("</{tag}>");
    let mut spans = Vec::new();
    let mut from = 0;
    while let Some(at) = text[from..].find(&open) {
        let start = from + at;
        let after = start + open.len();
        let next = text[after..].chars().next();
        if !matches!(next, Some(' ' | '>' | '/' | '\n')) {
            from = after;
            continue;
        }
        let Some(gt) = text[start..].find('>') else {
            break;
        };
        let end = if text[start..start + gt].ends_with('/') {
            start + gt + 1
        } else if let Some(c) = text[start..].find(&close) {
            start + c + close.len()
        } else {
            break;
        };
        spans.push((start, end));
        from = end;
    }
    spans
}

const TAGS: &[&str] = &[
    "link",
    "joint",
    "inertial",
    "visual",
    "collision",
    "origin",
    "mass",
    "inertia",
    "geometry",
    "cylinder",
    "box",
    "sphere",
    "parent",
    "child",
    "axis",
    "limit",
    "material",
    "color",
];

/// Attributes whose values are names or words rather than numbers.
fn set_attribute(g: &mut Gen, text: &mut String, attr: &str, values: &[&str]) -> bool {
    let needle = format!("{attr}=\"");
    let hits: Vec<usize> = text
        .match_indices(&needle)
        .map(|(i, _)| i + needle.len())
        .collect();
    if hits.is_empty() {
        return false;
    }
    let start = *g.pick(&hits);
    let Some(len) = text[start..].find('"') else {
        return false;
    };
    let value = g.pick(values).to_string();
    text.replace_range(start..start + len, &value);
    true
}

fn mutate_urdf(g: &mut Gen, text: &mut String, extra: &mut Vec<(String, Vec<u8>)>) {
    match g.below(18) {
        0..=3 => {
            mutate::replace_number(g, text);
        }
        // every number of one attribute at once (e.g. an axis of zeros)
        4 => {
            let attr = *g.pick(&[
                "xyz", "rpy", "size", "rgba", "value", "radius", "length", "lower", "upper",
                "effort", "velocity", "ixx", "iyy", "izz", "ixy",
            ]);
            let v = g.pick(&[
                "0 0 0",
                "nan nan nan",
                "inf 0 0",
                "1 2",
                "1 2 3 4",
                "",
                "1e300 1e300 1e300",
                "-1",
                "0",
                "nan",
                "1e-300",
                "a b c",
                "1,2,3",
            ]);
            set_attribute(g, text, attr, &[v]);
        }
        // an element deleted
        5 | 6 => {
            let tag = *g.pick(TAGS);
            let spans = elements(text, tag);
            if !spans.is_empty() {
                let (a, b) = *g.pick(&spans);
                text.replace_range(a..b, "");
            }
        }
        // an element duplicated (duplicate names, two parents, two masses)
        7 => {
            let tag = *g.pick(TAGS);
            let spans = elements(text, tag);
            if !spans.is_empty() {
                let (a, b) = *g.pick(&spans);
                let copy = text[a..b].to_owned();
                text.insert_str(b, &copy);
            }
        }
        // names: cycles, self-parents, missing links, empty and unicode names
        8 => {
            let names = [
                "base_link",
                "gripper_marker",
                "camera_mount",
                "tool_flange",
                "wrist_3_link",
                "nope",
                "",
                "☃",
                "base_link ",
                "shoulder_link",
            ];
            let attr = *g.pick(&["link", "name"]);
            set_attribute(g, text, attr, &names);
        }
        // joint types
        9 => {
            set_attribute(
                g,
                text,
                "type",
                &[
                    "revolute",
                    "continuous",
                    "prismatic",
                    "fixed",
                    "floating",
                    "planar",
                    "",
                    "bogus",
                    "REVOLUTE",
                ],
            );
        }
        // deep nesting
        10 => {
            let depth = *g.skewed(mutate::DEPTHS);
            let tag = *g.pick(&["link", "visual", "robot", "x", "geometry"]);
            let nest = format!(
                "{}{}",
                format!("<{tag}>").repeat(depth),
                format!("</{tag}>").repeat(depth)
            );
            let spans = elements(text, "link");
            let at = if spans.is_empty() {
                text.len()
            } else {
                g.pick(&spans).1
            };
            text.insert_str(at, &nest);
        }
        // huge counts: a long chain of links, or many copies of one element
        11 => {
            let n = *g.skewed(&[50usize, 500, 2000, 10_001, 30_000, 70_000]);
            let mut chain = String::with_capacity(n * 200);
            let mut parent = "gripper_marker".to_owned();
            let wide = g.chance(0.3);
            for i in 0..n {
                let name = format!("fz_{i}");
                chain.push_str(&format!(
                    "<link name=\"{name}\"><inertial><mass value=\"0.01\"/><inertia ixx=\"1e-6\" ixy=\"0\" ixz=\"0\" iyy=\"1e-6\" iyz=\"0\" izz=\"1e-6\"/></inertial></link>\
                     <joint name=\"fzj_{i}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{name}\"/><origin xyz=\"0 0 0.001\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n"
                ));
                if !wide {
                    parent = name;
                }
            }
            if let Some(at) = text.rfind("</robot>") {
                text.insert_str(at, &chain);
            }
        }
        12 => {
            let tag = *g.pick(TAGS);
            let spans = elements(text, tag);
            if !spans.is_empty() {
                let (a, b) = *g.pick(&spans);
                let copy = text[a..b].repeat(*g.skewed(&[10usize, 1000, 50_000, 250_000]));
                text.insert_str(b, &copy);
            }
        }
        // broken XML
        13 => {
            let broken = *g.pick(&[
                "<", ">", "&bogus;", "&#0;", "&#xFFFFFFFF;", "<!-- unclosed", "<![CDATA[x]]>",
                "</robot>", "<robot>", "\u{feff}", "\u{0}", "<?xml version=\"9\"?>", "\"", "<link name=\"a\" name=\"b\"/>",
                "<!DOCTYPE r [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;\"><!ENTITY c \"&b;&b;&b;&b;&b;&b;&b;&b;&b;&b;\"><!ENTITY d \"&c;&c;&c;&c;&c;&c;&c;&c;&c;&c;\">]>",
            ]);
            let at = mutate::floor_boundary(text, g.below(text.len() + 1));
            text.insert_str(at, broken);
        }
        14 => {
            let n = mutate::floor_boundary(text, g.below(text.len() + 1));
            text.truncate(n);
        }
        // a primitive replaced by a mesh: missing, odd paths, garbage files
        15 | 16 => {
            let shapes: Vec<(usize, usize)> = ["cylinder", "box", "sphere"]
                .iter()
                .flat_map(|t| elements(text, t))
                .collect();
            if shapes.is_empty() {
                return;
            }
            let (a, b) = *g.pick(&shapes);
            let ext = *g.pick(&["stl", "STL", "obj", "dae", "glb", "ply", ""]);
            let file = format!("mesh{}.{ext}", extra.len());
            let filename = match g.below(8) {
                0 => "missing.stl".to_owned(),
                1 => "package://nope/meshes/x.stl".to_owned(),
                2 => ".".to_owned(),
                3 => "input.urdf".to_owned(),
                4 => "".to_owned(),
                5 => "file:///dev/null".to_owned(),
                _ => {
                    extra.push((file.clone(), mesh_bytes(g, ext)));
                    file
                }
            };
            let scale = if g.chance(0.3) {
                format!(
                    " scale=\"{}\"",
                    g.pick(&[
                        "0 0 0",
                        "1 1",
                        "nan 1 1",
                        "1e300 1e300 1e300",
                        "-1 1 1",
                        "1"
                    ])
                )
            } else {
                String::new()
            };
            text.replace_range(a..b, &format!("<mesh filename=\"{filename}\"{scale}/>"));
        }
        _ => {
            let mut bytes = std::mem::take(text).into_bytes();
            mutate::mutate_bytes(g, &mut bytes);
            *text = String::from_utf8_lossy(&bytes).into_owned();
        }
    }
}

/// A mesh file: a small valid-looking one with edge numbers, a truncated
/// binary STL with a huge triangle count, or random bytes.
fn mesh_bytes(g: &mut Gen, ext: &str) -> Vec<u8> {
    let num = |g: &mut Gen| {
        if g.chance(0.3) {
            g.pick(mutate::EDGE_NUMBERS).to_string()
        } else {
            format!("{:.3}", g.f64_in(-0.1, 0.1))
        }
    };
    match g.below(4) {
        0 => {
            let mut s = String::from("solid fz\n");
            for _ in 0..g.below(5) {
                s.push_str("facet normal 0 0 1\nouter loop\n");
                for _ in 0..3 {
                    s.push_str(&format!("vertex {} {} {}\n", num(g), num(g), num(g)));
                }
                s.push_str("endloop\nendfacet\n");
            }
            if g.chance(0.7) {
                s.push_str("endsolid fz\n");
            }
            s.into_bytes()
        }
        1 => {
            let mut s = String::new();
            for _ in 0..g.below(6) {
                s.push_str(&format!("v {} {} {}\n", num(g), num(g), num(g)));
            }
            for _ in 0..g.below(4) {
                let idx = |g: &mut Gen| {
                    g.pick(&["1", "2", "3", "0", "-1", "99", "4294967296", "-9999999"])
                        .to_string()
                };
                s.push_str(&format!("f {} {} {}\n", idx(g), idx(g), idx(g)));
            }
            let _ = ext;
            s.into_bytes()
        }
        2 => {
            // binary STL: 80-byte header, a triangle count, fewer triangles
            let mut b = vec![0u8; 80];
            let count = *g.pick(&[0u32, 1, 2, 0xFFFF_FFFF, 0x0FFF_FFFF, 1000]);
            b.extend_from_slice(&count.to_le_bytes());
            for _ in 0..g.below(3) {
                for _ in 0..12 {
                    b.extend_from_slice(&(g.f64_in(-1.0, 1.0) as f32).to_le_bytes());
                }
                b.extend_from_slice(&[0, 0]);
            }
            if g.chance(0.3) {
                b.truncate(g.below(b.len() + 1));
            }
            b
        }
        _ => (0..g.below(300)).map(|_| g.byte()).collect(),
    }
}

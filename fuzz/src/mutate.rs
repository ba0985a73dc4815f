//! Shared pieces of the generators: the random source, edge values in TOML
//! spelling, and byte- and text-level mutations.

use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// The generator of one case: seeded from the run's seed and the case
/// index only, so case `i` of seed `s` is the same input on every machine
/// and however long the run is.
pub struct Gen {
    rng: Pcg64Mcg,
}

impl Gen {
    pub fn for_case(seed: u64, case: u64) -> Gen {
        // splitmix64 of both, so neighbouring seeds and cases are unrelated
        let mix = |mut z: u64| {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        Gen {
            rng: Pcg64Mcg::seed_from_u64(mix(seed) ^ mix(case.wrapping_add(0x5EED))),
        }
    }

    /// A uniform integer in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        self.rng.random_range(0..n)
    }

    /// A uniform integer in `lo..=hi`.
    pub fn range(&mut self, lo: u64, hi: u64) -> u64 {
        self.rng.random_range(lo..=hi)
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.rng.random_bool(p)
    }

    pub fn byte(&mut self) -> u8 {
        self.rng.random::<u8>()
    }

    pub fn f64_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.rng.random::<f64>()
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// A size that is usually small and sometimes large: one of the given
    /// choices, most weight on the first ones.
    pub fn skewed<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        let a = self.below(items.len());
        let b = self.below(items.len());
        &items[a.min(b)]
    }
}

/// Numbers at the edges, as TOML (and command-line) text: zeros, signs,
/// subnormals, overflow, non-finite, integer limits, off-by-one around the
/// documented bounds.
pub const EDGE_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "0.0",
    "-0.0",
    "-1",
    "1",
    "-1.0",
    "2",
    "1e-300",
    "-1e-300",
    "5e-324",
    "1e300",
    "-1e300",
    "1.7976931348623157e308",
    "nan",
    "-nan",
    "+nan",
    "inf",
    "-inf",
    "+inf",
    "9223372036854775807",
    "-9223372036854775808",
    "9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "4294967295",
    "4294967296",
    "2147483647",
    "-2147483648",
    "65535",
    "65536",
    "1000000000",
    "1e9",
    "1e18",
    "0.5",
    "1e-9",
    "3600.0001",
    "100000",
    "100001",
    "1000.0001",
    "-1000.0001",
    "360",
    "720",
    "-360",
    "3.14159",
    "0x7FFFFFFF",
    "0o777",
    "0b1",
    "1_000",
    "1e400",
    "7",
    "8",
    "9",
    "1001",
    "101",
    "0.1",
    "0.09999",
];

/// Values of the wrong type or shape, as TOML text.
pub const ODD_VALUES: &[&str] = &[
    "true",
    "false",
    "\"\"",
    "\"nan\"",
    "\"1.0\"",
    "'x'",
    "[]",
    "[1]",
    "[1.0, 2.0]",
    "[1.0, 2.0, 3.0]",
    "[1.0, 2.0, 3.0, 4.0]",
    "[nan, nan, nan]",
    "[inf, 0.0, 0.0]",
    "[1e300, -1e300, 0.0]",
    "[0.0, 0.0, 0.0]",
    "[\"a\", 1]",
    "[[1.0]]",
    "{}",
    "{ x = 1 }",
    "1979-05-27T07:32:00Z",
    "07:32:00",
    "1979-05-27",
    "\"\\u0000\"",
    "\"☃💥\"",
    "\"../../../../../etc/passwd\"",
    "\"/dev/null\"",
    "\".\"",
    "\"/\"",
    "\"\"\"multi\nline\"\"\"",
];

/// Strings the schema does accept somewhere: enum values, colours, link
/// names. Put in the wrong place they reach deeper than a type error.
pub const DICTIONARY: &[&str] = &[
    "stereo",
    "wrist",
    "lockstep",
    "realtime",
    "global-newton",
    "global-gradient",
    "local-newton",
    "local-gradient",
    "malis-transpose",
    "malis-decoupled",
    "malis-transpose-planned",
    "ibvs",
    "pbvs",
    "resection",
    "resection-depths",
    "two-view",
    "plumb_bob",
    "fisheye",
    "stereo_left",
    "package://pybullet_data/kuka_iiwa/model.urdf",
    "current",
    "desired",
    "mean",
    "red",
    "green",
    "blue",
    "orange",
    "yellow",
    "cyan",
    "purple",
    "magenta",
    "stereo_left",
    "stereo_right",
    "-y/+y",
    "+x/-y",
    "-z/+z",
    "+z/+z",
    "+w/-y",
    "gripper_marker",
    "tool_flange",
    "camera_mount",
    "base_link",
    "wrist_3_link",
    "servocell_arm.urdf",
    "cm",
    "1 cm",
    "10cm",
];

/// A TOML value: an edge number, an odd value, a quoted dictionary word or a
/// small random number (integer or float: the wrong numeric type is a case).
pub fn toml_value(g: &mut Gen) -> String {
    match g.below(10) {
        0..=3 => g.pick(EDGE_NUMBERS).to_string(),
        4..=5 => g.pick(ODD_VALUES).to_string(),
        6..=7 => format!("\"{}\"", g.pick(DICTIONARY)),
        8 => format!("{}", g.range(0, 40) as i64 - 10),
        _ => {
            let n = g.below(4) + 1;
            let items: Vec<String> = (0..n)
                .map(|_| {
                    if g.chance(0.5) {
                        g.pick(EDGE_NUMBERS).to_string()
                    } else {
                        format!("{:.3}", g.f64_in(-2.0, 2.0))
                    }
                })
                .collect();
            format!("[{}]", items.join(", "))
        }
    }
}

/// Nesting of `depth` levels: arrays, inline tables or both.
pub fn deep_toml_value(g: &mut Gen, depth: usize) -> String {
    match g.below(3) {
        0 => format!("{}1{}", "[".repeat(depth), "]".repeat(depth)),
        1 => format!("{}1{}", "{a=".repeat(depth), "}".repeat(depth)),
        _ => {
            let mut s = String::new();
            for _ in 0..depth {
                s.push_str("[{a=");
            }
            s.push('1');
            for _ in 0..depth {
                s.push_str("}]");
            }
            s
        }
    }
}

/// Depths for nesting: around the usual recursion limits and far beyond.
pub const DEPTHS: &[usize] = &[16, 64, 99, 100, 101, 128, 256, 1000, 5000, 20000, 50000];

/// Random unicode-ish text of up to `max` characters.
pub fn garbage_text(g: &mut Gen, max: usize) -> String {
    const PIECES: &[&str] = &[
        "a", "Z", "_", ".", "=", " ", "\t", "\"", "'", "[", "]", "{", "}", "#", "\\", ",", "-",
        "+", "0", "9", "é", "☃", "💥", "\u{202e}", "\u{feff}", "\u{0}", "\n", "𝔘", "ñ",
    ];
    let n = g.below(max + 1);
    (0..n).map(|_| *g.pick(PIECES)).collect()
}

/// Byte-level mutations: flips, replacements, insertions, deletions,
/// duplicated runs and truncation.
pub fn mutate_bytes(g: &mut Gen, data: &mut Vec<u8>) {
    if data.is_empty() {
        data.push(g.byte());
        return;
    }
    match g.below(7) {
        0 => {
            let i = g.below(data.len());
            data[i] ^= 1 << g.below(8);
        }
        1 => {
            let i = g.below(data.len());
            data[i] = *g.pick(&[0u8, 0xff, 0x7f, 0x80, b'<', b'>', b'&', b'"', b'\n', b'=']);
        }
        2 => {
            let i = g.below(data.len() + 1);
            data.insert(i, g.byte());
        }
        3 => {
            let i = g.below(data.len());
            let n = (g.below(16) + 1).min(data.len() - i);
            data.drain(i..i + n);
        }
        4 => {
            let i = g.below(data.len());
            let n = (g.below(64) + 1).min(data.len() - i);
            let run: Vec<u8> = data[i..i + n].to_vec();
            let at = g.below(data.len() + 1);
            data.splice(at..at, run);
        }
        5 => {
            let n = g.below(data.len());
            data.truncate(n);
        }
        _ => {
            // invalid UTF-8
            let i = g.below(data.len() + 1);
            data.splice(i..i, [0xC3u8, 0x28, 0xF0, 0x9F]);
        }
    }
}

/// Byte offsets of every number in `text` (a run of digits with an optional
/// sign, point and exponent).
pub fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let starts = bytes[i].is_ascii_digit()
            || ((bytes[i] == b'-' || bytes[i] == b'.')
                && i + 1 < bytes.len()
                && bytes[i + 1].is_ascii_digit());
        let after_word = i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_');
        if starts && !after_word {
            let start = i;
            i += 1;
            while i < bytes.len()
                && (bytes[i].is_ascii_digit()
                    || bytes[i] == b'.'
                    || bytes[i] == b'e'
                    || bytes[i] == b'E'
                    || ((bytes[i] == b'-' || bytes[i] == b'+')
                        && (bytes[i - 1] == b'e' || bytes[i - 1] == b'E')))
            {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// Replaces one number in `text` with an edge number (or scales it).
pub fn replace_number(g: &mut Gen, text: &mut String) -> bool {
    let spans = number_spans(text);
    if spans.is_empty() {
        return false;
    }
    let (a, b) = *g.pick(&spans);
    let new = if g.chance(0.6) {
        g.pick(EDGE_NUMBERS).to_string()
    } else if g.chance(0.5) {
        // a nearby value, usually still in range: reaches the run itself
        let old: f64 = text[a..b].parse().unwrap_or(1.0);
        let value = old * g.f64_in(-3.0, 3.0) + g.f64_in(-0.1, 0.1);
        if text[a..b].contains(['.', 'e']) {
            format!("{value:?}")
        } else {
            format!("{}", value.round() as i64)
        }
    } else {
        let old: f64 = text[a..b].parse().unwrap_or(1.0);
        let factor = *g.pick(&[-1.0, 10.0, 0.1, 1e6, 1e-6, 1.0000001, 0.0]);
        format!("{}", old * factor)
    };
    text.replace_range(a..b, &new);
    true
}

/// A char boundary at or before `i`.
pub fn floor_boundary(text: &str, mut i: usize) -> usize {
    i = i.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The file's lines with their endings kept.
pub fn lines(text: &str) -> Vec<String> {
    text.split_inclusive('\n').map(str::to_owned).collect()
}

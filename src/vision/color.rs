//! Marker colour classes (HSV ranges), their CLI syntax, and the per-pixel
//! classifier used by the detector.
//!
//! HSV is used because hue and saturation are unchanged when a colour is
//! scaled (Lambert shading) and hue is unchanged when it is blended with a
//! grey background (anti-aliased edges).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::vision::VisionError;

/// Minimum saturation used by the presets and by a spec that gives no
/// explicit thresholds.
pub const DEFAULT_MIN_SATURATION: f64 = 0.35;

/// Minimum value used by the presets and by a spec that gives no explicit
/// thresholds.
pub const DEFAULT_MIN_VALUE: f64 = 0.15;

/// Preset colours: name and hue range in degrees. Neighbouring ranges share
/// their boundary; a hue on a boundary goes to the class whose centre is
/// nearer.
const PRESETS: [(&str, f64, f64); 8] = [
    ("red", 340.0, 15.0),
    ("orange", 15.0, 45.0),
    ("yellow", 45.0, 75.0),
    ("green", 75.0, 160.0),
    ("cyan", 160.0, 200.0),
    ("blue", 200.0, 255.0),
    ("purple", 255.0, 285.0),
    ("magenta", 285.0, 340.0),
];

/// A colour in HSV: hue in degrees `[0, 360)`, saturation and value in `[0, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hsv {
    /// Hue angle in degrees, `[0, 360)`; 0 for greys, where it is undefined.
    pub hue_deg: f64,
    /// Chroma divided by the largest channel, `[0, 1]`; 0 for black.
    pub saturation: f64,
    /// Largest channel divided by 255, `[0, 1]`.
    pub value: f64,
}

impl Hsv {
    /// Converts an 8-bit RGB triple.
    pub fn from_rgb([r, g, b]: [u8; 3]) -> Self {
        let max = r.max(g).max(b);
        let chroma = max - r.min(g).min(b);
        Self {
            hue_deg: hue_deg(r, g, b, max, chroma),
            saturation: if max == 0 {
                0.0
            } else {
                f64::from(chroma) / f64::from(max)
            },
            value: f64::from(max) / 255.0,
        }
    }
}

/// Hue in degrees of an RGB triple whose largest channel is `max` and whose
/// chroma (max - min) is `chroma`; 0 when `chroma` is 0.
fn hue_deg(r: u8, g: u8, b: u8, max: u8, chroma: u8) -> f64 {
    if chroma == 0 {
        return 0.0;
    }
    let (rf, gf, bf, c) = (f64::from(r), f64::from(g), f64::from(b), f64::from(chroma));
    let sextant = if max == r {
        let x = (gf - bf) / c;
        if x < 0.0 { x + 6.0 } else { x }
    } else if max == g {
        (bf - rf) / c + 2.0
    } else {
        (rf - gf) / c + 4.0
    };
    sextant * 60.0
}

/// A marker colour: a hue range (which may wrap through 0°, as red does)
/// plus minimum saturation and value for a pixel to count as a fully
/// coloured "core" pixel of the marker.
///
/// Serialisable so that scenario files can embed it, e.g.
/// `{"name":"red","hue_min_deg":340,"hue_max_deg":15,"min_saturation":0.35,"min_value":0.15}`.
/// Values deserialised this way are checked by [`ColorClass::validate`]
/// when a detector is built from them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColorClass {
    /// Label reported with every blob of this class, e.g. `"red"`. Must be
    /// non-empty and contain neither `:` nor `,` (the CLI separators).
    pub name: String,
    /// Start of the hue range in degrees, `[0, 360]`.
    pub hue_min_deg: f64,
    /// End of the hue range in degrees, `[0, 360]`. If it is smaller than
    /// `hue_min_deg` the range wraps through 0°: `340..15` is red.
    pub hue_max_deg: f64,
    /// Minimum saturation (chroma / max channel), `[0, 1]`, of a core pixel.
    pub min_saturation: f64,
    /// Minimum value (max channel / 255), `[0, 1]`, of a core pixel.
    pub min_value: f64,
}

impl ColorClass {
    /// Builds and validates a class.
    ///
    /// # Errors
    /// [`VisionError::InvalidColorClass`] if a field is out of range (see
    /// [`ColorClass::validate`]).
    pub fn new(
        name: impl Into<String>,
        hue_min_deg: f64,
        hue_max_deg: f64,
        min_saturation: f64,
        min_value: f64,
    ) -> Result<Self, VisionError> {
        let class = Self {
            name: name.into(),
            hue_min_deg,
            hue_max_deg,
            min_saturation,
            min_value,
        };
        class.validate()?;
        Ok(class)
    }

    /// The preset called `name` (case-insensitive): one of
    /// [`ColorClass::preset_names`], with [`DEFAULT_MIN_SATURATION`] and
    /// [`DEFAULT_MIN_VALUE`].
    ///
    /// # Errors
    /// [`VisionError::UnknownColor`] for any other name.
    pub fn named(name: &str) -> Result<Self, VisionError> {
        let lower = name.trim().to_ascii_lowercase();
        PRESETS
            .iter()
            .find(|(preset, _, _)| *preset == lower)
            .map(|&(preset, hue_min_deg, hue_max_deg)| Self {
                name: preset.to_string(),
                hue_min_deg,
                hue_max_deg,
                min_saturation: DEFAULT_MIN_SATURATION,
                min_value: DEFAULT_MIN_VALUE,
            })
            .ok_or_else(|| VisionError::UnknownColor {
                name: name.to_string(),
                known: Self::preset_names().collect::<Vec<_>>().join(", "),
            })
    }

    /// Names accepted by [`ColorClass::named`]: red, orange, yellow, green,
    /// cyan, blue, purple, magenta.
    pub fn preset_names() -> impl Iterator<Item = &'static str> {
        PRESETS.iter().map(|(name, _, _)| *name)
    }

    /// Parses one CLI colour spec. Three forms:
    ///
    /// * `NAME` — a preset, e.g. `red` (see [`ColorClass::named`]);
    /// * `NAME:HMIN-HMAX` — a custom hue range in degrees with the default
    ///   thresholds, e.g. `tool:200-250`, or `pink:330-10` (wraps through 0°);
    /// * `NAME:HMIN-HMAX:SMIN:VMIN` — also the minimum saturation and value
    ///   in `[0, 1]`, e.g. `tool:200-250:0.5:0.2`.
    ///
    /// Surrounding whitespace is ignored. [`ColorClass`]'s `Display` prints
    /// the full form, which parses back to the same class.
    ///
    /// # Errors
    /// [`VisionError::UnknownColor`] for an unknown bare name,
    /// [`VisionError::InvalidColorSpec`] for malformed syntax or numbers,
    /// [`VisionError::InvalidColorClass`] for out-of-range values.
    pub fn parse(spec: &str) -> Result<Self, VisionError> {
        let bad = |reason: &str| VisionError::InvalidColorSpec {
            spec: spec.to_string(),
            reason: reason.to_string(),
        };
        let fields: Vec<&str> = spec.trim().split(':').map(str::trim).collect();
        let (name, hue, thresholds) = match fields.as_slice() {
            [name] => return Self::named(name),
            [name, hue] => (*name, *hue, None),
            [name, hue, s, v] => (*name, *hue, Some((*s, *v))),
            _ => {
                return Err(bad(
                    "expected NAME, NAME:HMIN-HMAX or NAME:HMIN-HMAX:SMIN:VMIN",
                ));
            }
        };
        let number = |text: &str, what: &str| {
            text.parse::<f64>()
                .map_err(|_| bad(&format!("{what} {text:?} is not a number")))
        };
        let (hue_min, hue_max) = hue
            .split_once('-')
            .ok_or_else(|| bad(&format!("hue range {hue:?} is not of the form HMIN-HMAX")))?;
        let hue_min_deg = number(hue_min.trim(), "hue minimum")?;
        let hue_max_deg = number(hue_max.trim(), "hue maximum")?;
        let (min_saturation, min_value) = match thresholds {
            Some((s, v)) => (
                number(s, "minimum saturation")?,
                number(v, "minimum value")?,
            ),
            None => (DEFAULT_MIN_SATURATION, DEFAULT_MIN_VALUE),
        };
        Self::new(name, hue_min_deg, hue_max_deg, min_saturation, min_value)
    }

    /// Parses a comma-separated list of specs, e.g. `red,green,tool:200-250`
    /// (see [`ColorClass::parse`]).
    ///
    /// # Errors
    /// The first spec's error; [`VisionError::InvalidColorSpec`] for an empty
    /// list or an empty item.
    pub fn parse_list(specs: &str) -> Result<Vec<Self>, VisionError> {
        if specs.trim().is_empty() {
            return Err(VisionError::InvalidColorSpec {
                spec: specs.to_string(),
                reason: "the colour list is empty".to_string(),
            });
        }
        specs
            .split(',')
            .map(|spec| {
                if spec.trim().is_empty() {
                    Err(VisionError::InvalidColorSpec {
                        spec: specs.to_string(),
                        reason: "the list has an empty item".to_string(),
                    })
                } else {
                    Self::parse(spec)
                }
            })
            .collect()
    }

    /// Checks every field's range: name non-empty without `:` or `,`, hues
    /// finite in `[0, 360]`, saturation and value finite in `[0, 1]`.
    ///
    /// # Errors
    /// [`VisionError::InvalidColorClass`] naming the field and its value.
    pub fn validate(&self) -> Result<(), VisionError> {
        let bad = |reason: String| {
            Err(VisionError::InvalidColorClass {
                name: self.name.clone(),
                reason,
            })
        };
        if self.name.trim().is_empty() || self.name.contains([':', ',']) {
            return bad("the name must be non-empty and contain neither ':' nor ','".into());
        }
        for (field, value) in [
            ("hue_min_deg", self.hue_min_deg),
            ("hue_max_deg", self.hue_max_deg),
        ] {
            if !(0.0..=360.0).contains(&value) {
                return bad(format!("{field} = {value} is outside [0, 360]"));
            }
        }
        for (field, value) in [
            ("min_saturation", self.min_saturation),
            ("min_value", self.min_value),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return bad(format!("{field} = {value} is outside [0, 1]"));
            }
        }
        Ok(())
    }

    /// Angular width of the hue range in degrees, `[0, 360]`.
    pub fn hue_width_deg(&self) -> f64 {
        let width = self.hue_max_deg - self.hue_min_deg;
        if width < 0.0 { width + 360.0 } else { width }
    }

    /// Centre of the hue range in degrees, `[0, 360)`.
    pub fn hue_center_deg(&self) -> f64 {
        (self.hue_min_deg + self.hue_width_deg() / 2.0).rem_euclid(360.0)
    }

    /// Whether `hue_deg` (any angle; taken modulo 360) lies in the range.
    pub fn contains_hue(&self, hue_deg: f64) -> bool {
        let offset = (hue_deg - self.hue_min_deg).rem_euclid(360.0);
        offset <= self.hue_width_deg()
    }

    /// The full HSV test of a core pixel: hue in range, saturation and value
    /// at least the minimums.
    pub fn accepts(&self, hsv: Hsv) -> bool {
        self.contains_hue(hsv.hue_deg)
            && hsv.saturation >= self.min_saturation
            && hsv.value >= self.min_value
    }
}

impl FromStr for ColorClass {
    type Err = VisionError;

    /// Same as [`ColorClass::parse`].
    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        Self::parse(spec)
    }
}

impl fmt::Display for ColorClass {
    /// The full spec form `NAME:HMIN-HMAX:SMIN:VMIN`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}-{}:{}:{}",
            self.name, self.hue_min_deg, self.hue_max_deg, self.min_saturation, self.min_value
        )
    }
}

/// Class index meaning "no class" in the hue lookup table.
const NO_CLASS: u8 = u8::MAX;

/// Hue lookup-table resolution: bins per degree.
const HUE_BINS_PER_DEG: f64 = 10.0;

/// Number of hue bins covering `[0, 360)`.
const HUE_BINS: usize = 3600;

/// Most classes one detector can hold (one index is reserved for "none").
pub(crate) const MAX_CLASSES: usize = NO_CLASS as usize;

/// What the classifier says about one pixel that passed the chroma pre-test.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct PixelClass {
    /// Index of the colour class.
    pub(crate) class: u8,
    /// Whether the pixel also passes the class's saturation and value
    /// minimums (a fully coloured pixel rather than an edge or noise pixel).
    pub(crate) core: bool,
}

/// Per-pixel classifier: a hue lookup table (0.1° bins) mapping hue to the
/// class whose range contains it and whose centre is nearest, plus each
/// class's core thresholds.
#[derive(Debug)]
pub(crate) struct Classifier {
    hue_lut: Vec<u8>,
    min_saturation: Vec<f64>,
    min_max_channel: Vec<f64>,
}

impl Classifier {
    /// Builds the classifier; `classes` must be validated and at most
    /// [`MAX_CLASSES`] long.
    pub(crate) fn new(classes: &[ColorClass]) -> Self {
        let hue_lut = (0..HUE_BINS)
            .map(|bin| {
                let hue = (bin as f64 + 0.5) / HUE_BINS_PER_DEG;
                classes
                    .iter()
                    .enumerate()
                    .filter(|(_, class)| class.contains_hue(hue))
                    .map(|(index, class)| {
                        let d = (hue - class.hue_center_deg()).rem_euclid(360.0);
                        (index, d.min(360.0 - d))
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .and_then(|(index, _)| u8::try_from(index).ok())
                    .unwrap_or(NO_CLASS)
            })
            .collect();
        Self {
            hue_lut,
            min_saturation: classes.iter().map(|c| c.min_saturation).collect(),
            min_max_channel: classes.iter().map(|c| c.min_value * 255.0).collect(),
        }
    }

    /// Classifies a pixel whose chroma (`max - min` of R, G, B) is `chroma >
    /// 0` and whose largest channel is `max`.
    #[inline]
    pub(crate) fn classify(&self, r: u8, g: u8, b: u8, max: u8, chroma: u8) -> Option<PixelClass> {
        let hue = hue_deg(r, g, b, max, chroma);
        let bin = ((hue * HUE_BINS_PER_DEG) as usize).min(HUE_BINS - 1);
        let class = *self.hue_lut.get(bin)?;
        if class == NO_CLASS {
            return None;
        }
        let index = usize::from(class);
        let max = f64::from(max);
        let core = f64::from(chroma) >= self.min_saturation[index] * max
            && max >= self.min_max_channel[index];
        Some(PixelClass { class, core })
    }
}

//! The error type of the vision stage.

/// Everything that can go wrong in the vision stage. Every message names the
/// offending value so that a CLI user or a scenario author can fix it.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// An image is malformed or could not be read.
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
    /// A colour name that is not one of the presets.
    #[error("unknown colour name {name:?} (known: {known})")]
    UnknownColor {
        /// The name that was asked for.
        name: String,
        /// Comma-separated list of the preset names.
        known: String,
    },
    /// A colour spec string that does not follow the documented syntax.
    #[error("invalid colour spec {spec:?}: {reason}")]
    InvalidColorSpec {
        /// The spec as given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A colour class whose fields are out of range.
    #[error("invalid colour class {name:?}: {reason}")]
    InvalidColorClass {
        /// Name of the class.
        name: String,
        /// Which field is out of range, with its value.
        reason: String,
    },
    /// A tag family that is not one of those servocell detects.
    #[error("unknown tag family {name:?} (known: {known})")]
    UnknownTagFamily {
        /// The name that was asked for.
        name: String,
        /// Comma-separated list of the families.
        known: String,
    },
    /// A tag id outside its family.
    #[error("tag id {id} is not in {family}, whose ids are 0 to {}", count - 1)]
    UnknownTag {
        /// The family.
        family: &'static str,
        /// The id asked for.
        id: u32,
        /// How many codes the family has.
        count: u32,
    },
    /// A detector, tracker or report parameter out of its valid range.
    #[error("invalid parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Offending value, formatted.
        value: String,
        /// The valid range or the rule that was broken.
        reason: &'static str,
    },
}

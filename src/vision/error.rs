//! The error type of the vision stage.

use std::path::PathBuf;

/// Everything that can go wrong in the vision stage. Every message names the
/// offending value so that a CLI user or a scenario author can fix it.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    /// Width or height of an image is zero.
    #[error("image size {width}x{height} is empty: width and height must both be at least 1")]
    EmptyImage {
        /// Offending width in pixels.
        width: u32,
        /// Offending height in pixels.
        height: u32,
    },
    /// The row stride cannot hold one row of RGBA8 pixels.
    #[error(
        "row stride of {stride_bytes} bytes is less than 4 * width = {min_stride_bytes} bytes (width {width} px)"
    )]
    StrideTooSmall {
        /// Offending stride in bytes.
        stride_bytes: usize,
        /// Image width in pixels.
        width: u32,
        /// Smallest valid stride, `4 * width`.
        min_stride_bytes: usize,
    },
    /// The pixel buffer is shorter than the image geometry requires.
    #[error(
        "pixel buffer of {len_bytes} bytes is too small for a {width}x{height} RGBA8 image with a \
         {stride_bytes}-byte stride: it needs at least {needed_bytes} bytes"
    )]
    BufferTooSmall {
        /// Length of the buffer that was given.
        len_bytes: usize,
        /// Image width in pixels.
        width: u32,
        /// Image height in pixels.
        height: u32,
        /// Row stride in bytes.
        stride_bytes: usize,
        /// Bytes needed: `stride * (height - 1) + 4 * width`.
        needed_bytes: usize,
    },
    /// The image geometry does not fit in the address space.
    #[error("image size {width}x{height} with a {stride_bytes}-byte stride overflows usize")]
    SizeOverflow {
        /// Image width in pixels.
        width: u32,
        /// Image height in pixels.
        height: u32,
        /// Row stride in bytes.
        stride_bytes: usize,
    },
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
    /// An image file could not be read.
    #[error("cannot read {}: {source}", .path.display())]
    Io {
        /// Path of the file.
        path: PathBuf,
        /// Underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// An image file could not be decoded as PNG.
    #[error("cannot decode {} as PNG: {source}", .path.display())]
    Decode {
        /// Path of the file.
        path: PathBuf,
        /// Underlying decoder error.
        #[source]
        source: image::ImageError,
    },
}

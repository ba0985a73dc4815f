//! The cameras and markers of the built-in default scenario, written in the
//! scenario's own terms (what `assets/default.toml` spells out): Kim's
//! Section V stereo pair scaled by 0.4, the wrist camera on the shipped
//! arm's `camera_mount` link, the gripper marker and Kim's target.

use super::{CameraConfig, IntrinsicsConfig, MarkerConfig, MountConfig, WORLD};
use super::{STEREO_LEFT, STEREO_RIGHT, WRIST};

/// Kim's rig scaled by 0.4: baseline 0.4 m along world x centred at
/// (0, −0.45, 0.5), both optical axes along world +y, image-down along
/// world −z, 420 px on 640×480.
pub fn kim_pair() -> [CameraConfig; 2] {
    [(STEREO_LEFT, -0.2), (STEREO_RIGHT, 0.2)].map(|(name, x)| CameraConfig {
        name: name.to_owned(),
        intrinsics: IntrinsicsConfig {
            width: Some(640),
            height: Some(480),
            fx: Some(420.0),
            fy: Some(420.0),
            ..IntrinsicsConfig::default()
        },
        mount: MountConfig {
            parent: WORLD.to_owned(),
            xyz: [x, -0.45, 0.5],
            rpy: None,
            forward: Some([0.0, 1.0, 0.0]),
            down: Some([0.0, 0.0, -1.0]),
        },
        believed: Default::default(),
        sensor: None,
    })
}

/// The wrist camera of the default scenario: on the shipped arm's
/// `camera_mount` link (9 cm beside the tool flange, its z along the
/// tool's), pitched 0.6 rad towards the tool, so that it sees the gripper
/// marker and beyond it the cell (along the link's z it would see only the
/// floor at the stereo task's start), 500 px on 640×480.
/// `assets/wrist.toml` mounts it along the link's z ([`wrist_camera_along_link`]).
pub fn wrist_camera() -> CameraConfig {
    let mut camera = wrist_camera_along_link();
    camera.mount.rpy = Some([-0.6, 0.0, 0.0]);
    camera
}

/// The wrist camera in the frame of the shipped arm's `camera_mount` link
/// (the camera of `assets/wrist.toml`).
pub fn wrist_camera_along_link() -> CameraConfig {
    CameraConfig {
        name: WRIST.to_owned(),
        intrinsics: IntrinsicsConfig {
            width: Some(640),
            height: Some(480),
            fx: Some(500.0),
            fy: Some(500.0),
            ..IntrinsicsConfig::default()
        },
        mount: MountConfig {
            parent: "camera_mount".to_owned(),
            ..MountConfig::default()
        },
        believed: Default::default(),
        sensor: None,
    }
}

/// The default scenario's cameras: [`kim_pair`] and [`wrist_camera`].
pub fn default_cameras() -> Vec<CameraConfig> {
    let [left, right] = kim_pair();
    vec![left, right, wrist_camera()]
}

/// The default scenario's markers: the red gripper marker at the origin of
/// the shipped arm's `gripper_marker` link, and Kim's green target midway
/// between the cameras 1 m (2.5 m × 0.4) in front, half the gripper
/// marker's radius (at convergence it hides inside the gripper marker).
pub fn default_markers() -> Vec<MarkerConfig> {
    vec![
        MarkerConfig {
            name: "gripper".to_owned(),
            parent: "gripper_marker".to_owned(),
            xyz: [0.0; 3],
            rpy: [0.0; 3],
            color: "red".to_owned(),
            radius_m: 0.02,
            tag: None,
            emissive: false,
        },
        MarkerConfig {
            name: "target".to_owned(),
            parent: WORLD.to_owned(),
            xyz: [0.0, 0.55, 0.5],
            rpy: [0.0; 3],
            color: "green".to_owned(),
            radius_m: 0.01,
            tag: None,
            emissive: false,
        },
    ]
}

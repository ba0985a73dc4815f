//! The scene: posed, coloured instances of uploaded meshes, and the lights.
//! Plain CPU data: the caller rewrites poses every frame (they come from
//! physics), and the renderer uploads only the small per-instance records
//! (pose and colour, 80 bytes each) on each render; meshes stay on the GPU.

use bytemuck::{Pod, Zeroable};

use super::MeshHandle;
use crate::geometry::Pose;

/// One drawn object: a mesh at a pose with a colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawInstance {
    /// The uploaded mesh.
    pub mesh: MeshHandle,
    /// Takes mesh coordinates to world coordinates (f64; cast to f32 for
    /// the GPU).
    pub world_from_mesh: Pose,
    /// Linear RGBA in 0..1 before shading. Drawing is opaque: alpha is
    /// ignored and every rendered pixel has alpha 255.
    pub color: [f32; 4],
    /// Drawn in its colour whatever the light (it glows), not shaded.
    pub emissive: bool,
}

/// The index of an instance in its [`Scene`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct InstanceId(pub usize);

/// Ambient plus one directional light, Lambert shading:
/// `rgb = color · (ambient + directional · max(0, n · to_light))`.
/// With ambient ≥ 0.3 a coloured marker keeps its hue everywhere; only its
/// brightness varies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lights {
    /// Ambient intensity per channel.
    pub ambient: [f32; 3],
    /// Directional light intensity per channel.
    pub directional: [f32; 3],
    /// Direction from the scene TOWARDS the light, world frame (need not
    /// be unit length; zero switches the directional light off).
    pub direction_to_light: [f64; 3],
}

impl Default for Lights {
    /// Ambient 0.35 and a white light of 0.65 from above, slightly from +x
    /// and −y.
    fn default() -> Self {
        Self {
            ambient: [0.35; 3],
            directional: [0.65; 3],
            direction_to_light: [0.3, -0.4, 1.0],
        }
    }
}

impl Lights {
    /// No shading: every surface shows exactly its colour.
    pub fn unlit() -> Self {
        Self {
            ambient: [1.0; 3],
            directional: [0.0; 3],
            direction_to_light: [0.0, 0.0, 1.0],
        }
    }
}

/// Everything drawn in one frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The drawn objects, in any order (the renderer batches by mesh).
    pub instances: Vec<DrawInstance>,
    /// The lights.
    pub lights: Lights,
    /// The colour where nothing is drawn, linear RGBA 0..1.
    pub background: [f32; 4],
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

impl Scene {
    /// An empty scene, default lights, a mid-grey-blue background.
    pub fn new() -> Self {
        Self {
            instances: Vec::new(),
            lights: Lights::default(),
            background: [0.55, 0.6, 0.65, 1.0],
        }
    }

    /// Adds an instance and returns its id.
    pub fn add(&mut self, mesh: MeshHandle, world_from_mesh: Pose, color: [f32; 4]) -> InstanceId {
        self.instances.push(DrawInstance {
            mesh,
            world_from_mesh,
            color,
            emissive: false,
        });
        InstanceId(self.instances.len() - 1)
    }

    /// Moves an instance. Panics if `id` is not from this scene.
    pub fn set_pose(&mut self, id: InstanceId, world_from_mesh: Pose) {
        self.instances[id.0].world_from_mesh = world_from_mesh;
    }

    /// Recolours an instance. Panics if `id` is not from this scene.
    pub fn set_color(&mut self, id: InstanceId, color: [f32; 4]) {
        self.instances[id.0].color = color;
    }

    /// An instance. Panics if `id` is not from this scene.
    pub fn instance(&self, id: InstanceId) -> &DrawInstance {
        &self.instances[id.0]
    }

    /// An instance, mutably. Panics if `id` is not from this scene.
    pub fn instance_mut(&mut self, id: InstanceId) -> &mut DrawInstance {
        &mut self.instances[id.0]
    }
}

/// One instance as the GPU reads it: `world_from_mesh` (column-major 4×4)
/// and the colour, its alpha the shading flag (1 shaded, 0 emissive).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct GpuInstance {
    pub world_from_mesh: [[f32; 4]; 4],
    pub color: [f32; 4],
}

impl GpuInstance {
    pub(crate) fn new(instance: &DrawInstance) -> Self {
        let m = instance.world_from_mesh.to_homogeneous().cast::<f32>();
        Self {
            world_from_mesh: m.into(),
            color: shading_flag(instance),
        }
    }
}

/// An instance's colour as the shaders read it: alpha 1 for a shaded
/// instance, 0 for an emissive one (drawing is opaque: alpha is otherwise
/// unused).
fn shading_flag(instance: &DrawInstance) -> [f32; 4] {
    let [r, g, b, _] = instance.color;
    [r, g, b, if instance.emissive { 0.0 } else { 1.0 }]
}

/// One exact sphere as the GPU reads it: centre (world) and radius, colour
/// (its alpha the shading flag).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct GpuSphere {
    pub centre_radius: [f32; 4],
    pub color: [f32; 4],
}

impl GpuSphere {
    pub(crate) fn new(instance: &DrawInstance, radius: f32) -> Self {
        let c = instance.world_from_mesh.translation.vector.cast::<f32>();
        Self {
            centre_radius: [c.x, c.y, c.z, radius],
            color: shading_flag(instance),
        }
    }
}

/// One exact pattern as the GPU reads it: `world_from_mesh`, the light
/// cells' colour (the instance's) and the dark cells', each with its
/// shading flag, the cells per side and a cell's side, and the light
/// cells' bits (see [`super::CellPattern`]).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct GpuPattern {
    pub world_from_mesh: [[f32; 4]; 4],
    pub light: [f32; 4],
    pub dark: [f32; 4],
    pub columns_cell: [f32; 4],
    pub bits: [u32; 4],
}

impl GpuPattern {
    pub(crate) fn new(instance: &DrawInstance, look: &super::mesh::GpuPatternLook) -> Self {
        let [r, g, b, _] = look.dark_rgba;
        let shading = shading_flag(instance)[3];
        Self {
            world_from_mesh: GpuInstance::new(instance).world_from_mesh,
            light: shading_flag(instance),
            dark: [r, g, b, shading],
            columns_cell: [look.columns, look.cell_m, 0.0, 0.0],
            bits: look.bits,
        }
    }
}

/// The lens pass's uniform block (see `shaders/lens.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct GpuLens {
    pub out_k: [f32; 4],
    pub out_params: [f32; 4],
    pub coefficients: [f32; 4],
    pub coefficients2: [f32; 4],
    pub source_k: [f32; 4],
    pub source_params: [f32; 4],
}

impl GpuLens {
    /// The remap of `output` (a distorted view at row `row` of its page)
    /// into its undistorted `source`.
    pub(crate) fn new(
        output: &super::RenderCamera,
        source: &super::RenderCamera,
        row: u32,
    ) -> Self {
        use crate::camera::Distortion;
        let k = output.camera.intrinsics();
        let s = source.camera.intrinsics();
        let (model, c, c2) = match output.distortion {
            Distortion::Fisheye { k1, k2, k3, k4 } => (1.0, [k1, k2, k3, k4], 0.0),
            Distortion::PlumbBob { k1, k2, p1, p2, k3 } => (0.0, [k1, k2, p1, p2], k3),
            Distortion::None => (0.0, [0.0; 4], 0.0),
        };
        Self {
            out_k: [k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32],
            out_params: [k.skew as f32, model, row as f32, 0.0],
            coefficients: c.map(|c| c as f32),
            coefficients2: [c2 as f32, 0.0, 0.0, 0.0],
            source_k: [s.fx as f32, s.fy as f32, s.cx as f32, s.cy as f32],
            source_params: [
                s.skew as f32,
                source.width as f32,
                source.height as f32,
                0.0,
            ],
        }
    }
}

/// The per-view uniform block (see `shaders/scene.wgsl`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub(crate) struct GpuView {
    pub clip_from_world: [[f32; 4]; 4],
    pub clip_from_camera: [[f32; 4]; 4],
    pub camera_from_world: [[f32; 4]; 4],
    pub intrinsics: [f32; 4],
    pub params: [f32; 4],
    pub viewport: [f32; 4],
    pub direction_to_light: [f32; 4],
    pub direction_to_light_camera: [f32; 4],
    pub directional: [f32; 4],
    pub ambient: [f32; 4],
    pub background: [f32; 4],
}

impl GpuView {
    /// The uniforms of `camera` drawn at row `row` of an atlas page, in a
    /// scene of `lights` and `background`.
    pub(crate) fn new(
        camera: &super::RenderCamera,
        (lights, background): (&Lights, [f32; 4]),
        row: u32,
    ) -> Self {
        let d = nalgebra::Vector3::from(lights.direction_to_light);
        let d = d
            .try_normalize(1e-12)
            .unwrap_or_else(nalgebra::Vector3::zeros);
        let camera_from_world = camera.camera.world_from_camera().inverse();
        let d_camera = camera_from_world.rotation * d;
        let rgb = |c: [f32; 3]| [c[0], c[1], c[2], 0.0];
        let direction = |v: nalgebra::Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32, 0.0];
        let clip_from_camera = camera.clip_from_camera();
        let k = camera.camera.intrinsics();
        Self {
            clip_from_world: (clip_from_camera * camera_from_world.to_homogeneous())
                .cast::<f32>()
                .into(),
            clip_from_camera: clip_from_camera.cast::<f32>().into(),
            camera_from_world: camera_from_world.to_homogeneous().cast::<f32>().into(),
            intrinsics: [k.fx as f32, k.fy as f32, k.cx as f32, k.cy as f32],
            params: [k.skew as f32, camera.near as f32, camera.far as f32, 0.0],
            viewport: [0.0, row as f32, camera.width as f32, camera.height as f32],
            direction_to_light: direction(d),
            direction_to_light_camera: direction(d_camera),
            directional: rgb(lights.directional),
            ambient: rgb(lights.ambient),
            background,
        }
    }
}

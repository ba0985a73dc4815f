//! The workcell as a render scene: the arm's URDF visuals, the floor, the
//! table, the scenario's markers (balls or tags) and the object's markers, with the arm's
//! links (and the markers and cameras on them) updated every frame. The
//! cameras: every camera of the scenario, fixed or riding on its link.

use std::collections::HashMap;
use std::path::PathBuf;

use nalgebra::{Translation3, UnitQuaternion};

use super::{Cell, ObjectTag, Scenario, marker_rgb};
use crate::geometry::Pose;
use crate::render::{
    CellPattern, InstanceId, MeshHandle, RenderCamera, RenderError, Renderer, Scene, TriangleMesh,
    ViewId, Views,
};
use crate::robot::{LinkId, Shape};
use crate::vision::TagPattern;

/// The colour of URDF visuals that name none.
const DEFAULT_VISUAL_RGBA: [f32; 4] = [0.6, 0.6, 0.62, 1.0];
/// The floor's colour.
const FLOOR_RGBA: [f32; 4] = [0.32, 0.34, 0.36, 1.0];
/// A printed tag's paper and ink.
const TAG_WHITE_RGBA: [f32; 4] = [0.9, 0.9, 0.9, 1.0];
const TAG_BLACK_RGBA: [f32; 4] = [0.04, 0.04, 0.04, 1.0];
/// The posts the tags stand on.
const TAG_POST_RGBA: [f32; 4] = [0.45, 0.42, 0.38, 1.0];

/// The scene of a cell and which instances follow which link.
pub struct CellScene {
    /// The scene to render.
    pub scene: Scene,
    /// Per arm visual and marker on a link: its link, its pose in the
    /// link, its instance.
    link_visuals: Vec<(LinkId, Pose, InstanceId)>,
    /// What each instance of `scene` is ([`CellScene::objects`]).
    objects: Vec<String>,
}

/// The views of a cell: one per camera, in the cell's camera order.
pub struct CellViews {
    /// The views to render into.
    pub views: Views,
    /// The view of each of [`Cell::cameras`].
    pub ids: Vec<ViewId>,
}

impl CellScene {
    /// Uploads every mesh of the cell once (files are loaded once however
    /// many visuals use them) and places everything at `world_from_link`.
    pub fn new(
        renderer: &Renderer,
        scenario: &Scenario,
        cell: &Cell,
        world_from_link: &[Pose],
    ) -> Result<Self, RenderError> {
        let mut scene = Scene::new();
        scene.lights = scenario.lights.lights();
        let mut objects = Vec::new();
        let mut add = |scene: &mut Scene, name: String, mesh, pose, color| {
            objects.push(name);
            scene.add(mesh, pose, color)
        };
        let mut files: HashMap<(PathBuf, [u64; 3]), MeshHandle> = HashMap::new();
        let mut link_visuals = Vec::new();
        for (index, link) in cell.robot.links.iter().enumerate() {
            for visual in &link.visuals {
                let mesh = match &visual.shape {
                    Shape::Box { size } => renderer.upload_mesh(&TriangleMesh::cuboid(*size))?,
                    Shape::Cylinder { radius, length } => {
                        renderer.upload_mesh(&TriangleMesh::cylinder(*radius, *length))?
                    }
                    Shape::Capsule { radius, length } => renderer
                        .upload_mesh(&TriangleMesh::cylinder(*radius, length + 2.0 * radius))?,
                    Shape::Sphere { radius } => {
                        renderer.upload_mesh(&TriangleMesh::sphere(*radius))?
                    }
                    Shape::Mesh { path, scale } => {
                        let key = (path.clone(), scale.map(f64::to_bits));
                        match files.get(&key) {
                            Some(handle) => *handle,
                            None => {
                                let handle = renderer
                                    .upload_mesh(&TriangleMesh::from_file(path, *scale)?)?;
                                files.insert(key, handle);
                                handle
                            }
                        }
                    }
                };
                let rgba = visual.rgba.map_or(DEFAULT_VISUAL_RGBA, |c| {
                    [c[0] as f32, c[1] as f32, c[2] as f32, 1.0]
                });
                let instance = add(
                    &mut scene,
                    format!("link {}", link.name),
                    mesh,
                    world_from_link[index] * visual.link_from_geometry,
                    rgba,
                );
                link_visuals.push((LinkId(index), visual.link_from_geometry, instance));
            }
        }
        let floor = renderer.upload_mesh(&TriangleMesh::plane(6.0, 6.0))?;
        add(
            &mut scene,
            "floor".into(),
            floor,
            Pose::identity(),
            FLOOR_RGBA,
        );
        let table = &scenario.table;
        let table_height = table.top_z_m.max(0.005);
        let slab = renderer.upload_mesh(&TriangleMesh::cuboid([
            table.size_xy_m[0],
            table.size_xy_m[1],
            table_height,
        ]))?;
        add(
            &mut scene,
            "table".into(),
            slab,
            translation(
                table.centre_xy[0],
                table.centre_xy[1],
                table.top_z_m - table_height / 2.0,
            ),
            rgba(table.rgb),
        );
        let named = |name: &str| rgba(marker_rgb(name).unwrap_or([1.0, 1.0, 1.0]));
        // A taught target is a place, not a thing: it is not drawn.
        let taught_target = cell
            .stereo
            .as_ref()
            .filter(|stereo| stereo.target_taught)
            .map(|stereo| stereo.markers[1]);
        for (index, marker) in cell.markers.iter().enumerate() {
            if Some(index) == taught_target {
                continue;
            }
            let (mesh, in_parent, color) = match &marker.tag {
                Some(tag) => (
                    renderer.upload_mesh(&tag_mesh(&tag.pattern, tag.size_m))?,
                    tag.parent_from_tag,
                    TAG_WHITE_RGBA,
                ),
                None => (
                    renderer.upload_mesh(&TriangleMesh::sphere(marker.radius_m))?,
                    point_pose(marker.centre_in_parent),
                    named(&marker.color),
                ),
            };
            let pose = match marker.link {
                Some(link) => world_from_link[link.0] * in_parent,
                None => in_parent,
            };
            let name = format!("marker {}", marker.name);
            let instance = add(&mut scene, name, mesh, pose, color);
            scene.instance_mut(instance).emissive = marker.emissive;
            if let Some(link) = marker.link {
                link_visuals.push((link, in_parent, instance));
            }
        }
        for plane in &cell.planes {
            let [width, height] = plane.size_m;
            let texture = std::sync::Arc::clone(&plane.texture);
            let mesh =
                renderer.upload_mesh(&TriangleMesh::textured_plane(width, height, texture))?;
            let pose = match plane.link {
                Some(link) => world_from_link[link.0] * plane.parent_from_plane,
                None => plane.parent_from_plane,
            };
            let name = format!("plane {}", plane.name);
            let instance = add(&mut scene, name, mesh, pose, [1.0; 4]);
            scene.instance_mut(instance).emissive = plane.emissive;
            if let Some(link) = plane.link {
                link_visuals.push((link, plane.parent_from_plane, instance));
            }
        }
        if cell.object_tags.is_empty() {
            let dot = renderer.upload_mesh(&TriangleMesh::sphere(scenario.object.radius_m))?;
            for (i, p) in cell.object_points.iter().enumerate() {
                let name = format!("object point {i}");
                add(
                    &mut scene,
                    name,
                    dot,
                    point_pose(*p),
                    named(&scenario.object.color),
                );
            }
        }
        for tag in &cell.object_tags {
            add_tag(renderer, &mut scene, tag, table.top_z_m, &mut add)?;
        }
        Ok(Self {
            scene,
            link_visuals,
            objects,
        })
    }

    /// Adds an instance named `name` (see [`CellScene::objects`]).
    pub fn add(
        &mut self,
        name: &str,
        mesh: MeshHandle,
        world_from_mesh: Pose,
        color: [f32; 4],
    ) -> InstanceId {
        self.objects.push(name.to_owned());
        self.scene.add(mesh, world_from_mesh, color)
    }

    /// What each instance is, by [`InstanceId`] (the labels of a
    /// segmentation image, `Renderer::render_segmentation`): `link NAME`
    /// for each visual of an arm link, `marker NAME`, `floor`, `table`,
    /// `plane NAME`, `object point I`, `tag FAMILY:ID`, `tag post
    /// FAMILY:ID`, and the
    /// names given to [`CellScene::add`].
    pub fn objects(&self) -> &[String] {
        &self.objects
    }

    /// Moves the arm's visuals to the links' new poses.
    pub fn update(&mut self, world_from_link: &[Pose]) {
        for (link, link_from_visual, instance) in &self.link_visuals {
            self.scene
                .set_pose(*instance, world_from_link[link.0] * link_from_visual);
        }
    }
}

impl CellViews {
    /// A view per camera of the cell (its TRUE parameters), the arm at
    /// `world_from_link`.
    pub fn new(
        renderer: &Renderer,
        cell: &Cell,
        world_from_link: &[Pose],
    ) -> Result<Self, RenderError> {
        let mut views = renderer.create_views();
        let ids = cell
            .cameras
            .iter()
            .map(|camera| {
                let (width, height) = camera.size;
                let pinhole = camera.truth.pinhole(world_from_link);
                views.add(
                    &camera.name,
                    RenderCamera::new(pinhole, width, height)?
                        .with_distortion(camera.truth.distortion)?,
                )
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { views, ids })
    }

    /// Moves the cameras on links with the arm at `world_from_link`.
    pub fn update(&mut self, cell: &Cell, world_from_link: &[Pose]) -> Result<(), RenderError> {
        for (camera, id) in cell.cameras.iter().zip(&self.ids) {
            if camera.truth.mount.link().is_some() {
                self.views
                    .set_camera(*id, camera.truth.pinhole(world_from_link))?;
            }
        }
        Ok(())
    }

    /// The view of the camera at `index` of [`Cell::cameras`].
    pub fn of(&self, index: usize) -> ViewId {
        self.ids[index]
    }
}

/// A tag, drawn exactly from its pattern, on a grey post down to the
/// table's top at `table_top_z_m`.
fn add_tag(
    renderer: &Renderer,
    scene: &mut Scene,
    tag: &ObjectTag,
    table_top_z_m: f64,
    add: &mut impl FnMut(&mut Scene, String, MeshHandle, Pose, [f32; 4]) -> InstanceId,
) -> Result<(), RenderError> {
    let name = format!("{}:{}", tag.pattern.family, tag.pattern.id);
    let pattern = &tag.pattern;
    add(
        scene,
        format!("tag {name}"),
        renderer.upload_mesh(&tag_mesh(pattern, tag.size_m))?,
        tag.world_from_tag,
        TAG_WHITE_RGBA,
    );
    // The post's top stays a millimetre below the tag, out of its depth.
    let outer_m = pattern.outer_size_m(tag.size_m);
    let top_z_m = tag.world_from_tag.translation.z - 0.001;
    let height_m = top_z_m - table_top_z_m;
    if height_m > 0.0 {
        let post = renderer.upload_mesh(&TriangleMesh::cuboid([outer_m, outer_m, height_m]))?;
        let mut pose = tag.world_from_tag;
        pose.translation.z = top_z_m - height_m / 2.0;
        add(scene, format!("tag post {name}"), post, pose, TAG_POST_RGBA);
    }
    Ok(())
}

/// A tag of `pattern` whose border square is `size_m` a side, drawn
/// exactly from its pattern (white where the pattern is light, in the
/// instance's colour).
fn tag_mesh(pattern: &TagPattern, size_m: f64) -> TriangleMesh {
    TriangleMesh::cell_pattern(CellPattern {
        columns: pattern.total_width,
        cell_m: pattern.cell_m(size_m),
        light: pattern.white.clone(),
        dark_rgba: TAG_BLACK_RGBA,
    })
}

/// A pose that only translates, to `p`.
fn point_pose(p: nalgebra::Point3<f64>) -> Pose {
    translation(p.x, p.y, p.z)
}

fn translation(x: f64, y: f64, z: f64) -> Pose {
    Pose::from_parts(Translation3::new(x, y, z), UnitQuaternion::identity())
}

fn rgba(rgb: [f64; 3]) -> [f32; 4] {
    [rgb[0] as f32, rgb[1] as f32, rgb[2] as f32, 1.0]
}

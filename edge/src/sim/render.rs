//! The RGB-D renderer: what the glass-mounted Kinect-class camera sees.
//!
//! A scanline rasteriser with a z-buffer over the level's planar faces
//! (floor, ceiling, and the sides of every wall and box). For a planar face,
//! inverse depth and `(s, t) / z` are affine in pixel coordinates, so each
//! covered pixel costs a multiply-add and a compare; a second pass shades
//! each pixel from its face's procedural texture ([`super::texture`]) and a
//! third draws Kinect depth noise ([`super::depth_noise`]).
//!
//! Output follows TUM RGB-D: 8-bit RGB, depth `u16` = metres x 5000 with 0 =
//! no data, depth registered to colour (same pixels). The camera is an ideal
//! pinhole with the given intrinsics (distortion is ignored). All buffers are
//! sized at construction: [`Renderer::render_into`] does not allocate.

use nalgebra::{Isometry3, Vector3};

use super::depth_noise::{KinectNoise, NormalTable, pixel_bits};
use super::scene::{LevelScene, SolidSource};
use super::texture::{self, Material, Surface};
use crate::camera::Intrinsics;

/// TUM depth scale: stored value per metre.
pub const DEPTH_SCALE: f32 = 5000.0;
/// Near clipping distance, metres (well under the sensor's 0.4 m minimum).
const NEAR_M: f64 = 0.02;
/// No face drawn at this pixel.
const NO_FACE: u16 = u16::MAX;
/// Entries of the incidence look-up tables (over cos theta in [0, 1]).
const INCIDENCE_LUT: usize = 1024;

/// One RGB-D image pair in TUM convention.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbdFrame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major RGB, 3 bytes per pixel.
    pub rgb: Vec<u8>,
    /// Row-major depth, metres x [`DEPTH_SCALE`], 0 = no data.
    pub depth: Vec<u16>,
}

impl RgbdFrame {
    /// A black frame with no depth, sized for the intrinsics.
    pub fn new(intrinsics: &Intrinsics) -> RgbdFrame {
        let n = intrinsics.pixel_count();
        RgbdFrame {
            width: intrinsics.width,
            height: intrinsics.height,
            rgb: vec![0; 3 * n],
            depth: vec![0; n],
        }
    }

    /// Depth at pixel (u, v), metres, if there is data.
    pub fn depth_m(&self, u: u32, v: u32) -> Option<f32> {
        let d = self.depth[(v * self.width + u) as usize];
        (d != 0).then(|| d as f32 / DEPTH_SCALE)
    }

    /// Fraction of pixels with depth.
    pub fn depth_coverage(&self) -> f64 {
        self.depth.iter().filter(|&&d| d != 0).count() as f64 / self.depth.len() as f64
    }
}

/// Per-frame inputs of the renderer besides the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderSettings {
    /// Seed of the run; with `frame` it fixes every noise value.
    pub seed: u64,
    /// Frame number within the run.
    pub frame: u64,
    /// Whether to add sensor noise (depth and colour); without it depth is
    /// exact (still range-limited), for tests and ground-truth views.
    pub noisy: bool,
}

/// A planar convex face of the scene.
#[derive(Debug, Clone)]
struct Face {
    corners: [Vector3<f64>; 4],
    normal: Vector3<f64>,
    /// Texture origin and axes (unit vectors in the plane), metres.
    origin: Vector3<f64>,
    s_axis: Vector3<f64>,
    t_axis: Vector3<f64>,
    surface: Surface,
}

/// A visible face's per-frame coefficients over pixel (u, v).
#[derive(Debug, Clone, Copy, Default)]
struct FrameFace {
    /// Inverse depth = `inv_z[0] u + inv_z[1] v + inv_z[2]`, 1/m.
    inv_z: [f32; 3],
    /// `s = (s_num . (u, v, 1)) z + s_off`, metres.
    s_num: [f32; 3],
    s_off: f32,
    /// `t = (t_num . (u, v, 1)) z + t_off`, metres.
    t_num: [f32; 3],
    t_off: f32,
    /// |distance of the camera from the plane|, metres: cos(incidence) =
    /// `plane_dist * inv_z / |ray|`.
    plane_dist: f32,
    face: u16,
}

/// Renders RGB-D frames of one level; build once, render many.
pub struct Renderer {
    intrinsics: Intrinsics,
    faces: Vec<Face>,
    noise: KinectNoise,
    normals: NormalTable,
    /// Lateral sigma (px) by quantised cos(incidence).
    lateral_lut: Vec<f32>,
    /// Grazing term theta^2 / (pi/2 - theta)^2 by quantised cos(incidence).
    grazing_lut: Vec<f32>,
    /// |ray| of each pixel's ray (x', y', 1).
    ray_norm: Vec<f32>,
    frame_faces: Vec<FrameFace>,
    inv_z: Vec<f32>,
    face_of: Vec<u16>,
    ideal_z: Vec<f32>,
    /// Quantised cos(incidence) per pixel: index into the incidence LUTs.
    incidence: Vec<u16>,
    /// Per-pixel random bits of this frame (noise), drawn once in pass 2.
    bits: Vec<u64>,
}

impl Renderer {
    /// Prepares the faces of a level and all per-frame buffers.
    pub fn new(level: &LevelScene, intrinsics: Intrinsics) -> Renderer {
        Self::with_noise(level, intrinsics, KinectNoise::default())
    }

    /// As [`Renderer::new`] with other noise parameters.
    pub fn with_noise(level: &LevelScene, intrinsics: Intrinsics, noise: KinectNoise) -> Renderer {
        let faces = build_faces(level);
        assert!(
            faces.len() < NO_FACE as usize,
            "too many faces for a u16 id"
        );
        let n = intrinsics.pixel_count();
        let mut ray_norm = Vec::with_capacity(n);
        for v in 0..intrinsics.height {
            for u in 0..intrinsics.width {
                let x = (u as f64 - intrinsics.cx) / intrinsics.fx;
                let y = (v as f64 - intrinsics.cy) / intrinsics.fy;
                ray_norm.push((x * x + y * y + 1.0).sqrt() as f32);
            }
        }
        let (mut lateral_lut, mut grazing_lut) = (Vec::new(), Vec::new());
        // Beyond the largest incidence there is no data; clamp there so
        // pixels next to grazing or empty ones do not jitter far.
        let min_cos = noise.max_incidence_rad.cos();
        for k in 0..=INCIDENCE_LUT {
            let cos = (k as f32 / INCIDENCE_LUT as f32).clamp(min_cos, 1.0);
            let theta = cos.acos();
            let g = theta / (std::f32::consts::FRAC_PI_2 - theta);
            lateral_lut.push(noise.lateral_sigma_px(theta));
            grazing_lut.push(g * g);
        }
        Renderer {
            intrinsics,
            faces,
            noise,
            normals: NormalTable::new(),
            lateral_lut,
            grazing_lut,
            ray_norm,
            frame_faces: Vec::with_capacity(NO_FACE as usize),
            inv_z: vec![0.0; n],
            face_of: vec![NO_FACE; n],
            ideal_z: vec![0.0; n],
            incidence: vec![0; n],
            bits: vec![0; n],
        }
    }

    /// The intrinsics frames are rendered with.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Number of planar faces in the scene.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// One view of `level` from `world_from_camera`, with a renderer built
    /// for it (the `render` command, tests): for a sequence, keep a
    /// [`Renderer`] and render into one frame.
    pub fn render_once(
        level: &LevelScene,
        intrinsics: Intrinsics,
        world_from_camera: &Isometry3<f64>,
        settings: &RenderSettings,
    ) -> RgbdFrame {
        let mut frame = RgbdFrame::new(&intrinsics);
        Renderer::new(level, intrinsics).render_into(world_from_camera, settings, &mut frame);
        frame
    }

    /// Renders the view from `world_from_camera` into `out` (sized for the
    /// intrinsics; see [`RgbdFrame::new`]).
    pub fn render_into(
        &mut self,
        world_from_camera: &Isometry3<f64>,
        settings: &RenderSettings,
        out: &mut RgbdFrame,
    ) {
        debug_assert_eq!(out.depth.len(), self.intrinsics.pixel_count());
        self.rasterise(world_from_camera);
        self.shade(settings, out);
        self.measure_depth(settings, out);
    }

    /// Pass 1: z-buffer of face ids.
    fn rasterise(&mut self, world_from_camera: &Isometry3<f64>) {
        self.inv_z.fill(0.0);
        self.face_of.fill(NO_FACE);
        self.frame_faces.clear();
        let camera_from_world = world_from_camera.inverse();
        let cam_pos = world_from_camera.translation.vector;
        let rot = camera_from_world.rotation.to_rotation_matrix();
        let k = self.intrinsics;
        for fi in 0..self.faces.len() {
            let face = &self.faces[fi];
            let plane_k = face.normal.dot(&face.origin);
            let d_c = plane_k - face.normal.dot(&cam_pos);
            if d_c > -1e-9 {
                continue; // Back face, or the camera is in its plane.
            }
            let mut poly = [Vector3::zeros(); 8];
            let mut n = 0;
            let corners = face
                .corners
                .map(|c| camera_from_world * nalgebra::Point3::from(c))
                .map(|p| p.coords);
            // Sutherland-Hodgman against z >= NEAR_M.
            for i in 0..4 {
                let a = corners[i];
                let b = corners[(i + 1) % 4];
                let (ina, inb) = (a.z >= NEAR_M, b.z >= NEAR_M);
                if ina {
                    poly[n] = a;
                    n += 1;
                }
                if ina != inb {
                    let t = (NEAR_M - a.z) / (b.z - a.z);
                    poly[n] = a + (b - a) * t;
                    n += 1;
                }
            }
            if n < 3 {
                continue;
            }
            let mut screen = [(0.0f32, 0.0f32); 8];
            let (mut umin, mut umax, mut vmin, mut vmax) = (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            );
            for i in 0..n {
                let p = poly[i];
                let u = k.fx * p.x / p.z + k.cx;
                let v = k.fy * p.y / p.z + k.cy;
                umin = umin.min(u);
                umax = umax.max(u);
                vmin = vmin.min(v);
                vmax = vmax.max(v);
                screen[i] = (u as f32, v as f32);
            }
            if umax < 0.0
                || vmax < 0.0
                || umin > (k.width - 1) as f64
                || vmin > (k.height - 1) as f64
            {
                continue;
            }
            let n_c = rot * face.normal;
            let affine = |a: Vector3<f64>, scale: f64| {
                [
                    (a.x / k.fx * scale) as f32,
                    (a.y / k.fy * scale) as f32,
                    ((a.z - a.x * k.cx / k.fx - a.y * k.cy / k.fy) * scale) as f32,
                ]
            };
            let id = self.frame_faces.len() as u16;
            let ff = FrameFace {
                inv_z: affine(n_c, 1.0 / d_c),
                s_num: affine(rot * face.s_axis, 1.0),
                s_off: face.s_axis.dot(&(cam_pos - face.origin)) as f32,
                t_num: affine(rot * face.t_axis, 1.0),
                t_off: face.t_axis.dot(&(cam_pos - face.origin)) as f32,
                plane_dist: (-d_c) as f32,
                face: fi as u16,
            };
            self.frame_faces.push(ff);
            scan_convert(
                &screen[..n],
                ff.inv_z,
                id,
                k.width as usize,
                k.height as usize,
                &mut self.inv_z,
                &mut self.face_of,
            );
        }
    }

    /// Pass 2: colour (with sensor noise), exact depth and incidence of
    /// every pixel.
    fn shade(&mut self, settings: &RenderSettings, out: &mut RgbdFrame) {
        let w = self.intrinsics.width as usize;
        let lut_scale = INCIDENCE_LUT as f32;
        for (v, (((((ids, inv_z), ideal_z), incidence), bits), (rgb, ray_norm))) in self
            .face_of
            .chunks_exact(w)
            .zip(self.inv_z.chunks_exact(w))
            .zip(self.ideal_z.chunks_exact_mut(w))
            .zip(self.incidence.chunks_exact_mut(w))
            .zip(self.bits.chunks_exact_mut(w))
            .zip(
                out.rgb
                    .chunks_exact_mut(3 * w)
                    .zip(self.ray_norm.chunks_exact(w)),
            )
            .enumerate()
        {
            let vf = v as f32;
            for u in 0..w {
                let b = if settings.noisy {
                    pixel_bits(settings.seed, settings.frame, (v * w + u) as u64)
                } else {
                    0
                };
                bits[u] = b;
                let id = ids[u];
                let px = &mut rgb[3 * u..3 * u + 3];
                if id == NO_FACE {
                    px.fill(0);
                    ideal_z[u] = 0.0;
                    incidence[u] = 0;
                    continue;
                }
                let ff = &self.frame_faces[id as usize];
                let uf = u as f32;
                let iz = inv_z[u];
                let z = 1.0 / iz;
                let s = (ff.s_num[0] * uf + ff.s_num[1] * vf + ff.s_num[2]) * z + ff.s_off;
                let t = (ff.t_num[0] * uf + ff.t_num[1] * vf + ff.t_num[2]) * z + ff.t_off;
                let surface = &self.faces[ff.face as usize].surface;
                let c = texture::albedo(surface, s, t);
                // Colour noise: about +-3 levels per channel from 7 bits each
                // (0 when exact). `as u8` saturates, so no clamp is needed.
                let n = |ch: u64| {
                    if settings.noisy {
                        ((b >> (36 + 7 * ch)) & 0x7f) as f32 * (7.0 / 128.0) - 3.0
                    } else {
                        0.5
                    }
                };
                px[0] = (c[0] * surface.shade + n(0)) as u8;
                px[1] = (c[1] * surface.shade + n(1)) as u8;
                px[2] = (c[2] * surface.shade + n(2)) as u8;
                ideal_z[u] = z;
                incidence[u] = ((ff.plane_dist * iz / ray_norm[u]).min(1.0) * lut_scale) as u16;
            }
        }
    }

    /// Pass 3: what the depth sensor reports.
    fn measure_depth(&mut self, settings: &RenderSettings, out: &mut RgbdFrame) {
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let noise = self.noise;
        let min_incidence = (noise.max_incidence_rad.cos() * INCIDENCE_LUT as f32).ceil() as u16;
        // Rounds a small signed value (|x| < 64) without a libm call.
        let round_small = |x: f32| (x + 64.5) as i32 - 64;
        for v in 0..h {
            for u in 0..w {
                let k = v * w + u;
                let (z, inc) = if settings.noisy {
                    let bits = self.bits[k];
                    // Lateral noise: read a neighbour's surface.
                    let sigma_px = self.lateral_lut[self.incidence[k] as usize] * noise.scale;
                    let du = round_small(sigma_px * self.normals.draw(bits, 0));
                    let dv = round_small(sigma_px * self.normals.draw(bits, 12));
                    let su = (u as i32 + du).clamp(0, w as i32 - 1) as usize;
                    let sv = (v as i32 + dv).clamp(0, h as i32 - 1) as usize;
                    let src = sv * w + su;
                    let (z, inc) = (self.ideal_z[src], self.incidence[src]);
                    let z = if z > 0.0 {
                        let d = z - 0.4;
                        let sigma = 0.0012
                            + 0.0019 * d * d
                            + 0.0001 / z.sqrt() * self.grazing_lut[inc as usize];
                        z + noise.scale * sigma * self.normals.draw(bits, 24)
                    } else {
                        0.0
                    };
                    (z, inc)
                } else {
                    (self.ideal_z[k], self.incidence[k])
                };
                out.depth[k] =
                    if z >= noise.min_depth_m && z <= noise.max_depth_m && inc >= min_incidence {
                        (z * DEPTH_SCALE + 0.5) as u16
                    } else {
                        0
                    };
            }
        }
    }
}

/// Fills the pixels of a convex screen polygon, keeping the nearest face.
fn scan_convert(
    poly: &[(f32, f32)],
    inv_z: [f32; 3],
    id: u16,
    w: usize,
    h: usize,
    zbuf: &mut [f32],
    ids: &mut [u16],
) {
    const EPS: f32 = 1e-3;
    let (mut ymin, mut ymax) = (f32::INFINITY, f32::NEG_INFINITY);
    for p in poly {
        ymin = ymin.min(p.1);
        ymax = ymax.max(p.1);
    }
    let v0 = (ymin - EPS).ceil().max(0.0) as usize;
    let v1 = (ymax + EPS).floor().min(h as f32 - 1.0);
    if v1 < 0.0 {
        return;
    }
    for v in v0..=v1 as usize {
        let vf = v as f32;
        let (mut xl, mut xr) = (f32::INFINITY, f32::NEG_INFINITY);
        for e in 0..poly.len() {
            let a = poly[e];
            let b = poly[(e + 1) % poly.len()];
            if (a.1 <= vf) != (b.1 <= vf) {
                let x = a.0 + (vf - a.1) * (b.0 - a.0) / (b.1 - a.1);
                xl = xl.min(x);
                xr = xr.max(x);
            } else if a.1 == vf && b.1 == vf {
                xl = xl.min(a.0.min(b.0));
                xr = xr.max(a.0.max(b.0));
            }
        }
        if xl > xr {
            continue;
        }
        let u0 = (xl - EPS).ceil().max(0.0) as usize;
        let u1 = (xr + EPS).floor().min(w as f32 - 1.0);
        if u1 < u0 as f32 {
            continue;
        }
        let row = v * w;
        let mut iz = inv_z[0] * u0 as f32 + inv_z[1] * vf + inv_z[2];
        for u in u0..=u1 as usize {
            let k = row + u;
            if iz > zbuf[k] {
                zbuf[k] = iz;
                ids[k] = id;
            }
            iz += inv_z[0];
        }
    }
}

/// The planar faces of a level: floor, ceiling, and the visible sides of
/// every solid.
fn build_faces(level: &LevelScene) -> Vec<Face> {
    let [sx, sy] = level.size_m;
    let c = level.ceiling_m;
    let quad = |z: f64, x0: f64, y0: f64, x1: f64, y1: f64, up: bool| {
        let (a, b, cc, d) = (
            Vector3::new(x0, y0, z),
            Vector3::new(x1, y0, z),
            Vector3::new(x1, y1, z),
            Vector3::new(x0, y1, z),
        );
        if up { [a, b, cc, d] } else { [a, d, cc, b] }
    };
    let mut faces = Vec::new();
    let mut push = |corners,
                    normal: Vector3<f64>,
                    origin,
                    s_axis,
                    t_axis,
                    material,
                    length_m: f64,
                    height_m: f64| {
        let seed = texture::hash2(faces.len() as i32, 0x5eed, 0x9e37);
        faces.push(Face {
            corners,
            normal,
            origin,
            s_axis,
            t_axis,
            surface: Surface {
                material,
                seed,
                length_m: length_m as f32,
                height_m: height_m as f32,
                shade: texture::face_shade([normal.x, normal.y, normal.z]),
            },
        });
    };
    push(
        quad(0.0, 0.0, 0.0, sx, sy, true),
        Vector3::z(),
        Vector3::zeros(),
        Vector3::x(),
        Vector3::y(),
        Material::Floor,
        sx,
        sy,
    );
    push(
        quad(c, 0.0, 0.0, sx, sy, false),
        -Vector3::z(),
        Vector3::new(0.0, 0.0, c),
        Vector3::x(),
        Vector3::y(),
        Material::Ceiling,
        sx,
        sy,
    );
    for solid in &level.solids {
        let (z0, z1) = (solid.z_min_m, solid.z_max_m);
        let (material, thickness) = match solid.source {
            SolidSource::Wall(_) => {
                let a = (solid.footprint[1] - solid.footprint[0]).norm();
                let b = (solid.footprint[2] - solid.footprint[1]).norm();
                (Material::Wall, a.min(b))
            }
            SolidSource::Clutter(i) => (
                Material::Furniture(texture::furniture_palette(&level.clutter_labels[i])),
                0.0,
            ),
        };
        for i in 0..4 {
            let a = solid.footprint[i];
            let b = solid.footprint[(i + 1) % 4];
            let len = (b - a).norm();
            let (n2, _) = solid.side_plane(i);
            let e = (b - a) / len;
            let material = if material == Material::Wall && len <= thickness + 1e-9 {
                Material::DoorFrame
            } else {
                material
            };
            push(
                [
                    Vector3::new(a.x, a.y, z0),
                    Vector3::new(b.x, b.y, z0),
                    Vector3::new(b.x, b.y, z1),
                    Vector3::new(a.x, a.y, z1),
                ],
                Vector3::new(n2.x, n2.y, 0.0),
                Vector3::new(a.x, a.y, z0),
                Vector3::new(e.x, e.y, 0.0),
                Vector3::z(),
                material,
                len,
                z1 - z0,
            );
        }
        if let SolidSource::Clutter(_) = solid.source {
            let (lo, hi) = solid.bounds();
            if z1 < c - 1e-9 {
                push(
                    quad(z1, lo.x, lo.y, hi.x, hi.y, true),
                    Vector3::z(),
                    Vector3::new(lo.x, lo.y, z1),
                    Vector3::x(),
                    Vector3::y(),
                    material,
                    hi.x - lo.x,
                    hi.y - lo.y,
                );
            }
            if z0 > 1e-9 {
                push(
                    quad(z0, lo.x, lo.y, hi.x, hi.y, false),
                    -Vector3::z(),
                    Vector3::new(lo.x, lo.y, z0),
                    Vector3::x(),
                    Vector3::y(),
                    material,
                    hi.x - lo.x,
                    hi.y - lo.y,
                );
            }
        }
    }
    faces
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::world_from_camera;
    use wayfinder_api::building::Building;

    /// A 10 x 6 m room with a wall across at x = 6 (face at x = 5.925).
    fn room() -> LevelScene {
        let b = Building::from_json(
            &serde_json::json!({
                "format": "wayfinder-building/1", "name": "R", "origin": {"lat": 0.0, "lon": 0.0}, "north_deg": 0.0,
                "levels": [{ "level": 0, "size": [10.0, 6.0], "ceiling": 2.6,
                    "walls": [ {"from": [6.0, 0.0], "to": [6.0, 6.0]} ],
                    "clutter": [ {"label": "shelf", "min": [4.5, 2.5, 1.4], "max": [4.8, 3.5, 1.7]} ] }],
                "pois": []
            })
            .to_string(),
        )
        .expect("valid");
        LevelScene::new(&b.levels[0])
    }

    fn render(level: &LevelScene, pose: &Isometry3<f64>, noisy: bool, frame: u64) -> RgbdFrame {
        let k = Intrinsics::simulated_fr1();
        let mut r = Renderer::new(level, k);
        let mut out = RgbdFrame::new(&k);
        r.render_into(
            pose,
            &RenderSettings {
                seed: 1,
                frame,
                noisy,
            },
            &mut out,
        );
        out
    }

    #[test]
    fn depth_of_a_facing_wall_is_its_distance_within_the_noise_model() {
        let level = room();
        // Level camera at x = 3.925 facing the wall face at 5.925: 2.0 m.
        let pose = world_from_camera(Vector3::new(3.925, 2.0, 1.2), 0.0, 0.0, 0.0);
        let exact = render(&level, &pose, false, 0);
        let k = Intrinsics::simulated_fr1();
        let (cu, cv) = (k.cx.round() as u32, k.cy.round() as u32);
        assert!((exact.depth_m(cu, cv).expect("depth") - 2.0).abs() < 1e-3);
        let noisy = render(&level, &pose, true, 0);
        let sigma = KinectNoise::default().axial_sigma_m(2.0, 0.0) as f64;
        let mut values = Vec::new();
        for v in cv - 40..cv + 40 {
            for u in cu - 60..cu + 60 {
                values.push(noisy.depth_m(u, v).expect("wall in range") as f64);
            }
        }
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let sd =
            (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt();
        assert!((mean - 2.0).abs() < 0.1 * sigma, "mean {mean}");
        assert!(
            sd > 0.85 * sigma && sd < 1.15 * sigma,
            "sd {sd} vs model {sigma}"
        );
    }

    #[test]
    fn depth_is_limited_to_the_sensor_range() {
        let level = room();
        let k = Intrinsics::simulated_fr1();
        let (cu, cv) = (k.cx.round() as u32, k.cy.round() as u32);
        let exact = |pose: &Isometry3<f64>, noise: KinectNoise| {
            let mut r = Renderer::with_noise(&level, k, noise);
            let mut out = RgbdFrame::new(&k);
            r.render_into(
                pose,
                &RenderSettings {
                    seed: 1,
                    frame: 0,
                    noisy: false,
                },
                &mut out,
            );
            out.depth_m(cu, cv)
        };
        // The wall face at x = 5.925, seen level from x = 1.0: 4.925 m.
        let far = world_from_camera(Vector3::new(1.0, 3.0, 1.0), 0.0, 0.0, 0.0);
        assert_eq!(
            exact(&far, KinectNoise::default()),
            None,
            "beyond 4.5 m: no data"
        );
        let wide = KinectNoise {
            max_depth_m: 6.0,
            ..KinectNoise::default()
        };
        assert!(
            (exact(&far, wide).expect("within 6 m") - 4.925).abs() < 1e-3,
            "the range limit is what hid it"
        );
        // 0.3 m from the wall: under the 0.4 m minimum; 0.5 m: seen.
        let near = world_from_camera(Vector3::new(5.625, 3.0, 1.0), 0.0, 0.0, 0.0);
        assert_eq!(exact(&near, KinectNoise::default()), None);
        let ok = world_from_camera(Vector3::new(5.425, 3.0, 1.0), 0.0, 0.0, 0.0);
        assert!((exact(&ok, KinectNoise::default()).expect("0.5 m") - 0.5).abs() < 1e-3);
    }

    #[test]
    fn floor_depth_follows_camera_height_and_pitch() {
        let level = room();
        let pitch = 15f64.to_radians();
        let pose = world_from_camera(Vector3::new(1.0, 3.0, 1.6), 0.0, pitch, 0.0);
        let f = render(&level, &pose, false, 0);
        let k = Intrinsics::simulated_fr1();
        // Bottom row centre: ray angle below the axis = atan((479 - cy) / fy).
        let v = 479.0;
        let below = ((v - k.cy) / k.fy).atan() + pitch;
        let range = 1.6 / below.sin();
        let z_expected = range * ((v - k.cy) / k.fy).atan().cos();
        let z = f.depth_m(k.cx.round() as u32, v as u32).expect("floor") as f64;
        assert!((z - z_expected).abs() < 2e-3, "{z} vs {z_expected}");
    }

    #[test]
    fn head_level_shelf_is_seen_from_below() {
        let level = room();
        // Standing in front of the shelf, looking at it level: its front face
        // (x = 4.5) is at 1.0 m, above the floor seen below it.
        let pose = world_from_camera(Vector3::new(3.5, 3.0, 1.55), 0.0, 0.0, 0.0);
        let f = render(&level, &pose, false, 0);
        let k = Intrinsics::simulated_fr1();
        assert!((f.depth_m(k.cx as u32, k.cy as u32).expect("shelf") - 1.0).abs() < 1e-3);
    }

    #[test]
    fn rendering_is_deterministic_for_a_seed() {
        let level = room();
        let pose = world_from_camera(Vector3::new(2.0, 2.0, 1.6), 0.3, 0.26, 0.0);
        assert_eq!(
            render(&level, &pose, true, 3),
            render(&level, &pose, true, 3)
        );
        assert_ne!(
            render(&level, &pose, true, 3).depth,
            render(&level, &pose, true, 4).depth
        );
    }
}

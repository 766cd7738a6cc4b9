//! The camera model: a pinhole camera (intrinsics from a calibration file, or
//! Kinova's defaults for the Gen3's colour camera), where it sits on the tool
//! (the hand-eye transform) and where the tool was at capture (the arm's
//! measured pose). Back-projection of a pixel onto a horizontal plane.
//!
//! The calibration file (TOML, docs/detect.md):
//!
//! ```toml
//! # Intrinsics of the undistorted image, in pixels.
//! [intrinsics]
//! width = 640
//! height = 480
//! fx = 653.68229
//! fy = 651.855994
//! cx = 311.753415
//! cy = 232.400954
//! # Optional: the camera's optical frame (x right, y down, z out of the
//! # lens) in the tool frame; identity when left out.
//! [hand_eye]
//! translation = [0.0, 0.0, 0.0]  # m
//! rotation = [0.0, 0.0, 0.0]     # degrees, theta_x, theta_y, theta_z as in a pose
//! ```
//!
//! Poses are Kortex's Cartesian poses: x, y, z in metres in the base frame and
//! theta_x, theta_y, theta_z in degrees, read as rotations about the fixed base
//! axes x, then y, then z: R = Rz(theta_z) Ry(theta_y) Rx(theta_x).

use crate::geom::Pose;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The widest view a calibration may give (a fisheye is about 180 deg; the
/// Gen3's wrist camera about 65).
pub const MAX_FIELD_OF_VIEW: f64 = 160.0;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

/// Kinova's default colour calibrations for the Gen3 vision module (its ROS
/// vision package, `default_color_calib_640x480.ini` and `_1280x720.ini`).
pub const GEN3_640X480: Intrinsics = Intrinsics {
    width: 640,
    height: 480,
    fx: 653.68229,
    fy: 651.855994,
    cx: 311.753415,
    cy: 232.400954,
};
pub const GEN3_1280X720: Intrinsics = Intrinsics {
    width: 1280,
    height: 720,
    fx: 1297.672904,
    fy: 1298.631344,
    cx: 620.914026,
    cy: 238.280325,
};

/// A calibration file: intrinsics and the hand-eye transform.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub intrinsics: Intrinsics,
    #[serde(default)]
    pub hand_eye: Option<HandEye>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandEye {
    pub translation: [f64; 3],
    pub rotation: [f64; 3],
}

impl HandEye {
    pub const IDENTITY: HandEye = HandEye {
        translation: [0.0; 3],
        rotation: [0.0; 3],
    };

    /// Finite, and the camera within 1 m of the tool.
    pub fn check(&self) -> Result<(), String> {
        let finite = self
            .translation
            .iter()
            .chain(&self.rotation)
            .all(|v| v.is_finite());
        if !finite || self.translation.iter().any(|v| v.abs() > 1.0) {
            return Err(format!(
                "hand_eye {:?} {:?}: expected finite numbers, translation within 1 m",
                self.translation, self.rotation
            ));
        }
        Ok(())
    }

    pub fn pose(&self) -> Pose {
        Pose {
            translation: self.translation,
            rotation: self.rotation,
        }
    }

    pub fn from_pose(pose: &Pose) -> HandEye {
        HandEye {
            translation: pose.translation,
            rotation: pose.rotation,
        }
    }
}

impl Calibration {
    /// The Gen3's built-in calibration of frames of this size, if it has one.
    pub fn gen3_of_size(width: u32, height: u32) -> Option<Calibration> {
        [GEN3_640X480, GEN3_1280X720]
            .into_iter()
            .find(|i| (i.width, i.height) == (width, height))
            .map(|intrinsics| Calibration {
                intrinsics,
                hand_eye: None,
            })
    }

    /// `gen3-640x480`, `gen3-1280x720`, or a calibration file.
    pub fn load(name: &str) -> Result<Calibration, String> {
        let builtin = |intrinsics| Calibration {
            intrinsics,
            hand_eye: None,
        };
        match name {
            "gen3-640x480" => return Ok(builtin(GEN3_640X480)),
            "gen3-1280x720" => return Ok(builtin(GEN3_1280X720)),
            _ => {}
        }
        let path = Path::new(name);
        let text = crate::util::fsutil::read_text_capped(path, 1 << 16)
            .map_err(|e| format!("camera calibration {name}: {e} (expected a TOML file, gen3-640x480 or gen3-1280x720)"))?;
        Calibration::parse(&text, name)
    }

    pub fn parse(text: &str, shown: &str) -> Result<Calibration, String> {
        let c: Calibration = toml::from_str(text).map_err(|e| {
            format!(
                "camera calibration {shown}: {}",
                crate::util::excerpt::toml_message(&e, text)
            )
        })?;
        let i = &c.intrinsics;
        let fine = (16..=8192).contains(&i.width)
            && (16..=8192).contains(&i.height)
            && [i.fx, i.fy].iter().all(|f| f.is_finite() && *f > 1.0)
            && (0.0..=i.width as f64).contains(&i.cx)
            && (0.0..=i.height as f64).contains(&i.cy);
        if !fine {
            return Err(format!(
                "camera calibration {shown}: {}x{} px, fx {} fy {} cx {} cy {}: expected 16 to 8192 px, focal lengths above 1 px and the principal point inside the image",
                i.width, i.height, i.fx, i.fy, i.cx, i.cy
            ));
        }
        // A focal length of a few pixels is a typo, not a lens: it spreads the
        // frame over a hemisphere.
        for (axis, f, pixels) in [("fx", i.fx, i.width), ("fy", i.fy, i.height)] {
            let view = 2.0 * (pixels as f64 / (2.0 * f)).atan().to_degrees();
            if view > MAX_FIELD_OF_VIEW {
                let least = pixels as f64 / (2.0 * (MAX_FIELD_OF_VIEW / 2.0).to_radians().tan());
                return Err(format!(
                    "camera calibration {shown}: {axis} {f} px gives a field of view of {view:.1} deg across {pixels} px: expected at most {MAX_FIELD_OF_VIEW} deg ({axis} at least {least:.1} px)"
                ));
            }
        }
        if let Some(h) = &c.hand_eye {
            h.check()
                .map_err(|e| format!("camera calibration {shown}: {e}"))?;
        }
        Ok(c)
    }

    /// Where the camera is for a tool pose.
    pub fn camera(&self, tool: &Pose) -> Camera {
        let hand_eye = self.hand_eye.unwrap_or(HandEye::IDENTITY).pose();
        Camera {
            intrinsics: self.intrinsics,
            base_from_camera: tool.isometry() * hand_eye.isometry(),
        }
    }
}

/// A posed pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub intrinsics: Intrinsics,
    /// The optical frame in the robot's base frame.
    pub base_from_camera: Isometry3<f64>,
}

impl Camera {
    /// The pixel (x right, y down, continuous: the centre of pixel (0, 0) is
    /// (0.5, 0.5)) where a base-frame point appears, if in front of the lens.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        let c = self
            .base_from_camera
            .inverse_transform_point(&Point3::from(p));
        if c.z <= 1e-9 {
            return None;
        }
        let i = &self.intrinsics;
        Some([i.fx * c.x / c.z + i.cx, i.fy * c.y / c.z + i.cy])
    }

    /// The camera's centre and the direction of the ray through a pixel, in the base frame.
    pub fn ray(&self, pixel: [f64; 2]) -> ([f64; 3], [f64; 3]) {
        let i = &self.intrinsics;
        let d = Vector3::new((pixel[0] - i.cx) / i.fx, (pixel[1] - i.cy) / i.fy, 1.0);
        let d = self.base_from_camera.rotation * d;
        let o = self.base_from_camera.translation.vector;
        ([o.x, o.y, o.z], [d.x, d.y, d.z])
    }

    /// Where the ray through a pixel meets the plane z = `height`, if it does in front of the lens.
    pub fn back_project(&self, pixel: [f64; 2], height: f64) -> Option<[f64; 3]> {
        let (o, d) = self.ray(pixel);
        let t = (height - o[2]) / d[2];
        if !t.is_finite() || t <= 0.0 {
            return None;
        }
        Some([o[0] + t * d[0], o[1] + t * d[1], height])
    }
}

/// A plane z = `height` as the camera sees it, for many points: the
/// camera's rotation as a matrix, worked out once (the rim search's 54,000
/// points, a region's every pixel). The same pixels and points as
/// `Camera::project` and `Camera::back_project` to about 1e-13: the
/// quaternion rotates in another order of operations.
pub struct PlaneView {
    /// The base-to-camera rotation's rows, and the camera's centre.
    pub(crate) rows: [[f64; 3]; 3],
    pub(crate) eye: [f64; 3],
    pub(crate) height: f64,
    pub(crate) intrinsics: Intrinsics,
}

impl PlaneView {
    pub fn new(camera: &Camera, height: f64) -> PlaneView {
        let m = camera.base_from_camera.rotation.to_rotation_matrix();
        let t = camera.base_from_camera.translation.vector;
        PlaneView {
            // The inverse rotation: the transpose, so the matrix's columns.
            rows: std::array::from_fn(|r| std::array::from_fn(|c| m.matrix()[(c, r)])),
            eye: [t.x, t.y, t.z],
            height,
            intrinsics: camera.intrinsics,
        }
    }

    /// The pixel where the plane's point `p` appears, if in front of the lens.
    pub fn project(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let d = [
            p[0] - self.eye[0],
            p[1] - self.eye[1],
            self.height - self.eye[2],
        ];
        let c = self.rows.map(|r| r[0] * d[0] + r[1] * d[1] + r[2] * d[2]);
        if c[2] <= 1e-9 {
            return None;
        }
        let i = &self.intrinsics;
        Some([i.fx * c[0] / c[2] + i.cx, i.fy * c[1] / c[2] + i.cy])
    }

    /// The direction of the ray through a pixel, in the base frame.
    pub fn ray(&self, pixel: [f64; 2]) -> [f64; 3] {
        let i = &self.intrinsics;
        self.rotate([(pixel[0] - i.cx) / i.fx, (pixel[1] - i.cy) / i.fy, 1.0])
    }

    /// `ray` through the centre of each of `pixels` (column, row), in turn:
    /// each column's and row's division made once, not once a pixel (the
    /// same bits).
    pub fn rays<'a>(&'a self, pixels: &'a [(u32, u32)]) -> impl Iterator<Item = [f64; 3]> + 'a {
        let i = &self.intrinsics;
        let first = pixels.iter().map(|p| p.0).min().unwrap_or(0);
        let last = pixels.iter().map(|p| p.0).max().unwrap_or(0);
        let columns: Vec<f64> = (first..=last)
            .map(|u| (u as f64 + 0.5 - i.cx) / i.fx)
            .collect();
        let mut row = (u32::MAX, 0.0);
        pixels.iter().map(move |&(u, v)| {
            if row.0 != v {
                row = (v, (v as f64 + 0.5 - i.cy) / i.fy);
            }
            self.rotate([columns[(u - first) as usize], row.1, 1.0])
        })
    }

    /// A direction in the camera's frame, in the base frame.
    fn rotate(&self, x: [f64; 3]) -> [f64; 3] {
        let r = &self.rows;
        std::array::from_fn(|k| r[0][k] * x[0] + r[1][k] * x[1] + r[2][k] * x[2])
    }

    /// Where the ray from the eye along `d` meets the plane, if in front of the lens.
    pub fn meet(&self, d: [f64; 3]) -> Option<[f64; 2]> {
        let t = (self.height - self.eye[2]) / d[2];
        if !t.is_finite() || t <= 0.0 {
            return None;
        }
        Some([self.eye[0] + t * d[0], self.eye[1] + t * d[1]])
    }

    /// Where the ray through a pixel meets the plane.
    pub fn back_project(&self, pixel: [f64; 2]) -> Option<[f64; 2]> {
        self.meet(self.ray(pixel))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn looking_down(x: f64, y: f64, z: f64) -> Camera {
        Calibration {
            intrinsics: GEN3_640X480,
            hand_eye: None,
        }
        .camera(&Pose::parse(&format!("{x},{y},{z},180,0,90")).unwrap())
    }

    #[test]
    fn a_pixel_back_projects_as_worked_out_by_hand() {
        // Tool pointing down (theta_x 180) and turned 90 degrees about z: the
        // optical z axis is the base's -z, its x axis the base's y, its y axis the base's x.
        let cam = looking_down(0.4, 0.1, 0.6);
        let i = GEN3_640X480;
        // The principal point looks straight down.
        let p = cam.back_project([i.cx, i.cy], 0.0).unwrap();
        assert!(
            (p[0] - 0.4).abs() < 1e-12 && (p[1] - 0.1).abs() < 1e-12,
            "{p:?}"
        );
        // 100 px right of it, at 0.6 m depth: 0.6 * 100 / fx metres along the base's y.
        let p = cam.back_project([i.cx + 100.0, i.cy], 0.0).unwrap();
        assert!((p[1] - (0.1 + 0.6 * 100.0 / i.fx)).abs() < 1e-12, "{p:?}");
        assert!((p[0] - 0.4).abs() < 1e-12);
        // 50 px down, onto a cube top 0.057 m up: 0.543 * 50 / fy along the base's x.
        let p = cam.back_project([i.cx, i.cy + 50.0], 0.057).unwrap();
        assert!((p[0] - (0.4 + 0.543 * 50.0 / i.fy)).abs() < 1e-12, "{p:?}");
        assert_eq!(p[2], 0.057);
        // And back again.
        let q = cam.project(p).unwrap();
        assert!((q[0] - i.cx).abs() < 1e-9 && (q[1] - (i.cy + 50.0)).abs() < 1e-9);
        // Above the camera, or behind it: nothing.
        assert_eq!(cam.back_project([i.cx, i.cy], 0.7), None);
        assert_eq!(cam.project([0.4, 0.1, 0.9]), None);
    }

    #[test]
    fn the_hand_eye_offset_moves_the_camera_in_the_tool_frame() {
        let calib = Calibration::parse(
            "[intrinsics]\nwidth = 640\nheight = 480\nfx = 600\nfy = 600\ncx = 320\ncy = 240\n[hand_eye]\ntranslation = [0.0, 0.05, 0.0]\nrotation = [0.0, 0.0, 0.0]\n",
            "c.toml",
        )
        .unwrap();
        // Tool at (0.4, 0, 0.5) pointing down: the tool's y axis is the base's -y.
        let cam = calib.camera(&Pose::parse("0.4,0,0.5,180,0,0").unwrap());
        let p = cam.back_project([320.0, 240.0], 0.0).unwrap();
        assert!(
            (p[0] - 0.4).abs() < 1e-12 && (p[1] + 0.05).abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn a_pose_is_rz_ry_rx_and_comes_back_from_its_isometry() {
        use nalgebra::Rotation3;
        let pose = Pose::parse("0.4,-0.1,0.6,170,-20,95").unwrap();
        let [rx, ry, rz] = pose.rotation.map(f64::to_radians);
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), rz)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), ry)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), rx);
        let iso = pose.isometry();
        assert!((iso.rotation.to_rotation_matrix().matrix() - r.matrix()).norm() < 1e-12);
        let back = Pose::from_isometry(&iso);
        for k in 0..3 {
            assert!((back.translation[k] - pose.translation[k]).abs() < 1e-12);
            assert!(
                (back.rotation[k] - pose.rotation[k]).abs() < 1e-9,
                "{back:?}"
            );
        }
    }

    #[test]
    fn bad_poses_and_calibrations_say_what_was_expected() {
        assert!(Pose::parse("1,2,3").unwrap_err().contains("six"));
        assert!(Pose::parse("1,2,3,4,5,nan").unwrap_err().contains("finite"));
        assert!(Pose::parse("100,0,0,0,0,0").unwrap_err().contains("metres"));
        let e = Calibration::parse(
            "[intrinsics]\nwidth = 640\nheight = 480\nfx = 0\nfy = 600\ncx = 320\ncy = 240\n",
            "c.toml",
        )
        .unwrap_err();
        assert!(e.contains("c.toml") && e.contains("focal"), "{e}");
        let e = Calibration::parse(
            "[intrinsics]\nwidth = 640\nheight = 480\nfx = 600\nfy = 1.2\ncx = 320\ncy = 240\n",
            "c.toml",
        )
        .unwrap_err();
        assert!(
            e.contains("c.toml: fy 1.2 px gives a field of view of 179.4 deg across 480 px")
                && e.contains("fy at least 42.3 px"),
            "{e}"
        );
        let e = Calibration::parse("[intrinsics]\nwidth = 640\n", "c.toml").unwrap_err();
        assert!(e.contains("c.toml") && e.contains("height"), "{e}");
        let e = Calibration::load("/nonexistent/c.toml").unwrap_err();
        assert!(e.contains("gen3-640x480"), "{e}");
        assert_eq!(
            Calibration::load("gen3-1280x720").unwrap().intrinsics,
            GEN3_1280X720
        );
    }
}

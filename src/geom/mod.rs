//! Plain geometric values the arm, the detector and the stacking task share:
//! the tool's pose, the stacking scene on the table and the time law of a path.
//! May import `util`; never `rl`, the arm, the detector, the stacking task or anything above them.
//!
//! Poses are Kortex's Cartesian poses: x, y, z in metres in the base frame and
//! theta_x, theta_y, theta_z in degrees, read as rotations about the fixed base
//! axes x, then y, then z: R = Rz(theta_z) Ry(theta_y) Rx(theta_x).

pub mod retime;
pub mod scene;

use crate::util::excerpt;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A pose as Kortex gives it: metres and degrees (the module's convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub translation: [f64; 3],
    pub rotation: [f64; 3],
}

/// "x 0.3000 y 0.0000 z 0.4000 m, theta 180.00 0.00 90.00 deg".
impl std::fmt::Display for Pose {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [x, y, z] = self.translation;
        let [a, b, c] = self.rotation;
        write!(
            f,
            "x {x:.4} y {y:.4} z {z:.4} m, theta {a:.2} {b:.2} {c:.2} deg"
        )
    }
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        translation: [0.0; 3],
        rotation: [0.0; 3],
    };

    /// Parses "x,y,z,theta_x,theta_y,theta_z".
    pub fn parse(text: &str) -> Result<Pose, String> {
        let shown = excerpt::cut(text, excerpt::MAX_CHARS);
        let values: Vec<f64> = text
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("pose {shown:?}: expected six numbers x,y,z,theta_x,theta_y,theta_z (m, degrees)"))?;
        Pose::from_values(&values).map_err(|e| format!("pose {shown:?}: {e}"))
    }

    /// x, y, z, theta_x, theta_y, theta_z (m, degrees), checked.
    pub fn from_values(values: &[f64]) -> Result<Pose, String> {
        if values.len() != 6 || values.iter().any(|v| !v.is_finite()) {
            return Err(
                "expected six finite numbers x,y,z,theta_x,theta_y,theta_z (m, degrees)".into(),
            );
        }
        if values[..3].iter().any(|v| v.abs() > 10.0) {
            return Err("a position beyond 10 m, expected metres".into());
        }
        Ok(Pose {
            translation: [values[0], values[1], values[2]],
            rotation: [values[3], values[4], values[5]],
        })
    }

    /// The pose of a rigid transform, its angles in -180..180 degrees.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Pose {
        let (rx, ry, rz) = iso.rotation.euler_angles();
        let t = iso.translation.vector;
        Pose {
            translation: [t.x, t.y, t.z],
            rotation: [rx, ry, rz].map(f64::to_degrees),
        }
    }

    pub fn isometry(&self) -> Isometry3<f64> {
        let [rx, ry, rz] = self.rotation.map(f64::to_radians);
        // nalgebra's roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll), Kortex's order.
        Isometry3::from_parts(
            Translation3::from(Vector3::from(self.translation)),
            UnitQuaternion::from_euler_angles(rx, ry, rz),
        )
    }
}

/// Euclidean distance between two points.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

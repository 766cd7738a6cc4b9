//! Frames as the console and the browser take them: one file detected into a
//! `Frame` (its findings, its scene, the frame with the outlines drawn), and a
//! folder watched for new frames, so any capture tool can feed the console
//! (docs/detect.md).

use super::camera::Calibration;
use super::{load_image, overlay, DetectError, Detections, Detector, Finding, Status};
use crate::arm::poses::{PoseAt, PoseLog};
use crate::geom::scene::StackScene;
use crate::geom::Pose;
use std::path::{Path, PathBuf};

/// How frames are read: the camera, where the tool was, the thresholds, and
/// GOAL (which the camera does not see).
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// None: the Gen3's calibration of the frame's size.
    pub calibration: Option<Calibration>,
    pub pose: ToolPose,
    /// The thresholds, and the buffers kept from frame to frame.
    pub detector: Detector,
    pub goal: [f64; 3],
}

/// Where the tool was when a frame was taken.
#[derive(Debug, Clone, PartialEq)]
pub enum ToolPose {
    /// As given (`--pose`): the same for every frame.
    Fixed(Pose),
    /// As the arm's link measured it at the frame's modification time.
    Measured(PoseLog),
}

impl Setup {
    /// The tool's pose when the frame at `path` was taken.
    pub fn pose_of(&self, path: &Path) -> PoseAt {
        match &self.pose {
            ToolPose::Fixed(pose) => PoseAt::Known(*pose),
            ToolPose::Measured(log) => match std::fs::metadata(path).and_then(|m| m.modified()) {
                Ok(taken) => log.at(taken, std::time::SystemTime::now()),
                Err(e) => PoseAt::Unknown(format!("{}: no time of capture: {e}", path.display())),
            },
        }
    }

    /// The findings in one image file taken with the tool at `pose`.
    pub fn detect_file(
        &self,
        path: &Path,
        pose: &Pose,
    ) -> Result<(image::RgbImage, Detections), DetectError> {
        let image = load_image(path)?;
        let shown = path.display().to_string();
        let calibration = match self.calibration {
            Some(c) => c,
            None => {
                let (width, height) = image.dimensions();
                Calibration::gen3_of_size(width, height).ok_or(DetectError::NoCalibration {
                    path: shown.clone(),
                    width,
                    height,
                })?
            }
        };
        let found = self
            .detector
            .detect(&image, &calibration.camera(pose), &shown)?;
        Ok((image, found))
    }

    /// One file as the views show it; an unreadable one, or one taken where
    /// the tool's pose is not known, is a frame with its error. None while
    /// the pose at its time is not measured yet: ask again shortly.
    pub fn frame(&self, path: &Path) -> Option<Frame> {
        let pose = match self.pose_of(path) {
            PoseAt::Known(pose) => pose,
            PoseAt::NotYet => return None,
            PoseAt::Unknown(why) => return Some(Frame::failed(path, why)),
        };
        Some(match self.detect_file(path, &pose) {
            Ok((image, found)) => Frame {
                scene: found.scene(self.goal, self.detector.preset()),
                overlay: overlay::jpeg(&overlay::draw(&image, &found), 80),
                width: found.width,
                height: found.height,
                findings: found.findings,
                source: path.display().to_string(),
                pose: Some(pose),
            },
            Err(e) => Frame::failed(path, e.to_string()),
        })
    }
}

/// One detected frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The file.
    pub source: String,
    pub width: u32,
    pub height: u32,
    /// None when the file could not be read.
    pub findings: Vec<Finding>,
    /// The scene, or why there is none (an object missing or ambiguous, the file unreadable).
    pub scene: Result<StackScene, String>,
    /// The frame with the outlines drawn (JPEG); empty when unreadable.
    pub overlay: Vec<u8>,
    /// The tool's pose it was detected at; None when it was not detected.
    pub pose: Option<Pose>,
}

impl Frame {
    /// A file that could not be read or detected, with why.
    pub fn failed(path: &Path, why: String) -> Frame {
        Frame {
            source: path.display().to_string(),
            width: 0,
            height: 0,
            findings: Vec::new(),
            scene: Err(why),
            overlay: Vec::new(),
            pose: None,
        }
    }

    /// The doubtful objects, named.
    pub fn doubtful(&self) -> Vec<String> {
        self.findings
            .iter()
            .filter(|f| f.status == Status::Doubtful)
            .map(|f| super::object_name(f.object))
            .collect()
    }
}

/// Image files in a folder, newest by name (capture tools number their frames).
fn frames(dir: &Path) -> std::io::Result<Vec<(PathBuf, u64)>> {
    let mut found: Vec<(PathBuf, u64)> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.path()
                .extension()
                .and_then(|x| x.to_str())
                .is_some_and(|x| ["png", "jpg", "jpeg"].contains(&x.to_ascii_lowercase().as_str()))
        })
        .filter_map(|e| Some((e.path(), e.metadata().ok()?.len())))
        .collect();
    found.sort();
    Ok(found)
}

/// A folder watched by polling: each `poll` says whether a new frame is ready.
/// The newest file (by name) is taken once its size has not changed since the
/// last poll (a capture tool may still be writing it); older ones are skipped.
#[derive(Debug)]
pub struct Watcher {
    dir: PathBuf,
    /// The newest file seen and its size at that poll.
    pending: Option<(PathBuf, u64)>,
    last: Option<PathBuf>,
}

impl Watcher {
    pub fn new(dir: &Path) -> Result<Watcher, String> {
        frames(dir).map_err(|e| {
            format!(
                "--detect {}: {e}: expected a folder of PNG or JPEG frames",
                dir.display()
            )
        })?;
        Ok(Watcher {
            dir: dir.to_path_buf(),
            pending: None,
            last: None,
        })
    }

    /// The newest frame if it is new and complete.
    pub fn poll(&mut self) -> Option<PathBuf> {
        let newest = frames(&self.dir).ok()?.pop()?;
        if self.last.as_ref() == Some(&newest.0) {
            return None;
        }
        if self.pending.as_ref() == Some(&newest) && newest.1 > 0 {
            self.pending = None;
            self.last = Some(newest.0.clone());
            return Some(newest.0);
        }
        self.pending = Some(newest);
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::preset::DetectPreset;
    use crate::detect::render;

    #[test]
    fn the_newest_complete_frame_is_taken_once() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = Watcher::new(dir.path()).unwrap();
        assert_eq!(w.poll(), None);
        std::fs::write(dir.path().join("00001.png"), b"one").unwrap();
        std::fs::write(dir.path().join("notes.txt"), b"not a frame").unwrap();
        // Seen once: it may still be growing.
        assert_eq!(w.poll(), None);
        assert_eq!(w.poll(), Some(dir.path().join("00001.png")));
        assert_eq!(w.poll(), None);
        // Two new ones at once: only the newest; one that grows waits.
        std::fs::write(dir.path().join("00002.png"), b"two").unwrap();
        std::fs::write(dir.path().join("00003.png"), b"thr").unwrap();
        assert_eq!(w.poll(), None);
        std::fs::write(dir.path().join("00003.png"), b"three").unwrap();
        assert_eq!(w.poll(), None);
        assert_eq!(w.poll(), Some(dir.path().join("00003.png")));
        assert_eq!(w.poll(), None);
        assert!(Watcher::new(&dir.path().join("absent"))
            .unwrap_err()
            .contains("absent"));
    }

    #[test]
    fn a_frame_carries_its_findings_scene_and_overlay_or_its_error() {
        let dir = tempfile::tempdir().unwrap();
        let r = render::random(6);
        let path = dir.path().join("f.png");
        r.image.save(&path).unwrap();
        let setup = Setup {
            calibration: None,
            pose: ToolPose::Fixed(r.pose),
            detector: Detector::new(DetectPreset::default()),
            goal: [0.3, 0.35, 0.0],
        };
        let frame = setup.frame(&path).unwrap();
        assert_eq!(frame.pose, Some(r.pose));
        assert_eq!(frame.findings.len(), 4);
        assert!(frame.scene.is_ok(), "{:?}", frame.scene);
        assert!(frame.overlay.starts_with(&[0xff, 0xd8]), "a JPEG");
        std::fs::write(&path, b"\x89PNG\r\n\x1a\n").unwrap();
        let frame = setup.frame(&path).unwrap();
        assert!(frame.findings.is_empty() && frame.overlay.is_empty());
        assert!(frame.scene.unwrap_err().contains("f.png"));
    }
}

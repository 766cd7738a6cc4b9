//! The scene from the gripper camera: the camera model, the detector, its calibration and the test-image renderer.
//! May import `arm`, `geom`, `stack` and `util`; never the host or a view.
//!
//! The scene from the gripper camera (section VII-A): the red, orange and blue
//! cube tops and the cup found by colour in one image, back-projected onto
//! their known heights, each with a confidence and its pixel footprint. What
//! it finds is a `StackScene` like the scene file's and the generator's, and
//! so proposals the operator confirms; a missing, doubtful or ambiguous object
//! says so, and why, and is never filled in.
//!
//! Per frame:
//! - the white balance: the gains per channel that bring the frame's dominant
//!   colour, the table, to the preset's table colour, taken out of every pixel;
//! - every pixel's HSV against the preset's colour ranges;
//! - highlights: a bright region of no cube's colour (a glossy top reflecting
//!   the lamp is white, or shifted in hue) that borders mostly one cube's
//!   colour joins that cube's footprint, and is not used to classify it; one
//!   that borders none (the sheen whitens the whole top) is the cube whose
//!   hue its mean colour has, its clipped channels raised as little as that
//!   needs (a sheen adds white, which keeps the hue until a channel clips);
//! - the fringe: the cup's pixels next to a cube's (the grey ring blur and
//!   JPEG leave round it) are dropped;
//! - connected components per colour, then
//! - a cube: a square on the plane z = edge fitted to the blob's outline
//!   back-projected there, where the outline is the top's (it reaches past
//!   the camera's nadir; the sides lie nearer it); the fit's error is a
//!   misfit. The square's edges with a side beyond cut the sides off; the
//!   centroid of the rest is the centre, the square's yaw and side the yaw
//!   and the size;
//! - the cup: a circle of its radius on the rim's plane z = height fitted to
//!   the region's outline back-projected there, where the outline is the
//!   rim's (it reaches past the camera's nadir; the wall below it projects
//!   nearer); the fit's error is a misfit, and its width and length along the
//!   view are checked against the rim's.

pub mod calibrate;
pub mod camera;
pub mod colours;
pub mod field;
mod label;
pub mod measure;
pub mod overlay;
mod palette;
pub mod preset;
pub mod render;
mod rim;
pub mod table;
pub mod watch;

use crate::geom::scene::{Colour, Cube, Cup, StackScene, COLOURS};
use crate::stack::proposal::Object;
use camera::{Camera, PlaneView};
#[cfg(test)]
use image::GrayImage;
use image::RgbImage;
use label::Connectivity;
use preset::{DetectPreset, TableClass};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One candidate for an object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// A cube's top-face centre or the cup's base centre, in the base frame (m).
    pub position: [f64; 3],
    /// A cube's rotation about z, in -45..45 degrees (rad; a cube looks the
    /// same every quarter turn); none for the cup.
    pub yaw: Option<f64>,
    /// 0..1: how well its measured size matches the object's, lower when the
    /// frame's edge cuts it.
    pub confidence: f64,
    /// The measured size (m): the side of a cube's fitted square twice, or the
    /// rim's diameter twice.
    pub size: [f64; 2],
    /// Pixels of its colour region.
    pub pixels: usize,
    /// The fitted top or rim, in image pixels (x right, y down).
    pub outline: Vec<[f64; 2]>,
    /// What lowered the confidence: the size's or the outline's misfit, the
    /// frame's edge.
    pub doubts: Vec<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Found,
    /// One candidate, of low confidence.
    Doubtful,
    /// Two or more candidates: none is taken.
    Ambiguous,
    Missing,
}

/// What the detector says about one object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    pub object: Object,
    pub status: Status,
    /// Best first; none when missing.
    pub candidates: Vec<Detection>,
    /// Why it is missing: no region of its colour, or why none was it.
    pub why: Option<String>,
}

impl Finding {
    /// The detection a scene is made from: found or doubtful.
    pub fn taken(&self) -> Option<&Detection> {
        match self.status {
            Status::Found | Status::Doubtful => self.candidates.first(),
            Status::Ambiguous | Status::Missing => None,
        }
    }

    pub fn describe(&self) -> String {
        let name = object_name(self.object);
        let at = |d: &Detection| {
            format!(
                "({:.3}, {:.3}, {:.3}) m{}, confidence {:.2}",
                d.position[0],
                d.position[1],
                d.position[2],
                d.yaw.map_or(String::new(), |y| format!(
                    ", yaw {:.1} deg",
                    y.to_degrees()
                )),
                d.confidence
            )
        };
        match self.status {
            Status::Found => format!("{name}: {}", at(&self.candidates[0])),
            Status::Doubtful => format!(
                "{name}: DOUBTFUL {} ({})",
                at(&self.candidates[0]),
                self.candidates[0].doubts.join("; ")
            ),
            Status::Ambiguous => format!(
                "{name}: AMBIGUOUS, {} candidates: {}",
                self.candidates.len(),
                self.candidates
                    .iter()
                    .map(at)
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
            Status::Missing => format!(
                "{name}: MISSING ({})",
                self.why.as_deref().unwrap_or("no region of its colour")
            ),
        }
    }
}

pub fn object_name(object: Object) -> String {
    match object {
        Object::Cube(c) => format!("{} cube", c.name()),
        Object::Cup => "cup".into(),
        Object::Goal => "GOAL".into(),
    }
}

/// One frame's findings: the red, orange and blue cubes, then the cup.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detections {
    pub width: u32,
    pub height: u32,
    pub findings: Vec<Finding>,
}

#[derive(Debug, thiserror::Error)]
pub enum DetectError {
    #[error("cannot read image {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("image {path}: {message}")]
    Decode { path: String, message: String },
    #[error("image {path} is {width}x{height} px: expected a camera calibration for it (--camera CALIB.toml; the Gen3 defaults are for 640x480 and 1280x720)")]
    NoCalibration {
        path: String,
        width: u32,
        height: u32,
    },
    #[error("image {path} is {width}x{height} px, the camera calibration {expected_width}x{expected_height}: expected the calibration of this resolution (--camera)")]
    Size {
        path: String,
        width: u32,
        height: u32,
        expected_width: u32,
        expected_height: u32,
    },
}

/// The largest image file read.
const MAX_IMAGE_BYTES: u64 = 64 << 20;

/// A PNG or JPEG file as RGB, its format told by its content.
pub fn load_image(path: &Path) -> Result<RgbImage, DetectError> {
    let shown = path.display().to_string();
    let bytes = crate::util::fsutil::read_capped(path, MAX_IMAGE_BYTES).map_err(|cause| {
        DetectError::Read {
            path: shown.clone(),
            cause,
        }
    })?;
    decode_image(&bytes, &shown)
}

pub fn decode_image(bytes: &[u8], shown: &str) -> Result<RgbImage, DetectError> {
    let fail = |message: String| DetectError::Decode {
        path: shown.to_string(),
        message,
    };
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| fail(e.to_string()))?;
    match reader.format() {
        Some(image::ImageFormat::Png | image::ImageFormat::Jpeg) => {}
        _ => return Err(fail("not a PNG or JPEG file".into())),
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(8192);
    limits.max_image_height = Some(8192);
    reader.limits(limits);
    let image = reader.decode().map_err(|e| {
        fail(format!(
            "cannot decode it ({e}): a corrupt or truncated file?"
        ))
    })?;
    Ok(image.to_rgb8())
}

/// The detector of one preset, kept between frames: the colours' classes
/// looked up so far and the frame-sized buffers, cleared by the pixels each
/// frame used rather than made anew (issue 38, item 5). Every caller that
/// detects more than one frame keeps one; `detect` makes one for a frame.
pub struct Detector {
    preset: DetectPreset,
    /// Locked for a frame: a `Detector` may be shared by threads.
    scratch: std::sync::Mutex<Scratch>,
}

/// Where one frame's time went (`Detector::detect_timed`; `bench --detect`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stages {
    /// The table's model, the white point and the pixels it leaves.
    pub table_model: std::time::Duration,
    /// Those pixels' classes, the highlights joined, the fringe dropped.
    pub classes: std::time::Duration,
    /// The connected regions.
    pub blobs: std::time::Duration,
    pub cube_fits: std::time::Duration,
    /// The cup's fit, its rim search included.
    pub cup_fit: std::time::Duration,
    pub rim_search: std::time::Duration,
}

impl Detector {
    pub fn new(preset: DetectPreset) -> Detector {
        let scratch = Scratch::new(&preset);
        Detector {
            preset,
            scratch: std::sync::Mutex::new(scratch),
        }
    }

    pub fn preset(&self) -> &DetectPreset {
        &self.preset
    }

    /// The findings of one frame taken by `camera`.
    pub fn detect(
        &self,
        image: &RgbImage,
        camera: &Camera,
        shown: &str,
    ) -> Result<Detections, DetectError> {
        self.detect_timed(image, camera, shown)
            .map(|(found, _)| found)
    }

    /// The same, and how long each stage took.
    pub fn detect_timed(
        &self,
        image: &RgbImage,
        camera: &Camera,
        shown: &str,
    ) -> Result<(Detections, Stages), DetectError> {
        let (width, height) = image.dimensions();
        let i = &camera.intrinsics;
        if (width, height) != (i.width, i.height) {
            return Err(DetectError::Size {
                path: shown.to_string(),
                width,
                height,
                expected_width: i.width,
                expected_height: i.height,
            });
        }
        let preset = &self.preset;
        // A frame that panicked mid-way left buffers `Scratch::start` clears.
        let mut scratch = self.scratch.lock().unwrap_or_else(|e| e.into_inner());
        let scratch = &mut *scratch;
        let mut stages = Stages::default();
        let mut clock = std::time::Instant::now();
        let mut lap = |stage: &mut std::time::Duration| {
            let now = std::time::Instant::now();
            *stage = now - clock;
            clock = now;
        };
        let (model, gains) = scratch.sort_out(image, preset);
        lap(&mut stages.table_model);
        scratch.classify(image, model, gains);
        absorb_highlights(scratch, image, gains, preset);
        drop_fringe(scratch, width as usize, height as usize);
        lap(&mut stages.classes);
        let blobs = blobs(
            scratch,
            width as usize,
            height as usize,
            preset.fit.min_pixels,
        );
        lap(&mut stages.blobs);
        let mut findings = Vec::with_capacity(4);
        for (k, &colour) in COLOURS.iter().enumerate() {
            let fits = blobs
                .iter()
                .filter(|b| b.class == k as u8 + 1)
                .map(|b| fit_cube(b, camera, preset, colour))
                .collect();
            findings.push(finding(Object::Cube(colour), fits, preset));
        }
        lap(&mut stages.cube_fits);
        let mut rim_search = std::time::Duration::ZERO;
        let fits = blobs
            .iter()
            .filter(|b| b.class == 4)
            .map(|b| fit_cup(image, b, camera, preset, &mut rim_search))
            .collect();
        findings.push(finding(Object::Cup, fits, preset));
        lap(&mut stages.cup_fit);
        stages.rim_search = rim_search;
        let found = Detections {
            width,
            height,
            findings,
        };
        Ok((found, stages))
    }
}

impl Clone for Detector {
    /// The same preset, with buffers of its own.
    fn clone(&self) -> Detector {
        Detector::new(self.preset.clone())
    }
}

impl PartialEq for Detector {
    fn eq(&self, other: &Detector) -> bool {
        self.preset == other.preset
    }
}

impl std::fmt::Debug for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Detector")
            .field("preset", &self.preset)
            .finish_non_exhaustive()
    }
}

/// The findings of one frame taken by `camera`, with a detector made for it
/// (more frames: keep a `Detector`).
pub fn detect(
    image: &RgbImage,
    camera: &Camera,
    preset: &DetectPreset,
    shown: &str,
) -> Result<Detections, DetectError> {
    Detector::new(preset.clone()).detect(image, camera, shown)
}

/// A frame's buffers, kept by its `Detector`. The frame-sized ones are zero
/// but at the pixels of `open`, and `start` clears those before a frame.
struct Scratch {
    palette: palette::Palette,
    /// The table model's sample and test, made anew for each frame in the same place.
    sample: table::Sample,
    explained: table::Explained,
    width: usize,
    height: usize,
    /// The pixels the table's model does not explain, in raster order: the
    /// only ones that can be an object's.
    open: Vec<u32>,
    /// Each pixel's class: 0 none, 1..=3 the cubes in COLOURS' order, 4 the cup.
    classes: Vec<u8>,
    /// 1 where a pixel is bright and of no cube's colour (a highlight, or
    /// the cup), and those pixels in raster order.
    bright: Vec<u8>,
    bright_pixels: Vec<u32>,
    /// `drop_fringe`'s: a bit a place of the frame with a margin of
    /// `FRINGE` all round, set where a cube's pixel lies within `FRINGE`
    /// along the row.
    near_cube: Vec<u64>,
    labels: label::Labels,
}

impl Scratch {
    fn new(preset: &DetectPreset) -> Scratch {
        Scratch {
            palette: palette::Palette::new(preset),
            sample: table::Sample::default(),
            explained: table::Explained::default(),
            width: 0,
            height: 0,
            open: Vec::new(),
            classes: Vec::new(),
            bright: Vec::new(),
            bright_pixels: Vec::new(),
            near_cube: Vec::new(),
            labels: label::Labels::default(),
        }
    }

    /// Clear for a frame of this size.
    fn start(&mut self, width: usize, height: usize) {
        if (width, height) != (self.width, self.height) {
            (self.width, self.height) = (width, height);
            self.classes = vec![0; width * height];
            self.bright = vec![0; width * height];
            self.labels = label::Labels::default();
        } else {
            for &k in &self.open {
                self.classes[k as usize] = 0;
                self.bright[k as usize] = 0;
            }
            self.labels.clear(&self.open);
        }
        self.open.clear();
        self.bright_pixels.clear();
    }

    /// The frame's table model, the pixels it leaves (`open`) and the white
    /// balance: the light from the white cup among those, or the preset's
    /// table colour when the frame shows no such white.
    fn sort_out(
        &mut self,
        image: &RgbImage,
        preset: &DetectPreset,
    ) -> (Option<table::TableModel>, [f32; 3]) {
        let (width, height) = image.dimensions();
        self.start(width as usize, height as usize);
        let model = table::TableModel::estimate(image, &mut self.sample);
        let raw = image.as_raw();
        // What the table explains is no object's.
        match &model {
            Some(m) => {
                m.explained(&mut self.explained);
                self.explained.unexplained(raw, &mut self.open)
            }
            None => self.open.extend(0..width * height),
        }
        let gains = model
            .and_then(|m| m.white_point(raw, &self.open, &mut self.sample))
            .unwrap_or_else(|| white_balance(table_seen(image), &preset.table));
        (model, gains)
    }

    /// The classes of the `open` pixels, white balance taken out, against the
    /// preset's colours; which of them are bright of no cube's colour.
    fn classify(&mut self, image: &RgbImage, model: Option<table::TableModel>, gains: [f32; 3]) {
        // The table's brightness, white balance taken out (only asked when
        // there is no model: a model leaves no pixel of the table's colour).
        let table_value = match model {
            Some(_) => 0.0,
            None => {
                let seen = table_seen(image);
                (0..3)
                    .map(|c| seen[c] * gains[c] / 255.0)
                    .fold(0.0, f32::max)
            }
        };
        let raw = image.as_raw();
        // Slices, not the buffers: a store through a `Vec` makes the next
        // read of it reload its length.
        let Scratch {
            palette,
            open,
            classes,
            bright,
            bright_pixels,
            ..
        } = self;
        let (classes, bright) = (&mut classes[..], &mut bright[..]);
        // The white balance of each channel's 256 values, worked out once.
        let balanced: [[u8; 256]; 3] = std::array::from_fn(|c| {
            std::array::from_fn(|v| (v as f32 * gains[c]).min(255.0) as u8)
        });
        for pixels in open.chunks(palette::LANES) {
            let mut rgb = [[0u8; 3]; palette::LANES];
            for (to, &k) in rgb.iter_mut().zip(pixels) {
                let p = &raw[3 * k as usize..3 * k as usize + 3];
                *to = std::array::from_fn(|c| balanced[c][p[c] as usize]);
            }
            let entries = palette.entries(&rgb);
            for ((&k, rgb), entry) in pixels.iter().zip(rgb).zip(entries) {
                let class = entry & 7;
                let of_table = entry & palette::OF_TABLE != 0 && model.is_none();
                let value = rgb.into_iter().max().unwrap_or(0) as f32 / 255.0;
                // Bright pixels of no cube's colour nor the table's (of its
                // colour, but far brighter, is a cube's top whitened in part):
                // highlights, or the cup.
                let is_bright = !(1..=3).contains(&class)
                    && value >= MIN_HIGHLIGHT
                    && (!of_table || value >= TABLE_BRIGHTER * table_value);
                classes[k as usize] = class;
                if is_bright {
                    bright[k as usize] = 1;
                    bright_pixels.push(k);
                }
            }
        }
    }
}

/// Each pixel's class (0 none, 1..=3 the cubes in COLOURS' order, 4 the
/// cup): what the frame's table model does not explain, white balance taken
/// out, against the preset's colours; highlights joined to their cubes, the
/// fringe round a cube dropped.
#[cfg(test)]
pub(crate) fn classes_of(image: &RgbImage, preset: &DetectPreset) -> GrayImage {
    let (width, height) = image.dimensions();
    let mut s = Scratch::new(preset);
    let (model, gains) = s.sort_out(image, preset);
    s.classify(image, model, gains);
    absorb_highlights(&mut s, image, gains, preset);
    drop_fringe(&mut s, width as usize, height as usize);
    GrayImage::from_raw(width, height, s.classes).expect("a class per pixel")
}

/// A region's outline (image points) on the plane at `height`, and whether
/// each point lies on the frame's edge (where the edge, not the object, ends it).
fn hull_on_plane(image_hull: &[[f64; 2]], camera: &Camera, height: f64) -> Vec<([f64; 2], bool)> {
    let (w, h) = (
        camera.intrinsics.width as f64,
        camera.intrinsics.height as f64,
    );
    let cut = |p: [f64; 2]| p[0] < 1.0 || p[1] < 1.0 || p[0] > w - 1.0 || p[1] > h - 1.0;
    image_hull
        .iter()
        .filter_map(|&p| {
            camera
                .back_project(p, height)
                .map(|q| ([q[0], q[1]], cut(p)))
        })
        .collect()
}

/// The table as the frame shows it: each channel's median over the frame
/// (the table covers most of it).
pub fn table_seen(image: &RgbImage) -> [f32; 3] {
    let mut histograms = [[0u32; 256]; 3];
    for p in image.pixels() {
        for c in 0..3 {
            histograms[c][p.0[c] as usize] += 1;
        }
    }
    let half = image.pixels().len() as u32 / 2;
    histograms.map(|h| {
        let mut seen = 0;
        h.iter()
            .position(|&n| {
                seen += n;
                seen > half
            })
            .unwrap_or(0) as f32
            + 0.5
    })
}

/// The frame's white balance: per channel, the gain that brings the table as
/// the frame shows it (`table_seen`) to the table's colour, brightness kept
/// (the gains' chromaticity only).
pub fn white_balance(seen: [f32; 3], table: &TableClass) -> [f32; 3] {
    let (sum, truth) = (seen.iter().sum::<f32>(), table.colour.iter().sum::<f32>());
    // A frame far from any table (black, white, one colour) is left as it is.
    std::array::from_fn(|c| {
        let gain = (table.colour[c] / truth) / (seen[c] / sum);
        if (MIN_TABLE_GAIN..=1.0 / MIN_TABLE_GAIN).contains(&gain) {
            gain
        } else {
            1.0
        }
    })
}

/// No gain of the balance from the preset's table colour (`white_balance`)
/// is smaller than this, nor larger than its inverse; beyond, that channel
/// is left as it is. (The white point's gains have their own bound,
/// `table::MIN_WHITE_GAIN`.)
const MIN_TABLE_GAIN: f32 = 0.4;

/// A highlight is at least this bright (value)...
const MIN_HIGHLIGHT: f32 = 0.5;
/// ...and not the table's colour (`palette::TABLE_HUE` and
/// `palette::TABLE_SATURATION`) or, if it is, at least this many times as
/// bright as the table (wood's grain is within a third of its median).
const TABLE_BRIGHTER: f32 = 1.5;

/// A highlight has at least this many pixels (fewer are a fringe's sliver,
/// and would stretch the top's rectangle).
const MIN_HIGHLIGHT_PIXELS: u32 = 20;

/// A highlight joins a cube when at least this share of its border is the
/// cube's colour.
const HIGHLIGHT_BORDER: f64 = 0.15;
/// ...and less than this share the cup's: the cup's rim is bright too, and
/// ringed by its wall; a highlight's ring blurred into the table is grey, of
/// the cup's colour, in part.
const CUP_BORDER: f64 = 0.5;

/// Blur and JPEG leave a grey ring round a cube, of the cup's colour: the
/// cup's pixels within this many of a cube's are not the cup's.
const FRINGE: usize = 2;

fn drop_fringe(s: &mut Scratch, width: usize, height: usize) {
    let Scratch {
        open,
        classes,
        near_cube,
        ..
    } = s;
    let classes = &mut classes[..];
    let is_cube = |c: u8| (1..=3).contains(&c);
    // Along each row, where a cube's pixel lies within `FRINGE`; then down
    // each column, whether such a place does: the square about each pixel
    // in two passes of five, on a frame with a margin of `FRINGE` (so no
    // square is cut), a bit a place.
    let words = (width + 2 * FRINGE).div_ceil(64);
    near_cube.clear();
    near_cube.resize((height + 2 * FRINGE) * words, 0);
    let near_cube = &mut near_cube[..];
    for (k, x, y) in label::in_rows(open, width) {
        if is_cube(classes[k]) {
            let row = (y + FRINGE) * words;
            for at in x..=x + 2 * FRINGE {
                near_cube[row + at / 64] |= 1 << (at % 64);
            }
        }
    }
    for (k, x, y) in label::in_rows(open, width) {
        if classes[k] == 4 {
            let at = x + FRINGE;
            let column = |dy: usize| near_cube[(y + dy) * words + at / 64] >> (at % 64);
            if (0..=2 * FRINGE).fold(0, |any, dy| any | column(dy)) & 1 != 0 {
                classes[k] = 0;
            }
        }
    }
}

/// Regions of bright pixels that border mostly one cube's colour become
/// that cube's. One that borders none (a sheen over the whole top), or the
/// cup's colour as much (the grey fringe round a top, or the cup), becomes
/// the cube whose hue its mean colour reaches with the least light added to
/// its clipped channels (`highlight_hue`), when it has colour at all.
fn absorb_highlights(s: &mut Scratch, image: &RgbImage, gains: [f32; 3], preset: &DetectPreset) {
    let (width, height) = (s.width, s.height);
    let count = s
        .labels
        .label(&s.bright, width, &s.bright_pixels, Connectivity::Four);
    // Per region, its border's pixels by class, its size and its colour's sum.
    let mut border = vec![[0u32; 5]; count + 1];
    let mut size = vec![0u32; count + 1];
    let mut colour = vec![[0u64; 3]; count + 1];
    let raw = image.as_raw();
    let (labels, classes) = (s.labels.all(), &s.classes[..]);
    for (k, x, y) in label::in_rows(&s.bright_pixels, width) {
        let l = labels[k] as usize;
        size[l] += 1;
        for c in 0..3 {
            colour[l][c] += raw[3 * k + c] as u64;
        }
        let mut look = |n: usize| {
            if labels[n] as usize != l {
                border[l][classes[n].min(4) as usize] += 1;
            }
        };
        if x > 0 {
            look(k - 1);
        }
        if x + 1 < width {
            look(k + 1);
        }
        if y > 0 {
            look(k - width);
        }
        if y + 1 < height {
            look(k + width);
        }
    }
    let joins: Vec<Option<u8>> = (0..=count)
        .map(|l| {
            let b = &border[l];
            let total: u32 = b.iter().sum();
            if size[l] < MIN_HIGHLIGHT_PIXELS || total == 0 {
                return None;
            }
            let share = |k: usize| b[k] as f64 / total as f64;
            let cube = (1..=3).max_by_key(|&k| b[k]).expect("three cubes");
            if share(cube) >= HIGHLIGHT_BORDER && share(4) < CUP_BORDER {
                return Some(cube as u8);
            }
            // Ringed by the grey fringe blur leaves, or by the table: its own
            // colour tells.
            let mean = colour[l].map(|c| c as f32 / size[l] as f32);
            highlight_hue(mean, gains, preset).map(|k| k as u8 + 1)
        })
        .collect();
    for &k in &s.bright_pixels {
        if let Some(cube) = joins[s.labels.at(k as usize) as usize] {
            s.classes[k as usize] = cube;
        }
    }
    s.labels.clear(&s.bright_pixels);
}

/// A channel whose mean is at least this (of 255) was clipped: the light
/// there was at least as bright.
const CLIPPED: f32 = 240.0;
/// A highlight's colour is its cube's when its chroma (max - min, of 1) with
/// white balance taken out is at least this: less is white (the cup's rim,
/// the lamp itself).
const MIN_HIGHLIGHT_CHROMA: f32 = 0.12;
/// The most light a clipped channel is taken to have lost (of 255).
const MAX_CLIPPED: f32 = 320.0;

/// The cube (its index in COLOURS) whose hue range a highlight's mean colour
/// `seen` reaches, white balance taken out: a sheen adds the same white to
/// every channel, which leaves the hue as it was (and lowers the saturation),
/// until a channel clips; a clipped channel is only a lower bound, so it is
/// raised, in steps, as little as the hue needs. None when no cube's hue is
/// reached, or the colour is white.
fn highlight_hue(seen: [f32; 3], gains: [f32; 3], preset: &DetectPreset) -> Option<usize> {
    let balanced: [f32; 3] = std::array::from_fn(|c| seen[c] * gains[c] / 255.0);
    let clipped: Vec<usize> = (0..3).filter(|&c| seen[c] >= CLIPPED).collect();
    if clipped.len() == 3 {
        return None;
    }
    let steps = (MAX_CLIPPED / 8.0) as usize;
    let raises = |k: usize| -> [f32; 3] {
        let mut raised = balanced;
        let mut k = k;
        for &c in &clipped {
            raised[c] += (k % (steps + 1)) as f32 * 8.0 / 255.0;
            k /= steps + 1;
        }
        raised
    };
    let tries = (steps + 1).pow(clipped.len() as u32);
    let mut best: Option<(f32, usize)> = None;
    for k in 0..tries {
        let raised = raises(k);
        let added: f32 = (0..3).map(|c| raised[c] - balanced[c]).sum();
        if best.is_some_and(|(a, _)| a <= added) {
            continue;
        }
        let max = raised.iter().copied().fold(0.0, f32::max);
        let min = raised.iter().copied().fold(f32::MAX, f32::min);
        if max - min < MIN_HIGHLIGHT_CHROMA {
            continue;
        }
        let hue = preset::hue_of(raised);
        if let Some(cube) = COLOURS
            .iter()
            .position(|&c| preset::in_hue(preset.cubes.get(c).hue, hue))
        {
            best = Some((added, cube));
        }
    }
    best.map(|(_, cube)| cube)
}

/// A cube's region of less confidence is not a candidate (a second one
/// would make its object ambiguous). On the field's tuning seeds no cube
/// below it was within 5 mm; on the hard set a cube the frame's edge cuts
/// can be right at 0.25 (docs/detect.md).
const MIN_CONFIDENCE: f64 = 0.2;

/// The cup's: of its candidates below it on the field's tuning seeds, three
/// in four were a region that is not the cup (a whitened cube, the inside's
/// shade) whose rim the grain's edges seemed to follow.
const MIN_CUP_CONFIDENCE: f64 = 0.4;

/// Beside a candidate of `fit.doubtful_below` or more, a second one of less
/// than this confidence is not a candidate.
const BESIDE_A_FIT: f64 = 0.3;

/// A candidate's doubts as " (a, b)", or nothing when it has none.
fn in_brackets(doubts: &[String]) -> String {
    if doubts.is_empty() {
        String::new()
    } else {
        format!(" ({})", doubts.join(", "))
    }
}

/// The object's finding from its colour's regions: each a candidate or why not.
fn finding(object: Object, fits: Vec<Result<Detection, String>>, preset: &DetectPreset) -> Finding {
    let regions = fits.len();
    let least = match object {
        Object::Cup => MIN_CUP_CONFIDENCE,
        _ => MIN_CONFIDENCE,
    };
    let (mut candidates, mut rejected) = (Vec::new(), Vec::new());
    for fit in fits {
        match fit {
            // Nothing like the object (a white wall, a red box): not it.
            Ok(d) if d.confidence < least => rejected.push(format!(
                "confidence {:.2}, below {least}{}",
                d.confidence,
                in_brackets(&d.doubts)
            )),
            Ok(d) => candidates.push(d),
            Err(why) => rejected.push(why),
        }
    }
    candidates.sort_by(|a, b| b.confidence.total_cmp(&a.confidence));
    // Beside a candidate that fits, one whose shape and size hardly do is
    // not the object (a patch of table, a shadow's edge): said why, not taken.
    if candidates
        .first()
        .is_some_and(|d| d.confidence >= preset.fit.doubtful_below)
    {
        let mut kept = Vec::new();
        for (k, d) in candidates.into_iter().enumerate() {
            if k == 0 || d.confidence >= BESIDE_A_FIT {
                kept.push(d);
            } else {
                rejected.push(format!(
                    "confidence {:.2} beside one of {:.2}{}",
                    d.confidence,
                    kept[0].confidence,
                    in_brackets(&d.doubts)
                ));
            }
        }
        candidates = kept;
    }
    let why = match (regions, candidates.is_empty()) {
        (_, false) => None,
        (0, true) => Some(format!(
            "no region of its colour of {} px or more",
            preset.fit.min_pixels
        )),
        (n, true) => Some(format!(
            "{n} region{} of its colour, none it: {}",
            if n == 1 { "" } else { "s" },
            rejected.join("; ")
        )),
    };
    let status = match candidates.len() {
        0 => Status::Missing,
        1 if candidates[0].confidence < preset.fit.doubtful_below => Status::Doubtful,
        1 => Status::Found,
        _ => Status::Ambiguous,
    };
    Finding {
        object,
        status,
        candidates,
        why,
    }
}

/// A connected region of one class.
struct Blob {
    class: u8,
    pixels: Vec<(u32, u32)>,
    touches_border: bool,
}

/// The regions of at least `min_pixels`; one lying inside another's bounding
/// box of its class (the cup's bottom inside its rim) joins it.
fn blobs(s: &mut Scratch, width: usize, height: usize, min_pixels: usize) -> Vec<Blob> {
    let count = s
        .labels
        .label(&s.classes, width, &s.open, Connectivity::Eight);
    let labels = s.labels.all();
    let mut sizes = vec![0usize; count + 1];
    for &k in &s.open {
        sizes[labels[k as usize] as usize] += 1;
    }
    // Label -> index among the kept blobs.
    let mut index = vec![usize::MAX; count + 1];
    let mut kept: Vec<Blob> = Vec::new();
    for (k, x, y) in label::in_rows(&s.open, width) {
        let l = labels[k] as usize;
        if l == 0 || sizes[l] < min_pixels {
            continue;
        }
        let (x, y) = (x as u32, y as u32);
        if index[l] == usize::MAX {
            index[l] = kept.len();
            kept.push(Blob {
                class: s.classes[k],
                pixels: Vec::with_capacity(sizes[l]),
                touches_border: false,
            });
        }
        let b = &mut kept[index[l]];
        b.pixels.push((x, y));
        b.touches_border |= x == 0 || y == 0 || x as usize + 1 == width || y as usize + 1 == height;
    }
    s.labels.clear(&s.open);
    let bounds = |b: &Blob| {
        b.pixels
            .iter()
            .fold([u32::MAX, u32::MAX, 0, 0], |r, &(x, y)| {
                [r[0].min(x), r[1].min(y), r[2].max(x), r[3].max(y)]
            })
    };
    let area = |r: &[u32; 4]| (r[2] - r[0] + 1) as u64 * (r[3] - r[1] + 1) as u64;
    let mut boxed: Vec<([u32; 4], Blob)> = kept.into_iter().map(|b| (bounds(&b), b)).collect();
    // Larger boxes first: a box inside another comes after it.
    boxed.sort_by_key(|(r, _)| std::cmp::Reverse(area(r)));
    let mut merged: Vec<([u32; 4], Blob)> = Vec::new();
    for (r, blob) in boxed {
        let outer = merged.iter_mut().find(|(q, b)| {
            b.class == blob.class && r[0] >= q[0] && r[1] >= q[1] && r[2] <= q[2] && r[3] <= q[3]
        });
        match outer {
            Some((_, b)) => {
                b.pixels.extend(blob.pixels);
                b.touches_border |= blob.touches_border;
            }
            None => merged.push((r, blob)),
        }
    }
    merged.into_iter().map(|(_, b)| b).collect()
}

/// 0..1: how close a measured size is to the expected one (0 at 35 % off).
fn size_score(measured: f64, expected: f64) -> f64 {
    (1.0 - (measured - expected).abs() / (0.35 * expected)).clamp(0.0, 1.0)
}

/// A candidate covers at least this share of its object's top (on its plane):
/// less is noise, the grey fringe that blur leaves between two colours, or a
/// sliver at the frame's edge.
const MIN_AREA: f64 = 0.3;

/// A cut-off object is doubtful.
const AT_THE_BORDER: f64 = 0.3;

/// A shape whose size costs it more than this share of its confidence is
/// named as a misfit.
const MISFIT: f64 = 0.2;

fn centre(p: (u32, u32)) -> [f64; 2] {
    [p.0 as f64 + 0.5, p.1 as f64 + 0.5]
}

/// The side of one pixel on a plane at `height` near `at` (m).
pub(crate) fn pixel_size(camera: &Camera, at: [f64; 2], height: f64) -> f64 {
    match (
        camera.back_project(at, height),
        camera.back_project([at[0] + 1.0, at[1]], height),
    ) {
        (Some(a), Some(b)) => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt(),
        _ => 0.0,
    }
}

/// A region's outline on a plane from its image's (`image_hull`): a plane's
/// image is a projective map of it, so hulls map to hulls.
fn on_plane(image_hull: &[[f64; 2]], view: &PlaneView) -> Vec<[f64; 2]> {
    hull(
        &image_hull
            .iter()
            .filter_map(|&p| view.back_project(p))
            .collect::<Vec<_>>(),
    )
}

/// The centres of each row's first and last pixel of a region: its outline's
/// corners are among them (a corner is no row's middle), so their hull is
/// the region's, for a fraction of the points.
fn row_ends(pixels: &[(u32, u32)]) -> Vec<[f64; 2]> {
    let Some(top) = pixels.iter().map(|p| p.1).min() else {
        return Vec::new();
    };
    let bottom = pixels.iter().map(|p| p.1).max().unwrap_or(top);
    let mut ends = vec![(u32::MAX, 0u32); (bottom - top + 1) as usize];
    for &(x, y) in pixels {
        let e = &mut ends[(y - top) as usize];
        *e = (e.0.min(x), e.1.max(x));
    }
    (ends.iter().zip(top..))
        .filter(|(e, _)| e.0 != u32::MAX)
        .flat_map(|(&(first, last), y)| [centre((first, y)), centre((last, y))])
        .collect()
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// The convex hull of plane points, counter-clockwise (Andrew's monotone
/// chain: a total order on the points, so no input can make it panic).
fn hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q.iter().all(|v| v.is_finite()))
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut h: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in [&p[..], &p.iter().rev().copied().collect::<Vec<_>>()[..]] {
        let floor = h.len();
        for &q in pass {
            while h.len() >= floor + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// An angle brought into -45..45 degrees (a square's symmetry).
pub fn quarter_turn(angle: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    (angle + FRAC_PI_4).rem_euclid(FRAC_PI_2) - FRAC_PI_4
}

/// The directions a cube's outline is compared with its square along.
const DIRECTIONS: usize = 180;

/// One of the `DIRECTIONS`: its angle's sine and cosine.
struct Direction {
    sin: f64,
    cos: f64,
}

/// The directions, their sines and cosines worked out once (a frame asked
/// for them some 100,000 times).
fn directions() -> &'static [Direction] {
    static DIRECTIONS_: std::sync::OnceLock<Vec<Direction>> = std::sync::OnceLock::new();
    DIRECTIONS_.get_or_init(|| {
        (0..DIRECTIONS)
            .map(|k| {
                let (sin, cos) = (k as f64 * std::f64::consts::TAU / DIRECTIONS as f64).sin_cos();
                Direction { sin, cos }
            })
            .collect()
    })
}

/// The yaws a square is fitted at: whole degrees over -45..45 (`COARSE`),
/// then tenths of a degree either side of the best (`FINE`).
const COARSE: std::ops::Range<i32> = -45..45;
const FINE: std::ops::RangeInclusive<i32> = -10..=10;

fn coarse_yaw(degrees: i32) -> f64 {
    degrees as f64 * 1f64.to_radians()
}

fn fine_yaw(degrees: i32, tenths: i32) -> f64 {
    coarse_yaw(degrees) + tenths as f64 * 1f64.to_radians() / 10.0
}

/// |cos(a - yaw)| + |sin(a - yaw)| for each direction's angle a: how far a
/// square of half side 1 turned by `yaw` reaches along it past its centre.
type Turn = [f64; DIRECTIONS];

/// A yaw a square is fitted at, and its `Turn`.
struct Yaw {
    yaw: f64,
    turn: Turn,
}

fn yaw(yaw: f64) -> Yaw {
    let turn = std::array::from_fn(|k| {
        let angle = k as f64 * std::f64::consts::TAU / DIRECTIONS as f64;
        let (s, c) = (angle - yaw).sin_cos();
        c.abs() + s.abs()
    });
    Yaw { yaw, turn }
}

/// The coarse yaws, worked out once.
fn coarse_yaws() -> &'static [Yaw] {
    static YAWS: std::sync::OnceLock<Vec<Yaw>> = std::sync::OnceLock::new();
    YAWS.get_or_init(|| COARSE.map(|d| yaw(coarse_yaw(d))).collect())
}

/// The fine yaws about a coarse one, worked out when first asked.
fn fine_yaws(degrees: i32) -> &'static [Yaw] {
    static YAWS: [std::sync::OnceLock<Vec<Yaw>>; 90] = [const { std::sync::OnceLock::new() }; 90];
    YAWS[(degrees - COARSE.start) as usize]
        .get_or_init(|| FINE.map(|t| yaw(fine_yaw(degrees, t))).collect())
}

/// A square on a plane: its centre, half its side, and its yaw (-45..45 deg).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Square {
    centre: [f64; 2],
    half: f64,
    yaw: f64,
}

impl Square {
    fn corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.yaw.sin_cos();
        let h = self.half;
        [(-h, -h), (h, -h), (h, h), (-h, h)].map(|(u, v)| {
            [
                self.centre[0] + c * u - s * v,
                self.centre[1] + s * u + c * v,
            ]
        })
    }
}

/// The square whose reach best matches `reach` (direction, distance) in the
/// least squares, and the RMS of what is left. For a yaw the reach is linear
/// in the centre and the half side; the yaw is searched on a grid, then refined.
fn fit_square(reach: &[(usize, f64)]) -> Option<(Square, f64)> {
    let directions = directions();
    // The normal equations' sums that do not depend on the yaw, added up
    // once in the order every yaw's would be: the same bits.
    let [mut cc, mut cs, mut ss, mut cr, mut sr] = [0.0; 5];
    for &(k, r) in reach {
        let d = &directions[k];
        (cc, cs, ss) = (cc + d.cos * d.cos, cs + d.cos * d.sin, ss + d.sin * d.sin);
        (cr, sr) = (cr + d.cos * r, sr + d.sin * r);
    }
    let fixed = [cc, cs, ss, cr, sr];
    // The first of the least RMS, and where it is among `yaws`.
    let first_least = |yaws: &[Yaw]| {
        let mut best: Option<(usize, (Square, f64))> = None;
        for (c, lanes) in yaws.chunks(LANES).enumerate() {
            for (l, fit) in fit_yaws(reach, &fixed, lanes).into_iter().enumerate() {
                let Some((square, rms)) = fit else {
                    continue;
                };
                if best.is_none_or(|(_, (_, least))| rms.total_cmp(&least).is_lt()) {
                    best = Some((c * LANES + l, (square, rms)));
                }
            }
        }
        best
    };
    let (coarse, _) = first_least(coarse_yaws())?;
    let (_, (square, rms)) = first_least(fine_yaws(COARSE.start + coarse as i32))?;
    Some((
        Square {
            yaw: quarter_turn(square.yaw),
            ..square
        },
        rms,
    ))
}

/// Yaws a square is fitted at side by side (`fit_yaws`).
const LANES: usize = 4;

/// The squares at up to `LANES` yaws, each with its RMS (none where the
/// normal equations have no solution). Each yaw's sums are a chain of their
/// own, added in `reach`'s order as one yaw alone would be (the same bits);
/// side by side, no add waits on another yaw's.
fn fit_yaws(
    reach: &[(usize, f64)],
    fixed: &[f64; 5],
    yaws: &[Yaw],
) -> [Option<(Square, f64)>; LANES] {
    use nalgebra::{Matrix3, Vector3};
    let directions = directions();
    let turns: [&Turn; LANES] = std::array::from_fn(|l| &yaws[l.min(yaws.len() - 1)].turn);
    let [mut ct, mut st, mut tt, mut tr] = [[0.0; LANES]; 4];
    for &(k, r) in reach {
        let d = &directions[k];
        for l in 0..LANES {
            let t = turns[l][k];
            (ct[l], st[l]) = (ct[l] + d.cos * t, st[l] + d.sin * t);
            (tt[l], tr[l]) = (tt[l] + t * t, tr[l] + t * r);
        }
    }
    let [cc, cs, ss, cr, sr] = *fixed;
    let squares: [Option<Square>; LANES] = std::array::from_fn(|l| {
        let yaw = yaws.get(l)?.yaw;
        let a = Matrix3::new(cc, cs, ct[l], cs, ss, st[l], ct[l], st[l], tt[l]);
        let x = a.lu().solve(&Vector3::new(cr, sr, tr[l]))?;
        Some(Square {
            centre: [x[0], x[1]],
            half: x[2],
            yaw,
        })
    });
    // What is left of each direction's reach past the square's (its farthest
    // corner's distance from the origin along it), squared.
    let parts = squares.map(|s| s.map_or([0.0; 3], |s| [s.centre[0], s.centre[1], s.half]));
    let mut left = [0.0; LANES];
    for &(k, r) in reach {
        let d = &directions[k];
        for l in 0..LANES {
            let [x, y, half] = parts[l];
            let e = r - (x * d.cos + y * d.sin + half * turns[l][k]);
            left[l] += e * e;
        }
    }
    std::array::from_fn(|l| squares[l].map(|s| (s, (left[l] / reach.len() as f64).sqrt())))
}

/// A cube's top is a square of known edge on the plane z = edge. Its region
/// (the top, the sides the camera sees, a highlight joined to it) projected
/// onto that plane from the eye is the top and the bottom's image, which lies
/// nearer the eye's foot (the camera's nadir): along a direction where the
/// region reaches past the nadir, its reach is the top's. A square is fitted to
/// those reaches, so the sides and how bright each part of the top is play no
/// part; what is left is the fit's error.
fn fit_cube(
    blob: &Blob,
    camera: &Camera,
    preset: &DetectPreset,
    colour: Colour,
) -> Result<Detection, String> {
    let edge = preset.cubes.get(colour).edge;
    let image_hull = hull(&row_ends(&blob.pixels));
    let view = PlaneView::new(camera, edge);
    if on_plane(&image_hull, &view).len() < 3 {
        return Err(format!("{} px, none on its top's plane", blob.pixels.len()));
    }
    let n = blob.pixels.len() as f64;
    let mid = blob.pixels.iter().fold([0.0; 2], |m, &p| {
        let c = centre(p);
        [m[0] + c[0] / n, m[1] + c[1] / n]
    });
    let pixel = pixel_size(camera, mid, edge);
    // Noise, a fringe or a sliver at the frame's edge: no candidate.
    let area = n * pixel * pixel / (edge * edge);
    if area < MIN_AREA {
        return Err(format!(
            "it covers {:.0} % of a cube's top, expected {:.0} % or more",
            100.0 * area,
            100.0 * MIN_AREA
        ));
    }
    let eye = camera.base_from_camera.translation.vector;
    // The frame's edge cuts the region: no reach ending on it is the top's.
    let on_plane = hull_on_plane(&image_hull, camera, edge);
    let reach = top_reaches(&on_plane, [eye.x, eye.y], pixel);
    let Some((square, rms)) = fit_square(&reach) else {
        return Err(format!(
            "{} px, no square fits its outline",
            blob.pixels.len()
        ));
    };
    let points = weighted_points(blob, &view);
    let position = top_centre(&square, &points, [eye.x, eye.y])
        .filter(|c| {
            blob.touches_border
                || (c[0] - square.centre[0]).hypot(c[1] - square.centre[1]) <= CENTROID_AGREES
        })
        .unwrap_or(square.centre);
    let side = 2.0 * square.half;
    // Mostly out of the frame: what is left cannot place it.
    if blob.touches_border && size_score(side, edge) < 1.0 - MISFIT {
        return Err(format!(
            "the frame's edge cuts it, and what it shows fits a {:.0} mm square, expected {:.0} mm",
            side * 1e3,
            edge * 1e3
        ));
    }
    let mut confidence = size_score(side, edge) * outline_score(rms, edge);
    let mut doubts = Vec::new();
    if size_score(side, edge) < 1.0 - MISFIT {
        doubts.push(format!(
            "its top fits a {:.0} mm square, expected {:.0} mm",
            side * 1e3,
            edge * 1e3
        ));
    }
    if outline_score(rms, edge) < 1.0 - MISFIT {
        doubts.push(format!(
            "its outline is {:.1} mm (RMS) off the square",
            rms * 1e3
        ));
    }
    if blob.touches_border {
        confidence *= AT_THE_BORDER;
        doubts.push("the frame's edge cuts it".into());
    }
    let outline = Square {
        centre: position,
        ..square
    }
    .corners()
    .iter()
    .filter_map(|c| camera.project([c[0], c[1], edge]))
    .collect();
    Ok(Detection {
        position: [position[0], position[1], edge],
        yaw: Some(square.yaw),
        confidence,
        size: [side; 2],
        pixels: blob.pixels.len(),
        outline,
        doubts,
    })
}

/// The region's reach (angle, distance on the plane) along each of
/// `DIRECTIONS` directions that passes the eye's foot `eye` and ends off the
/// frame's edge: the top's outline. Pixel centres reach half a pixel short of
/// the region's edge.
fn top_reaches(on_plane: &[([f64; 2], bool)], eye: [f64; 2], pixel: f64) -> Vec<(usize, f64)> {
    (directions().iter().enumerate())
        .filter_map(|(k, d)| {
            let (s, c) = (d.sin, d.cos);
            let (far, cut) = on_plane
                .iter()
                .map(|(p, cut)| (p[0] * c + p[1] * s, *cut))
                .max_by(|a, b| a.0.total_cmp(&b.0))?;
            let far = far + pixel / 2.0;
            (far > eye[0] * c + eye[1] * s && !cut).then_some((k, far))
        })
        .collect()
}

/// The blob's pixels on `view`'s plane, each with its weight.
/// Each pixel weighs the area it covers on the plane, (z - z_eye)^2 / |d_z|^3
/// for its ray d = R (u, v, 1): in a tilted view the far pixels cover more,
/// and an unweighted centroid leans to the near side.
fn weighted_points(blob: &Blob, view: &PlaneView) -> Vec<([f64; 2], f64)> {
    view.rays(&blob.pixels)
        .filter_map(|d| Some((view.meet(d)?, d[2].abs().powi(-3))))
        .collect()
}

/// The top's centre: the centroid of the region's points (on the top's
/// plane, with the area each pixel covers there) inside the edges of the
/// square beyond which the camera sees a side (the eye outside that side's
/// plane). The edges with the table beyond are the region's own, to a
/// fraction of a pixel; the square's outline is a pixel coarse.
fn top_centre(square: &Square, points: &[([f64; 2], f64)], eye: [f64; 2]) -> Option<[f64; 2]> {
    let dot = |p: [f64; 2], d: [f64; 2]| p[0] * d[0] + p[1] * d[1];
    let sides: Vec<([f64; 2], f64)> = (0..4)
        .map(|k| {
            let (s, c) = (square.yaw + k as f64 * std::f64::consts::FRAC_PI_2).sin_cos();
            ([c, s], dot(square.centre, [c, s]) + square.half)
        })
        .filter(|&(u, edge)| dot(eye, u) >= edge)
        .collect();
    let (sum, total) = points
        .iter()
        .filter(|(p, _)| sides.iter().all(|&(u, edge)| dot(*p, u) <= edge))
        .fold(([0.0; 2], 0.0), |(s, t), &(p, w)| {
            ([s[0] + p[0] * w, s[1] + p[1] * w], t + w)
        });
    (total > 0.0).then(|| [sum[0] / total, sum[1] / total])
}

/// The top's centroid is taken over the square's centre only within this
/// of it (m): farther, the region does not fill the top (a paled part of it
/// the table explains), and the outline places it better. Where the frame's
/// edge cuts the region, its square is fitted to what is left of the outline,
/// and the centroid is kept.
const CENTROID_AGREES: f64 = 0.002;

/// 0..1: how well an outline fits its square, from the fit's RMS error (0 at
/// a tenth of the edge).
fn outline_score(rms: f64, edge: f64) -> f64 {
    (1.0 - rms / (0.1 * edge)).clamp(0.0, 1.0)
}

/// The rim at `centre` as the camera sees it: 24 points.
fn rim_outline(camera: &Camera, centre: [f64; 2], radius: f64, rim: f64) -> Vec<[f64; 2]> {
    (0..24)
        .filter_map(|k| {
            let (s, c) = (k as f64 * std::f64::consts::TAU / 24.0).sin_cos();
            camera.project([centre[0] + radius * c, centre[1] + radius * s, rim])
        })
        .collect()
}

/// The rim's edge search counts when the frame's edges follow this share of
/// its points or more.
const RIM_SUPPORT: f64 = 0.5;

/// ...and decides the place whatever the region says from this share.
const STRONG_RIM: f64 = 0.8;

/// 0..1: how well the frame's edges follow the rim (1 from 85 % of its points).
fn rim_score(support: f64) -> f64 {
    ((support - RIM_SUPPORT) / (0.85 - RIM_SUPPORT)).clamp(0.0, 1.0)
}

fn fit_cup(
    image: &RgbImage,
    blob: &Blob,
    camera: &Camera,
    preset: &DetectPreset,
    rim_search: &mut std::time::Duration,
) -> Result<Detection, String> {
    let (radius, rim) = (preset.cup.radius, preset.cup.height);
    let view = PlaneView::new(camera, rim);
    let points: Vec<[f64; 2]> = view
        .rays(&blob.pixels)
        .filter_map(|d| view.meet(d))
        .collect();
    let image_hull = hull(&row_ends(&blob.pixels));
    let hull = on_plane(&image_hull, &view);
    if hull.len() < 3 {
        return Err(format!("{} px, none on the rim's plane", blob.pixels.len()));
    }
    let n = points.len() as f64;
    let mean = [
        points.iter().map(|p| p[0]).sum::<f64>() / n,
        points.iter().map(|p| p[1]).sum::<f64>() / n,
    ];
    let eye = camera.base_from_camera.translation.vector;
    let (dx, dy) = (mean[0] - eye.x, mean[1] - eye.y);
    let len = (dx * dx + dy * dy).sqrt();
    let d = if len > 1e-6 {
        [dx / len, dy / len]
    } else {
        [1.0, 0.0]
    };
    let along = |p: &[f64; 2]| p[0] * d[0] + p[1] * d[1];
    let across = |p: &[f64; 2]| -p[0] * d[1] + p[1] * d[0];
    let (near, far) = hull
        .iter()
        .map(along)
        .fold((f64::MAX, f64::MIN), |(lo, hi), a| (lo.min(a), hi.max(a)));
    let (lo, hi) = hull
        .iter()
        .map(across)
        .fold((f64::MAX, f64::MIN), |(lo, hi), a| (lo.min(a), hi.max(a)));
    let pixel = camera
        .project([mean[0], mean[1], rim])
        .map_or(0.0, |p| pixel_size(camera, p, rim));
    let far = far + pixel / 2.0;
    let measured = (hi - lo + pixel) / 2.0;
    let area = n * pixel * pixel / (std::f64::consts::PI * radius * radius);
    if area < MIN_AREA {
        return Err(format!(
            "it covers {:.0} % of the rim's disc, expected {:.0} % or more",
            100.0 * area,
            100.0 * MIN_AREA
        ));
    }
    // The far point and the middle of the width: where the fit starts, and
    // the centre when no circle fits.
    let (a, c) = (far - radius, (lo + hi) / 2.0);
    let start = [a * d[0] - c * d[1], a * d[1] + c * d[0]];
    let fitted = fit_rim(&image_hull, camera, rim, radius, pixel);
    let (xy, rms) = fitted.unwrap_or((start, f64::INFINITY));
    // The rim's ellipse searched for by the frame's edges near where the
    // region puts it: where they follow it, the shape places the cup.
    // Along the line from the camera the rim and the wall below it reach at
    // least the rim's width: a shorter region (a whitened cube top) is not it.
    let length = (far - near + pixel) / 2.0;
    let size = size_score(measured, radius) * size_score(length.min(radius), radius);
    let mut confidence = size * outline_score(rms, 2.0 * radius);
    // The edges decide where they follow the rim closely, or where the
    // region does not fit (the wall as pale as the table, the inside's shade).
    let edges = timed(rim_search, || rim_about(image, camera, xy, d, rim, radius)).filter(|f| {
        f.support >= STRONG_RIM
            || (f.support >= RIM_SUPPORT && confidence < preset.fit.doubtful_below)
    });
    let xy = edges.map_or(xy, |f| f.centre);
    let mut doubts = Vec::new();
    if size < 1.0 - MISFIT {
        doubts.push(format!(
            "it measures {:.0} mm across and {:.0} mm along the view, expected a rim {:.0} mm wide",
            2e3 * measured,
            2e3 * length,
            2e3 * radius
        ));
    }
    if fitted.is_none() {
        doubts.push("no circle fits its rim's outline".into());
    } else if outline_score(rms, 2.0 * radius) < 1.0 - MISFIT {
        doubts.push(format!(
            "its rim's outline is {:.1} mm (RMS) off a {:.0} mm circle",
            rms * 1e3,
            2e3 * radius
        ));
    }
    if let Some(f) = edges {
        confidence = rim_score(f.support);
        doubts.clear();
        if confidence < 1.0 - MISFIT {
            doubts.push(format!(
                "the frame's edges follow its rim's image at {:.0} % of its points",
                100.0 * f.support
            ));
        }
    }
    if blob.touches_border {
        confidence *= AT_THE_BORDER;
        doubts.push("the frame's edge cuts it".into());
    }
    let outline = rim_outline(camera, xy, radius, rim);
    Ok(Detection {
        position: [xy[0], xy[1], 0.0],
        yaw: None,
        confidence,
        size: [2.0 * measured; 2],
        pixels: blob.pixels.len(),
        outline,
        doubts,
    })
}

/// Where the search starts again while what it found is weak: this much
/// farther along the view (m). A cup's region can be only its lit inside,
/// its wall as dark as the table; the inside's image lies nearer the eye's
/// foot than the rim's, beyond one search's reach of it.
const FARTHER: f64 = 0.07;

/// The rim the frame's edges follow best near `start` (`d`: the view's
/// direction on the table): if it is not a strong rim, the search runs again
/// `FARTHER` along the view, and the stronger wins (the first on a tie).
fn rim_about(
    image: &RgbImage,
    camera: &Camera,
    start: [f64; 2],
    d: [f64; 2],
    rim: f64,
    radius: f64,
) -> Option<rim::RimFit> {
    let first = rim::search(image, camera, start, rim, radius);
    if first.is_some_and(|f| f.support >= STRONG_RIM) {
        return first;
    }
    let farther = [start[0] + FARTHER * d[0], start[1] + FARTHER * d[1]];
    let again = rim::search(image, camera, farther, rim, radius);
    match (first, again) {
        (Some(f), Some(a)) if a.support > f.support => again,
        (None, _) => again,
        _ => first,
    }
}

/// `f`'s answer, its time added to `total`.
fn timed<T>(total: &mut std::time::Duration, f: impl FnOnce() -> T) -> T {
    let start = std::time::Instant::now();
    let answer = f();
    *total += start.elapsed();
    answer
}

/// The cup's rim, a circle of known `radius` on the plane z = `rim`, fitted to
/// the region's outline (`image_hull`, in pixels) there: its centre, and the
/// RMS of what is left (m). As for a cube's top, along a direction where the
/// outline reaches past the camera's nadir its reach is the rim's (the wall
/// below projects nearer the nadir), and a circle's reach there is the
/// centre's plus the radius: linear in the centre, so least squares. Reaches
/// ending on the frame's edge are the edge's, not the rim's.
fn fit_rim(
    image_hull: &[[f64; 2]],
    camera: &Camera,
    rim: f64,
    radius: f64,
    pixel: f64,
) -> Option<([f64; 2], f64)> {
    use nalgebra::{Matrix2, Vector2};
    let on_plane = hull_on_plane(image_hull, camera, rim);
    let eye = camera.base_from_camera.translation.vector;
    let reach: Vec<([f64; 2], f64)> = (directions().iter())
        .filter_map(|d| {
            let (s, c) = (d.sin, d.cos);
            let (far, cut) = on_plane
                .iter()
                .map(|(p, cut)| (p[0] * c + p[1] * s, *cut))
                .max_by(|a, b| a.0.total_cmp(&b.0))?;
            let far = far + pixel / 2.0;
            (far > eye.x * c + eye.y * s && !cut).then_some(([c, s], far))
        })
        .collect();
    // Fewer than a quarter of the directions leave the centre loose.
    if reach.len() < DIRECTIONS / 4 {
        return None;
    }
    let (mut a, mut b) = (Matrix2::zeros(), Vector2::zeros());
    for &(u, r) in &reach {
        let row = Vector2::new(u[0], u[1]);
        a += row * row.transpose();
        b += row * (r - radius);
    }
    let x = a.lu().solve(&b)?;
    let centre = [x[0], x[1]];
    let sum: f64 = reach
        .iter()
        .map(|&(u, r)| (r - radius - centre[0] * u[0] - centre[1] * u[1]).powi(2))
        .sum();
    Some((centre, (sum / reach.len() as f64).sqrt()))
}

impl Detections {
    pub fn finding(&self, object: Object) -> &Finding {
        self.findings
            .iter()
            .find(|f| f.object == object)
            .expect("every frame has a finding per object")
    }

    /// The scene the detections make, with GOAL where the operator put it; an
    /// error naming every object that is missing or ambiguous, or why the
    /// scene is not valid.
    pub fn scene(&self, goal: [f64; 3], preset: &DetectPreset) -> Result<StackScene, String> {
        let unusable: Vec<String> = self
            .findings
            .iter()
            .filter(|f| f.taken().is_none())
            .map(Finding::describe)
            .collect();
        if !unusable.is_empty() {
            return Err(format!("no scene: {}", unusable.join("; ")));
        }
        let cubes = COLOURS
            .iter()
            .map(|&colour| {
                let d = self.finding(Object::Cube(colour)).taken().expect("checked");
                Cube {
                    colour,
                    top: d.position,
                    edge: preset.cubes.get(colour).edge,
                    yaw: d.yaw.unwrap_or(0.0),
                }
            })
            .collect();
        let cup = self.finding(Object::Cup).taken().expect("checked");
        StackScene {
            cubes,
            cup: Cup {
                base: cup.position,
                radius: preset.cup.radius,
                height: preset.cup.height,
            },
            goal,
        }
        .validated("the detection")
        .map_err(|e| e.to_string())
    }

    /// Whether any object is doubtful, ambiguous or missing.
    pub fn all_found(&self) -> bool {
        self.findings.iter().all(|f| f.status == Status::Found)
    }
}

#[cfg(test)]
mod tests;

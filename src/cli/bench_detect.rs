//! `ibcdmp bench --detect`: the detector's time per 640x480 frame on one core
//! (the budget: 20 ms), on rendered scenes with every camera effect
//! on (issue 24's hard set), with the median of each of its stages.

use super::emit;
use anyhow::Result;
use ibc_dmp::detect::camera::Camera;
use ibc_dmp::detect::preset::DetectPreset;
use ibc_dmp::detect::render::{Effect, Effects};
use ibc_dmp::detect::{self, render, Detector, Stages};
use ibc_dmp::util::stats::percentile;
use image::RgbImage;
use serde::Serialize;
use std::time::{Duration, Instant};

#[derive(Serialize)]
struct DetectReport {
    frames: usize,
    width: u32,
    height: u32,
    /// Wall time of `Detector::detect` on one frame (decoded RGB in memory,
    /// the detector kept from frame to frame), ms.
    frame_ms: f64,
    frame_ms_p10: f64,
    frame_ms_p90: f64,
    /// The median of each stage, ms (medians do not add up to the frame's).
    stages_ms: StagesMs,
    /// Decoding the frame from PNG first, ms (median).
    png_decode_ms: f64,
}

#[derive(Serialize)]
struct StagesMs {
    /// The table's model, the white point and the pixels it leaves.
    table_model: f64,
    /// Those pixels' classes, highlights and fringe.
    classes: f64,
    /// The connected regions.
    blobs: f64,
    cube_fits: f64,
    /// The cup's fit with its rim search, and the search alone.
    cup_fit: f64,
    rim_search: f64,
}

/// Passes over the 20 frames timed (each frame detected once a pass).
const PASSES: usize = 10;

/// The bench's frames: the hard set's first 20 seeds, with the pose each
/// was taken from (`bench --peers` times its OpenCV peer on the same).
pub fn frames() -> Vec<render::Render> {
    (1..=20)
        .map(|seed| render::hard(seed, Effects::random(seed, &Effect::ALL)))
        .collect()
}

/// Ours on `frames` (each with its camera) as a stream gives them, and as
/// `benches/opencv_detect.py` times its peer: one pass untimed (`warm`),
/// then `passes` passes (`time_pass`). Each detection's wall time (ms) and
/// stages.
pub fn time_stream(
    detector: &Detector,
    frames: &[(&RgbImage, &Camera)],
    passes: usize,
) -> Result<Vec<(f64, Stages)>> {
    warm(detector, frames)?;
    let mut times = Vec::with_capacity(passes * frames.len());
    for _ in 0..passes {
        times.extend(time_pass(detector, frames)?);
    }
    Ok(times)
}

/// One untimed pass: the detector's buffers made, its colours' cache filled.
pub fn warm(detector: &Detector, frames: &[(&RgbImage, &Camera)]) -> Result<()> {
    for (image, camera) in frames {
        detector.detect(image, camera, "warm-up")?;
    }
    Ok(())
}

/// One timed pass, each frame once, so no frame follows itself (a frame
/// detected twice in a row finds every colour cached, which a camera's next
/// frame does not).
pub fn time_pass(
    detector: &Detector,
    frames: &[(&RgbImage, &Camera)],
) -> Result<Vec<(f64, Stages)>> {
    let mut times = Vec::with_capacity(frames.len());
    for (image, camera) in frames {
        let t = Instant::now();
        let (found, stages) = detector.detect_timed(image, camera, "bench")?;
        times.push((t.elapsed().as_secs_f64() * 1e3, stages));
        std::hint::black_box(found);
    }
    Ok(times)
}

pub fn run(json: bool) -> Result<()> {
    let detector = Detector::new(DetectPreset::default());
    let renders = frames();
    let cameras: Vec<Camera> = renders
        .iter()
        .map(|r| render::gen3().camera(&r.pose))
        .collect();
    let stream: Vec<(&RgbImage, &Camera)> =
        renders.iter().map(|r| &r.image).zip(&cameras).collect();
    let (times, stages): (Vec<f64>, Vec<Stages>) =
        time_stream(&detector, &stream, PASSES)?.into_iter().unzip();
    let mut decode = Vec::new();
    for r in &renders {
        let mut png = Vec::new();
        r.image
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
        let t = Instant::now();
        std::hint::black_box(detect::decode_image(&png, "bench")?);
        decode.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let stage = |of: fn(&Stages) -> Duration| {
        median(stages.iter().map(|s| of(s).as_secs_f64() * 1e3).collect())
    };
    let report = DetectReport {
        frames: times.len(),
        width: 640,
        height: 480,
        frame_ms: median(times.clone()),
        frame_ms_p10: quantile(times.clone(), 0.1),
        frame_ms_p90: quantile(times, 0.9),
        stages_ms: StagesMs {
            table_model: stage(|s| s.table_model),
            classes: stage(|s| s.classes),
            blobs: stage(|s| s.blobs),
            cube_fits: stage(|s| s.cube_fits),
            cup_fit: stage(|s| s.cup_fit),
            rim_search: stage(|s| s.rim_search),
        },
        png_decode_ms: median(decode),
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        let s = &report.stages_ms;
        emit(&format!(
            "detector, 640x480 frame, one core: median {:.2} ms (p10 {:.2}, p90 {:.2}) over {} frames; PNG decode {:.2} ms more",
            report.frame_ms, report.frame_ms_p10, report.frame_ms_p90, report.frames, report.png_decode_ms
        ));
        emit(&format!(
            "  stages (medians): table model {:.2}, classes {:.2}, blobs {:.2}, cube fits {:.2}, cup fit {:.2} (rim search {:.2}) ms",
            s.table_model, s.classes, s.blobs, s.cube_fits, s.cup_fit, s.rim_search
        ));
    }
    Ok(())
}

fn quantile(mut values: Vec<f64>, q: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    percentile(&values, q)
}

fn median(values: Vec<f64>) -> f64 {
    quantile(values, 0.5)
}

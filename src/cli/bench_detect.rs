//! `ibcdmp bench --detect`: the detector's time per 640x480 frame on one core
//! (the budget: 20 ms), on rendered scenes with every camera effect
//! on (issue 24's hard set).

use super::emit;
use anyhow::Result;
use ibc_dmp::detect::preset::DetectPreset;
use ibc_dmp::detect::render::{Effect, Effects};
use ibc_dmp::detect::{self, render};
use ibc_dmp::util::stats::percentile;
use serde::Serialize;
use std::time::Instant;

#[derive(Serialize)]
struct DetectReport {
    frames: usize,
    width: u32,
    height: u32,
    /// Wall time of `detect` on one frame (decoded RGB in memory), ms.
    frame_ms: f64,
    frame_ms_p10: f64,
    frame_ms_p90: f64,
    /// Decoding the frame from PNG first, ms (median).
    png_decode_ms: f64,
}

/// Frames timed: 20 scenes, each detected this many times.
const REPEATS: usize = 10;

pub fn run(json: bool) -> Result<()> {
    let preset = DetectPreset::default();
    let renders: Vec<render::Render> = (1..=20)
        .map(|seed| render::hard(seed, Effects::random(seed, &Effect::ALL)))
        .collect();
    let mut times = Vec::new();
    let mut decode = Vec::new();
    for r in &renders {
        let camera = render::gen3().camera(&r.pose);
        detect::detect(&r.image, &camera, &preset, "warm-up")?;
        for _ in 0..REPEATS {
            let t = Instant::now();
            std::hint::black_box(detect::detect(&r.image, &camera, &preset, "bench")?);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let mut png = Vec::new();
        r.image
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)?;
        let t = Instant::now();
        std::hint::black_box(detect::decode_image(&png, "bench")?);
        decode.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    decode.sort_by(f64::total_cmp);
    let report = DetectReport {
        frames: times.len(),
        width: 640,
        height: 480,
        frame_ms: percentile(&times, 0.5),
        frame_ms_p10: percentile(&times, 0.1),
        frame_ms_p90: percentile(&times, 0.9),
        png_decode_ms: percentile(&decode, 0.5),
    };
    if json {
        emit(&serde_json::to_string(&report)?);
    } else {
        emit(&format!(
            "detector, 640x480 frame, one core: median {:.2} ms (p10 {:.2}, p90 {:.2}) over {} frames; PNG decode {:.2} ms more",
            report.frame_ms, report.frame_ms_p10, report.frame_ms_p90, report.frames, report.png_decode_ms
        ));
    }
    Ok(())
}

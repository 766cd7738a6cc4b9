//! `ibcdmp detect`: the cubes and the cup in one camera frame, printed (or as
//! JSON) and, with `--scene`, written as a scene file for `ibcdmp stack`.
//! `detect render` makes a test image; `detect measure` measures the detector
//! on rendered scenes; `detect calibrate` estimates the hand-eye transform;
//! `detect colours` fits the colour ranges to a frame of a known scene.

use super::{emit, parse_point};
use anyhow::{bail, Context, Result};
use ibc_dmp::arm::poses::{PoseAt, PoseLog};
use ibc_dmp::detect::calibrate::{self, CalibrationFrame, HandEyeFit};
use ibc_dmp::detect::camera::{Calibration, HandEye};
use ibc_dmp::detect::preset::DetectPreset;
use ibc_dmp::detect::render::{self, Effect};
use ibc_dmp::detect::watch::{Setup, ToolPose};
use ibc_dmp::detect::{colours, load_image, measure, overlay, Detector};
use ibc_dmp::geom::scene::StackScene;
use ibc_dmp::geom::Pose;
use ibc_dmp::util::fsutil;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct DetectCommand {
    #[command(subcommand)]
    command: Option<DetectSubcommand>,
    #[command(flatten)]
    frame: FrameArgs,
}

#[derive(clap::Subcommand, Debug)]
enum DetectSubcommand {
    /// A rendered test image of a generated scene, and the pose to detect it with.
    Render(RenderArgs),
    /// The detector on N rendered scenes: position and yaw errors, missed and false detections.
    Measure(MeasureArgs),
    /// The camera's pose in the tool frame (hand-eye) from frames of cubes at measured places.
    Calibrate(CalibrateArgs),
    /// The colour ranges fitted to the site's cubes, cup and table in a frame of a known scene.
    Colours(ColoursArgs),
}

/// Where the camera was and how to read its frames (shared with `ibcdmp tui --detect`).
#[derive(clap::Args, Debug, Clone, Default)]
pub struct CameraArgs {
    /// The camera calibration: a TOML file (docs/detect.md), gen3-640x480 or gen3-1280x720
    /// (default: the Gen3 one of the image's size).
    #[arg(long, value_name = "CALIB")]
    pub camera: Option<String>,
    /// The tool's pose at capture, as the arm measured it: x,y,z (m), theta_x,theta_y,theta_z
    /// (degrees, Kortex's convention; docs/detect.md).
    #[arg(long, value_name = "X,Y,Z,RX,RY,RZ", allow_hyphen_values = true)]
    pub pose: Option<String>,
    /// The detector's thresholds (default: the shipped presets/detect.toml).
    #[arg(long, value_name = "FILE")]
    pub detect_preset: Option<PathBuf>,
    /// Where the column goes (not seen by the camera): x,y,z in metres.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = DEFAULT_GOAL,
        allow_hyphen_values = true
    )]
    pub goal: String,
}

const DEFAULT_GOAL: &str = "0.3,0.35,0";

impl CameraArgs {
    /// How frames are read; `measured`: the tool poses a Gen3's link
    /// measures, used for each frame in place of `--pose`.
    pub fn setup(&self, measured: Option<PoseLog>) -> Result<Setup> {
        let pose = match (&self.pose, measured) {
            (Some(_), Some(_)) => bail!(
                "--pose with --arm kortex://: the arm measures the tool's pose at each frame; drop --pose"
            ),
            (Some(pose), None) => {
                ToolPose::Fixed(Pose::parse(pose).map_err(|e| anyhow::anyhow!("--pose: {e}"))?)
            }
            (None, Some(log)) => ToolPose::Measured(log),
            (None, None) => bail!(
                "--pose: expected the tool's pose at capture, x,y,z,theta_x,theta_y,theta_z (m, degrees), or --arm kortex://HOST to use the pose the arm measures at each frame"
            ),
        };
        Ok(Setup {
            calibration: self
                .camera
                .as_deref()
                .map(Calibration::load)
                .transpose()
                .map_err(anyhow::Error::msg)?,
            pose,
            detector: Detector::new(match &self.detect_preset {
                Some(path) => DetectPreset::load(path).map_err(anyhow::Error::msg)?,
                None => DetectPreset::default(),
            }),
            goal: parse_point("--goal", Some(&self.goal))?.expect("a value"),
        })
    }
}

#[derive(clap::Args, Debug)]
pub struct FrameArgs {
    /// A PNG or JPEG frame from the gripper camera.
    #[arg(required = true)]
    image: Option<PathBuf>,
    #[command(flatten)]
    camera: CameraArgs,
    /// Also write the frame with the outlines drawn (PNG).
    #[arg(long, value_name = "FILE.png")]
    overlay: Option<PathBuf>,
    /// Also write the scene, when every object was found (a scene file for `ibcdmp stack --scene`).
    #[arg(long, value_name = "FILE.json")]
    scene: Option<PathBuf>,
    /// Print the findings as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct RenderArgs {
    /// The scene is `ibcdmp stack --generate SEED`'s without its noise; the camera and light vary with it too.
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 1, allow_negative_numbers = true)]
    seed: u64,
    #[arg(long, value_name = "FILE.png")]
    out: PathBuf,
    /// The tool's pose (default: the seed's, near the scan pose): x,y,z (m), theta_x,theta_y,theta_z (degrees).
    #[arg(long, value_name = "X,Y,Z,RX,RY,RZ", allow_hyphen_values = true)]
    pose: Option<String>,
    /// The camera's offset from the tool, as a calibration's [hand_eye] holds it
    /// (default none): x,y,z (m), theta_x,theta_y,theta_z (degrees).
    #[arg(long, value_name = "X,Y,Z,RX,RY,RZ", allow_hyphen_values = true)]
    hand_eye: Option<String>,
    /// The scene to render, a scene file (default: the seed's).
    #[arg(long, value_name = "SCENE.json")]
    scene: Option<PathBuf>,
    #[command(flatten)]
    effects: EffectArgs,
    /// The field set's frame of SEED instead (issue 38, docs/detect.md): its own scene, pose and look.
    #[arg(long, conflicts_with_all = ["pose", "hand_eye", "scene"])]
    field: bool,
    /// Print the pose and the scene as JSON.
    #[arg(long)]
    json: bool,
}

/// A real camera's effects on a render (issue 24), each a switch with its strength.
#[derive(clap::Args, Debug)]
struct EffectArgs {
    /// Effects at the seed's random strengths: `all`, or names separated by commas
    /// (sheen, cast, wood, defocus, jpeg, noise, vignetting, tilt); the flags below set a strength.
    #[arg(long, value_name = "LIST")]
    effects: Option<String>,
    /// A glossy highlight on the cubes: the white added at its peak, 0 to 1.
    #[arg(long, value_name = "S")]
    sheen: Option<f64>,
    /// A white-balance cast, -0.5 (warm) to 0.5 (cool): red's gain 1 - C, blue's 1 + C.
    #[arg(long, value_name = "C", allow_hyphen_values = true)]
    cast: Option<f64>,
    /// A lighter table with a deeper grain, 0 to 1.
    #[arg(long, value_name = "W")]
    wood: Option<f64>,
    /// Defocus: a Gaussian blur of this sigma (px) on top of the seed's.
    #[arg(long, value_name = "PX")]
    defocus: Option<f32>,
    /// JPEG quality the frame goes through, 1 to 100.
    #[arg(long, value_name = "Q")]
    jpeg: Option<u8>,
    /// Sensor noise (of 255) on top of the seed's.
    #[arg(long, value_name = "N")]
    noise: Option<f64>,
    /// The share of light the corners lose, 0 to 1.
    #[arg(long, value_name = "V")]
    vignetting: Option<f64>,
    /// The camera tilted this many degrees more (towards the seed's direction).
    #[arg(long, value_name = "DEG")]
    tilt: Option<f64>,
}

impl EffectArgs {
    /// The effects listed and those given a strength, at the seed's strengths
    /// where none is given.
    fn effects(&self, seed: u64) -> Result<render::Effects> {
        let mut on = match &self.effects {
            Some(list) => Effect::parse_list(list).map_err(|e| anyhow::anyhow!("--effects {e}"))?,
            None => vec![],
        };
        let given = [
            (Effect::Sheen, self.sheen.is_some()),
            (Effect::Cast, self.cast.is_some()),
            (Effect::Wood, self.wood.is_some()),
            (Effect::Defocus, self.defocus.is_some()),
            (Effect::Jpeg, self.jpeg.is_some()),
            (Effect::Noise, self.noise.is_some()),
            (Effect::Vignetting, self.vignetting.is_some()),
            (Effect::Tilt, self.tilt.is_some()),
        ];
        on.extend(given.iter().filter(|(_, g)| *g).map(|(e, _)| *e));
        let mut effects = render::Effects::random(seed, &on);
        effects.sheen = self.sheen.unwrap_or(effects.sheen);
        effects.cast = self.cast.unwrap_or(effects.cast);
        effects.wood = self.wood.unwrap_or(effects.wood);
        effects.defocus = self.defocus.unwrap_or(effects.defocus);
        effects.jpeg = self.jpeg.unwrap_or(effects.jpeg);
        effects.noise = self.noise.unwrap_or(effects.noise);
        effects.vignetting = self.vignetting.unwrap_or(effects.vignetting);
        effects.tilt_deg = self.tilt.unwrap_or(effects.tilt_deg);
        if self.jpeg == Some(0) {
            bail!("--jpeg 0: expected a quality of 1 to 100");
        }
        effects.check().map_err(|e| anyhow::anyhow!("--{e}"))?;
        Ok(effects)
    }
}

#[derive(clap::Args, Debug)]
struct CalibrateArgs {
    /// The calibration frames (PNG or JPEG), in the order of --poses' rows.
    #[arg(required = true, value_name = "FRAMES")]
    frames: Vec<PathBuf>,
    /// The tool's pose at each frame as the arm measured it: CSV, header
    /// x,y,z,theta_x,theta_y,theta_z (m, degrees, as --pose), one row per frame.
    #[arg(long, value_name = "POSES.csv")]
    poses: PathBuf,
    /// Where the operator measured the cubes: a scene file (its cubes' top centres are used).
    #[arg(long, value_name = "SCENE.json")]
    truth: PathBuf,
    /// The calibration file to write: the intrinsics and the estimated [hand_eye].
    #[arg(long, value_name = "CAL.toml")]
    out: PathBuf,
    /// The intrinsics, and the hand-eye to start from (identity when it has none): a TOML
    /// file, gen3-640x480 or gen3-1280x720 (default: the Gen3 one of the frames' size).
    #[arg(long, value_name = "CALIB")]
    camera: Option<String>,
    /// The detector's thresholds (default: the shipped presets/detect.toml).
    #[arg(long, value_name = "FILE")]
    detect_preset: Option<PathBuf>,
    /// Print the estimate and the residuals as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct ColoursArgs {
    /// A PNG or JPEG frame of the site's table with the three cubes and the cup in view.
    #[arg(required = true, value_name = "FRAME")]
    frame: PathBuf,
    /// Where the objects are in it: a scene file (as `detect render --json` prints, or measured).
    #[arg(long, value_name = "TRUTH.json")]
    scene: PathBuf,
    /// The detector preset to write.
    #[arg(long, value_name = "PRESET.toml")]
    out: PathBuf,
    /// The tool's pose at capture: x,y,z (m), theta_x,theta_y,theta_z (degrees).
    #[arg(long, value_name = "X,Y,Z,RX,RY,RZ", allow_hyphen_values = true)]
    pose: String,
    /// The camera calibration: a TOML file, gen3-640x480 or gen3-1280x720
    /// (default: the Gen3 one of the frame's size).
    #[arg(long, value_name = "CALIB")]
    camera: Option<String>,
    /// The preset whose fit settings are kept (default: the shipped presets/detect.toml).
    #[arg(long, value_name = "FILE")]
    detect_preset: Option<PathBuf>,
    /// Where the frame was taken, in words, for the preset's `site` (default: the frame's and the scene's names).
    #[arg(long, value_name = "TEXT")]
    site: Option<String>,
}

#[derive(clap::Args, Debug)]
struct MeasureArgs {
    /// Rendered scenes.
    #[arg(value_parser = crate::cli::count, long, default_value_t = 200, allow_negative_numbers = true)]
    n: usize,
    /// The first scene's seed.
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 1, allow_negative_numbers = true)]
    seed: u64,
    /// The pose the detector is given is off by this much (standard deviation per axis, mm),
    /// as the arm's and the hand-eye calibration's errors would put it.
    #[arg(long, default_value_t = 0.0, value_name = "MM")]
    pose_noise_mm: f64,
    /// And its angles by this much (standard deviation per axis, degrees).
    #[arg(long, default_value_t = 0.0, value_name = "DEG")]
    pose_noise_deg: f64,
    /// A real camera's effects, each at every seed's random strength: `all`, or names
    /// separated by commas (sheen, cast, wood, defocus, jpeg, noise, vignetting, tilt).
    #[arg(long, value_name = "LIST", conflicts_with = "per_effect")]
    effects: Option<String>,
    /// Measure without effects, with each effect alone and with all of them: a table.
    #[arg(long)]
    per_effect: bool,
    /// The field set (issue 38, docs/detect.md) instead: `both` (default) measures N of its
    /// tuning seeds (1-1000) and N of its held-out seeds (500001-501000) and reports each;
    /// `tuning` or `held-out` one of them; `--seed K` starts at each set's K-th seed.
    #[arg(long, value_name = "SET", num_args = 0..=1, default_missing_value = "both",
          conflicts_with_all = ["per_effect", "effects"])]
    field: Option<String>,
    #[arg(long, value_name = "FILE")]
    detect_preset: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn run(command: DetectCommand) -> Result<()> {
    match command.command {
        Some(DetectSubcommand::Render(args)) => run_render(args),
        Some(DetectSubcommand::Measure(args)) => run_measure(args),
        Some(DetectSubcommand::Calibrate(args)) => run_calibrate(args),
        Some(DetectSubcommand::Colours(args)) => run_colours(args),
        None => run_frame(command.frame),
    }
}

/// The pose as `--pose` takes it.
pub fn pose_text(pose: &Pose) -> String {
    let [x, y, z] = pose.translation;
    let [a, b, c] = pose.rotation;
    format!("{x:.4},{y:.4},{z:.4},{a:.3},{b:.3},{c:.3}")
}

/// An image written atomically (a full disk leaves no truncated file), in
/// the format its name ends with.
fn save_image(image: &image::RgbImage, out: &std::path::Path, flag: &str) -> Result<()> {
    let cannot = || format!("{flag} {}: cannot write it", out.display());
    let format = image::ImageFormat::from_path(out)
        .ok()
        .filter(|f| matches!(f, image::ImageFormat::Png | image::ImageFormat::Jpeg))
        .with_context(|| format!("{}: expected a name ending .png or .jpg", cannot()))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    image.write_to(&mut bytes, format).with_context(cannot)?;
    fsutil::write_atomic(out, bytes.get_ref()).with_context(cannot)
}

fn run_frame(args: FrameArgs) -> Result<()> {
    let path = args.image.expect("clap requires it");
    let setup = args.camera.setup(None)?;
    let pose = match setup.pose_of(&path) {
        PoseAt::Known(pose) => pose,
        PoseAt::NotYet => bail!("{}: the tool's pose is not measured yet", path.display()),
        PoseAt::Unknown(why) => bail!("{}: {why}", path.display()),
    };
    let (image, found) = setup.detect_file(&path, &pose)?;
    if let Some(out) = &args.overlay {
        save_image(&overlay::draw(&image, &found), out, "--overlay")?;
    }
    let scene = found.scene(setup.goal, setup.detector.preset());
    if let (Some(out), Ok(scene)) = (&args.scene, &scene) {
        let text = serde_json::to_string_pretty(scene).expect("plain data serialises");
        fsutil::write_atomic(out, text.as_bytes())
            .with_context(|| format!("--scene {}: cannot write it", out.display()))?;
    }
    if args.json {
        let line = serde_json::json!({
            "image": path.display().to_string(),
            "pose": pose,
            "detections": found,
            "scene": scene.as_ref().ok(),
            "no_scene": scene.as_ref().err(),
        });
        emit(&line.to_string());
    } else {
        emit(&format!(
            "{} ({}x{} px), tool at {}:",
            path.display(),
            found.width,
            found.height,
            pose_text(&pose)
        ));
        for f in &found.findings {
            let pixels = f
                .candidates
                .first()
                .map_or(String::new(), |d| format!(", {} px", d.pixels));
            emit(&format!("  {}{pixels}", f.describe()));
        }
        match &scene {
            Ok(_) if !found.all_found() => {
                emit("scene: made, with doubtful objects: check them before confirming")
            }
            Ok(_) => emit("scene: every object found"),
            Err(e) => emit(&format!("scene: {e}")),
        }
        emit(&next_step(&args.scene, scene.is_ok()));
    }
    if let (Some(_), Err(e)) = (&args.scene, &scene) {
        bail!("--scene: not written: {e}");
    }
    Ok(())
}

/// The command after a detection: stack the scene written, write one, or
/// take another frame.
fn next_step(scene_out: &Option<PathBuf>, made: bool) -> String {
    match (scene_out, made) {
        (Some(out), true) => format!(
            "next: ibcdmp stack --scene {} --confirm (plans it, shows it and asks before the arm moves)",
            out.display()
        ),
        (None, true) => "next: add --scene OUT.json to write it for `ibcdmp stack --scene OUT.json`, or watch a folder of frames with `ibcdmp tui --detect DIR --pose ...`".into(),
        (_, false) => "next: take another frame (move the objects into view, or the arm to another scan pose) and detect it again; --overlay OUT.png shows what was seen".into(),
    }
}

fn run_render(args: RenderArgs) -> Result<()> {
    if args.field {
        return run_render_field(args);
    }
    let pose = args
        .pose
        .as_deref()
        .map(Pose::parse)
        .transpose()
        .map_err(|e| anyhow::anyhow!("--pose: {e}"))?;
    let hand_eye = args
        .hand_eye
        .as_deref()
        .map(|text| {
            let h = HandEye::from_pose(&Pose::parse(text)?);
            h.check().map(|_| h)
        })
        .transpose()
        .map_err(|e| anyhow::anyhow!("--hand-eye: {e}"))?;
    let scene = match &args.scene {
        Some(path) => StackScene::load(path).map_err(|e| anyhow::anyhow!("--scene: {e}"))?,
        None => StackScene::generate(args.seed, 0.0),
    };
    let calibration = Calibration {
        hand_eye,
        ..render::gen3()
    };
    let effects = args.effects.effects(args.seed)?;
    let r = render::random_at(args.seed, scene, pose, &calibration, effects);
    save_image(&r.image, &args.out, "--out")?;
    said_rendered(&args, &r.pose, &r.scene, &r.look, "seed")?;
    if !args.json {
        if let Some(h) = hand_eye {
            emit(&format!(
                "  the camera offset from the tool by {}: detect it with a calibration holding it (--camera)",
                pose_text(&h.pose())
            ));
        }
        for c in &r.scene.cubes {
            emit(&format!(
                "  {} cube: ({:.3}, {:.3}, {:.3}) m, yaw {:.1} deg",
                c.colour.name(),
                c.top[0],
                c.top[1],
                c.top[2],
                c.yaw.to_degrees()
            ));
        }
        let b = r.scene.cup.base;
        emit(&format!("  cup: ({:.3}, {:.3}, {:.3}) m", b[0], b[1], b[2]));
    }
    Ok(())
}

fn run_colours(args: ColoursArgs) -> Result<()> {
    // The preset written must not replace what it is fitted from.
    let same = |input: &std::path::Path| {
        input == args.out.as_path()
            || matches!(
                (std::fs::canonicalize(input), std::fs::canonicalize(&args.out)),
                (Ok(a), Ok(b)) if a == b
            )
    };
    for (flag, input) in [("FRAME", &args.frame), ("--scene", &args.scene)]
        .into_iter()
        .chain(args.detect_preset.as_ref().map(|p| ("--detect-preset", p)))
    {
        if same(input) {
            bail!(
                "--out {}: it is the {flag} it is fitted from: expected another file for the preset",
                args.out.display()
            );
        }
    }
    let pose = Pose::parse(&args.pose).map_err(|e| anyhow::anyhow!("--pose: {e}"))?;
    let scene = StackScene::load(&args.scene).map_err(|e| anyhow::anyhow!("--scene: {e}"))?;
    let base = match &args.detect_preset {
        Some(path) => DetectPreset::load(path).map_err(anyhow::Error::msg)?,
        None => DetectPreset::default(),
    };
    let image = load_image(&args.frame)?;
    let (width, height) = image.dimensions();
    let calibration = match &args.camera {
        Some(name) => Calibration::load(name).map_err(anyhow::Error::msg)?,
        None => Calibration::gen3_of_size(width, height).with_context(|| {
            format!(
                "{} is {width}x{height} px: expected a camera calibration for it (--camera CALIB.toml; the Gen3 defaults are for 640x480 and 1280x720)",
                args.frame.display()
            )
        })?,
    };
    let i = &calibration.intrinsics;
    if (width, height) != (i.width, i.height) {
        bail!(
            "{} is {width}x{height} px, the camera calibration {}x{}: expected the calibration of this resolution (--camera)",
            args.frame.display(),
            i.width,
            i.height
        );
    }
    let site = args.site.clone().unwrap_or_else(|| {
        format!(
            "fitted by `ibcdmp detect colours` on {} (scene {})",
            args.frame.display(),
            args.scene.display()
        )
    });
    let fitted = colours::fit_colours(&image, &calibration.camera(&pose), &scene, &base, &site)
        .with_context(|| format!("{}: no colours fitted", args.frame.display()))?;
    fsutil::write_atomic(&args.out, fitted.to_toml().as_bytes())
        .with_context(|| format!("--out {}: cannot write it", args.out.display()))?;
    emit(&format!(
        "{}: colours fitted on {}, written (use it with --detect-preset {}):",
        args.out.display(),
        args.frame.display(),
        args.out.display()
    ));
    for colour in ibc_dmp::geom::scene::COLOURS {
        let c = fitted.cubes.get(colour);
        emit(&format!(
            "  {} cube: hue {:.0} to {:.0} deg, saturation {:.2} to {:.2}, value {:.2} to {:.2}",
            colour.name(),
            c.hue[0],
            c.hue[1],
            c.saturation[0],
            c.saturation[1],
            c.value[0],
            c.value[1]
        ));
    }
    let cup = &fitted.cup;
    emit(&format!(
        "  cup: saturation {:.2} to {:.2}, value {:.2} to {:.2}",
        cup.saturation[0], cup.saturation[1], cup.value[0], cup.value[1]
    ));
    let [r, g, b] = fitted.table.colour;
    emit(&format!("  table: RGB {r:.1}, {g:.1}, {b:.1}"));
    Ok(())
}

fn run_measure(args: MeasureArgs) -> Result<()> {
    if !(1..=10_000).contains(&args.n) {
        bail!("--n {}: expected 1 to 10000 renders", args.n);
    }
    let preset = match &args.detect_preset {
        Some(path) => DetectPreset::load(path).map_err(anyhow::Error::msg)?,
        None => DetectPreset::default(),
    };
    let noise = [args.pose_noise_mm, args.pose_noise_deg];
    if noise.iter().any(|v| !(0.0..=100.0).contains(v)) {
        bail!(
            "--pose-noise-mm {} --pose-noise-deg {}: expected 0 to 100",
            noise[0],
            noise[1]
        );
    }
    let pose_noise = [noise[0] / 1e3, noise[1]];
    if let Some(set) = &args.field {
        return run_measure_field(set, args.n, args.seed, &preset, args.json);
    }
    let measurements = if args.per_effect {
        measure::per_effect(args.n, args.seed, pose_noise, &preset)
    } else {
        let effects = match &args.effects {
            Some(list) => Effect::parse_list(list).map_err(|e| anyhow::anyhow!("--effects {e}"))?,
            None => vec![],
        };
        vec![measure::measure(
            args.n, args.seed, pose_noise, &effects, &preset,
        )]
    };
    if args.json {
        for m in &measurements {
            emit(&serde_json::to_string(m)?);
        }
        return Ok(());
    }
    emit(&format!(
        "{} rendered scenes (seeds {} to {}), 640x480, Gen3 colour camera, pose off by {} mm and {} deg (sd per axis):",
        args.n,
        args.seed,
        args.seed + args.n as u64 - 1,
        noise[0],
        noise[1]
    ));
    if let [m] = &measurements[..] {
        print_measurement(m);
    } else {
        print_table(&measurements);
    }
    Ok(())
}

/// `detect render --field`: the field set's frame of the seed.
fn run_render_field(args: RenderArgs) -> Result<()> {
    let r = ibc_dmp::detect::field::field(args.seed);
    save_image(&r.image, &args.out, "--out")?;
    said_rendered(&args, &r.pose, &r.scene, &r.look, "field seed")
}

/// A rendered frame said: its file, pose, scene and look as one JSON line, or
/// where it went and how to detect it.
fn said_rendered(
    args: &RenderArgs,
    pose: &Pose,
    scene: &StackScene,
    look: &impl serde::Serialize,
    seed: &str,
) -> Result<()> {
    if args.json {
        let line = serde_json::json!({
            "out": args.out.display().to_string(),
            "pose": pose_text(pose),
            "scene": scene,
            "look": look,
        });
        emit(&line.to_string());
    } else {
        emit(&format!(
            "{} (640x480, Gen3 colour camera), {seed} {}",
            args.out.display(),
            args.seed
        ));
        emit(&format!(
            "  detect it with: ibcdmp detect {} --pose {}",
            args.out.display(),
            pose_text(pose)
        ));
    }
    Ok(())
}

/// `detect measure --field SET`: the tuning seeds, the held-out ones, or both,
/// each reported, from the `from`-th seed of each set (1 its first).
fn run_measure_field(
    set: &str,
    n: usize,
    from: u64,
    preset: &DetectPreset,
    json: bool,
) -> Result<()> {
    let tuning = *ibc_dmp::detect::field::TUNING.start();
    let held_out = *ibc_dmp::detect::field::HELD_OUT.start();
    let sets: Vec<(&str, u64)> = match set {
        "both" => vec![("tuning", tuning), ("held-out", held_out)],
        "tuning" => vec![("tuning", tuning)],
        "held-out" => vec![("held-out", held_out)],
        other => bail!("--field {other}: expected both, tuning or held-out"),
    };
    let size = ibc_dmp::detect::field::TUNING.count() as u64;
    if from == 0
        || (from - 1)
            .checked_add(n as u64)
            .is_none_or(|end| end > size)
    {
        bail!(
            "--field --seed {from} --n {n}: expected seeds 1 to {size} of each set (from 1, at most {size} in all)"
        );
    }
    for (name, start) in sets {
        let first = start + from - 1;
        let m = measure::measure_field(n, first, preset);
        if json {
            let mut value = serde_json::to_value(&m)?;
            value["set"] = serde_json::json!(name);
            emit(&value.to_string());
            continue;
        }
        emit(&format!(
            "field set, {name} seeds {} to {} ({n} photo-like renders, 640x480, Gen3 colour camera, 0.4-0.6 m up):",
            first,
            first + n as u64 - 1
        ));
        print_measurement(&m);
    }
    Ok(())
}

fn effects_label(m: &measure::Measurement) -> String {
    match m.effects.len() {
        0 => "none".into(),
        n if n == Effect::ALL.len() => "all".into(),
        _ => m
            .effects
            .iter()
            .map(|e| e.name())
            .collect::<Vec<_>>()
            .join(","),
    }
}

fn print_measurement(m: &measure::Measurement) {
    emit(&format!("  effects: {}", effects_label(m)));
    let e = &m.cube_position_mm;
    emit(&format!(
        "  cube positions: mean {:.2} mm, 90th percentile {:.2} mm, 95th {:.2} mm, largest {:.2} mm; {:.1} % of all cubes and {:.1} % of those found within 5 mm (target 99 %)",
        e.mean, e.p90, e.p95, e.max, 100.0 * m.cubes_within_5mm, 100.0 * m.found_cubes_within_5mm
    ));
    let y = &m.cube_yaw_deg;
    emit(&format!(
        "  cube yaw: mean {:.2} deg, 95th percentile {:.2} deg, largest {:.2} deg",
        y.mean, y.p95, y.max
    ));
    let c = &m.cup_position_mm;
    emit(&format!(
        "  cup positions: mean {:.2} mm, 90th percentile {:.2} mm, 95th {:.2} mm, largest {:.2} mm; {:.1} % within 10 mm",
        c.mean, c.p90, c.p95, c.max, 100.0 * m.cups_within_10mm
    ));
    emit(&format!(
        "  all three cubes taken in {} of {} scenes; missed: {} of {} cubes, {} of {} cups; doubtful: {}; false detections: {} cubes (target 0), {} cups",
        m.scenes_with_all_cubes,
        m.renders,
        m.missed_cubes,
        3 * m.renders,
        m.missed_cups,
        m.renders,
        m.doubtful,
        m.false_cubes,
        m.false_cups
    ));
    for miss in &m.misses {
        emit(&format!("  {miss}"));
    }
}

fn print_table(measurements: &[measure::Measurement]) {
    emit("  effects     all cubes  cup found  false  doubtful  cube p90 mm  cube max mm  cup p90 mm  cup max mm");
    for m in measurements {
        let pct = |k: usize| 100.0 * k as f64 / m.renders.max(1) as f64;
        emit(&format!(
            "  {:10}  {:>8.1}%  {:>8.1}%  {:>5}  {:>8}  {:>11.2}  {:>11.2}  {:>10.2}  {:>10.2}",
            effects_label(m),
            pct(m.scenes_with_all_cubes),
            pct(m.renders - m.missed_cups),
            m.false_cubes + m.false_cups,
            m.doubtful,
            m.cube_position_mm.p90,
            m.cube_position_mm.max,
            m.cup_position_mm.p90,
            m.cup_position_mm.max
        ));
    }
    for m in measurements {
        for miss in &m.misses {
            emit(&format!("  [{}] {miss}", effects_label(m)));
        }
    }
}

fn run_calibrate(args: CalibrateArgs) -> Result<()> {
    let poses = calibrate::read_poses(&args.poses, args.frames.len())
        .map_err(|e| anyhow::anyhow!("--poses: {e}"))?;
    let truth = StackScene::load(&args.truth).map_err(|e| anyhow::anyhow!("--truth: {e}"))?;
    let preset = match &args.detect_preset {
        Some(path) => DetectPreset::load(path).map_err(anyhow::Error::msg)?,
        None => DetectPreset::default(),
    };
    let mut frames = Vec::with_capacity(args.frames.len());
    for (path, pose) in args.frames.iter().zip(poses) {
        frames.push(CalibrationFrame {
            name: path.display().to_string(),
            image: load_image(path)?,
            pose,
        });
    }
    let start = match &args.camera {
        Some(name) => Calibration::load(name).map_err(anyhow::Error::msg)?,
        None => {
            let first = &frames[0];
            let (width, height) = first.image.dimensions();
            Calibration::gen3_of_size(width, height).with_context(|| {
                format!(
                    "frame {} is {width}x{height} px: expected a camera calibration for it (--camera CALIB.toml; the Gen3 defaults are for 640x480 and 1280x720)",
                    first.name
                )
            })?
        }
    };
    let fit = calibrate::calibrate(&frames, &truth, &start, &preset)?;
    fsutil::write_atomic(
        &args.out,
        fit.calibration_toml(&start.intrinsics).as_bytes(),
    )
    .with_context(|| format!("--out {}: cannot write it", args.out.display()))?;
    if args.json {
        let line = serde_json::json!({ "out": args.out.display().to_string(), "fit": fit });
        emit(&line.to_string());
    } else {
        print_fit(&fit, &args.out);
    }
    Ok(())
}

fn print_fit(fit: &HandEyeFit, out: &std::path::Path) {
    let [x, y, z] = fit.hand_eye.translation.map(|v| v * 1e3);
    let [a, b, c] = fit.hand_eye.rotation;
    let [sx, sy, sz] = fit.sd_translation_mm;
    let [sa, sb, sc] = fit.sd_rotation_deg;
    emit(&format!(
        "hand-eye from {} frames ({} cubes, {} detect-and-fit rounds), written to {}:",
        fit.frames.len(),
        fit.cubes,
        fit.rounds,
        out.display()
    ));
    emit(&format!(
        "  translation {x:.2}, {y:.2}, {z:.2} mm (sd {sx:.2}, {sy:.2}, {sz:.2})"
    ));
    emit(&format!(
        "  rotation    {a:.3}, {b:.3}, {c:.3} deg (sd {sa:.3}, {sb:.3}, {sc:.3} about the camera's axes)"
    ));
    let width = fit
        .frames
        .iter()
        .map(|f| f.frame.chars().count())
        .max()
        .unwrap_or(0)
        .max(5);
    emit(&format!(
        "  {:width$}  cubes  residual px  residual mm",
        "frame"
    ));
    for f in &fit.frames {
        emit(&format!(
            "  {:width$}  {:>5}  {:>11.2}  {:>11.2}",
            f.frame,
            f.cubes.len(),
            f.rms_px,
            f.rms_mm
        ));
        for why in &f.left_out {
            emit(&format!("  {:width$}  left out: {why}", ""));
        }
    }
    emit(&format!(
        "  {:width$}  {:>5}  {:>11.2}  {:>11.2}",
        "all", fit.cubes, fit.rms_px, fit.rms_mm
    ));
    emit(&format!(
        "  expected detection error at poses like these: {:.2} mm (the residual on the table, {:.2} mm, and the calibration's uncertainty, {:.2} mm, in quadrature)",
        fit.expected_mm, fit.rms_mm, fit.calibration_mm
    ));
}

//! `ibcdmp tui` (and `ibcdmp` alone): the console, with the browser view beside
//! it; `ibcdmp serve`: the same core and browser view without a terminal.

use super::arm::ArmArgs;
use super::PolicyArg;
use anyhow::{bail, Context, Result};
use ibc_dmp::app::host::{Host, View};
use ibc_dmp::app::runtime::Runtime;
use ibc_dmp::app::stack::StackMsg;
use ibc_dmp::app::{App, Msg, PolicyChoice, ProbeMsg, RunSpec, RunStatus, Said, DEFAULT_PARALLEL};
use ibc_dmp::detect::watch::{Frame, Setup, ToolPose, Watcher};
use ibc_dmp::rl::agent::AgentKind;
use ibc_dmp::rl::config::Preset;
use ibc_dmp::rl::policy::Policy;
use ibc_dmp::rl::task;
use ibc_dmp::tui::{self, Ui};
use ibc_dmp::util::guard::guarded;
use ibc_dmp::web::{self, WebServer};
use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

/// What the session trains, follows and probes (shared by `tui` and `serve`).
#[derive(clap::Args, Debug, Clone)]
pub struct SessionArgs {
    /// Preset file or shipped preset name.
    #[arg(long, default_value = "presets/paper.toml")]
    pub preset: PathBuf,
    /// ibc, demo, ddpg, ebc or qfilter.
    #[arg(long, default_value = "ibc")]
    pub agent: AgentKind,
    #[arg(value_parser = crate::cli::whole, long, default_value_t = 1, allow_negative_numbers = true)]
    pub seed: u64,
    /// Episodes to reach (default: the preset's train.episodes).
    #[arg(value_parser = crate::cli::count, long, allow_negative_numbers = true)]
    pub episodes: Option<usize>,
    /// Run directory of the new run (default: a new one under runs/).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue this run directory from its checkpoint instead of starting a new run.
    #[arg(long, conflicts_with = "out")]
    pub resume: Option<PathBuf>,
    /// A policy to probe and evaluate besides the shipped ones (repeatable): a
    /// policy file, or a shipped one by name (`stack`, `shipped`, `robot`); the first is
    /// the probe's policy.
    #[arg(long)]
    pub policy: Vec<PathBuf>,
    /// The policy the Stack tab plans with: a shipped one by name (`stack`, `shipped`,
    /// `robot`) or a policy file (default: the shipped stacking policy). The probe's
    /// policy does not change it.
    #[arg(long, value_name = "NAME|FILE")]
    pub stack_policy: Option<PathBuf>,
    /// The Stack tab's planner: `refine` (the policy, and the safety-constrained
    /// refinement of what the checks refuse) or `policy` (the policy alone).
    #[arg(long, value_parser = super::stack::parse_planner, default_value = "refine")]
    pub planner: ibc_dmp::stack::Planner,
    /// Run directories to follow: a run, a study's --out, or a folder of runs.
    /// With these, no new run starts unless --resume is given.
    pub run_dirs: Vec<PathBuf>,
    /// The arm the Stack tab's confirmed plans run on.
    #[command(flatten)]
    pub arm: ArmArgs,
    /// The stacking scene from the gripper camera: a frame (PNG or JPEG), or a folder
    /// watched for new frames (docs/detect.md); with --pose, or with --arm kortex://, whose
    /// measured pose at each frame's time is used (and --camera).
    #[arg(long, value_name = "IMAGE|DIR")]
    pub detect: Option<PathBuf>,
    #[command(flatten)]
    pub camera: super::detect::CameraArgs,
    /// The camera's scan poses and limits (default: the shipped presets/scan.toml),
    /// read when the session starts: a site's own poses need no rebuild.
    #[arg(long, value_name = "FILE")]
    pub scan_preset: Option<PathBuf>,
}

/// Where the browser view listens.
#[derive(clap::Args, Debug, Clone)]
pub struct WebArgs {
    /// Address of the browser view (off loopback, its URL carries a token).
    #[arg(long, value_name = "ADDR:PORT", default_value = web::DEFAULT_ADDR)]
    pub web: SocketAddr,
    /// No browser view.
    #[arg(long, conflicts_with = "web")]
    pub no_web: bool,
}

#[derive(clap::Args, Debug)]
pub struct TuiArgs {
    #[command(flatten)]
    pub session: SessionArgs,
    /// Start no training (watch, evaluate, probe).
    #[arg(long, conflicts_with = "resume")]
    pub no_train: bool,
    #[command(flatten)]
    pub web: WebArgs,
}

#[derive(clap::Args, Debug)]
pub struct ServeArgs {
    #[command(flatten)]
    pub session: SessionArgs,
    /// Also train a new run (--preset, --agent, --seed, --episodes, --out).
    #[arg(long, conflicts_with = "resume")]
    pub train: bool,
    #[arg(long, value_name = "ADDR:PORT", default_value = web::DEFAULT_ADDR)]
    pub web: SocketAddr,
}

impl TuiArgs {
    /// What `ibcdmp` with no arguments does: IBC-DMP, the paper's preset, seed 1.
    pub fn launch() -> TuiArgs {
        TuiArgs {
            session: SessionArgs {
                preset: PathBuf::from("presets/paper.toml"),
                agent: AgentKind::Ibc,
                seed: 1,
                episodes: None,
                out: None,
                resume: None,
                policy: Vec::new(),
                stack_policy: None,
                planner: ibc_dmp::stack::Planner::default(),
                run_dirs: Vec::new(),
                arm: ArmArgs::default(),
                detect: None,
                camera: super::detect::CameraArgs::default(),
                scan_preset: None,
            },
            no_train: false,
            web: WebArgs {
                web: web::DEFAULT_ADDR.parse().expect("a valid address"),
                no_web: false,
            },
        }
    }
}

/// The core with its runs queued, followed and its policy files offered.
fn runtime(args: &SessionArgs, train: bool) -> Result<(Runtime, Preset)> {
    let preset = Preset::load(&args.preset)?;
    if args.episodes == Some(0) {
        bail!("--episodes 0: expected at least 1");
    }
    let arm = args.arm.choice()?;
    let mut app = App::new(task::fixed_scene(&preset.task), DEFAULT_PARALLEL);
    app.planning.planner = args.planner;
    if let Some(path) = &args.scan_preset {
        app.scan = ibc_dmp::app::scan::Scan::new(
            ibc_dmp::arm::scan::ScanPreset::load(path).map_err(anyhow::Error::msg)?,
        );
    }
    let stack_file = match &args.stack_policy {
        None => None,
        Some(p) => match PolicyArg::parse(p) {
            PolicyArg::Shipped(shipped) => {
                app.planning.policy = PolicyChoice::Shipped(shipped);
                None
            }
            PolicyArg::File(_) => {
                Policy::load(super::existing_policy(p)?)
                    .with_context(|| format!("--stack-policy {}", p.display()))?;
                app.planning.policy = PolicyChoice::File(p.clone());
                Some(p.clone())
            }
        },
    };
    let mut runtime = Runtime::new(app, PathBuf::from("runs"));
    runtime.set_arm(arm);
    if let Some(path) = stack_file {
        runtime.dispatch(Msg::AddPolicyFile(path));
    }
    for (i, path) in args.policy.iter().enumerate() {
        let choice = match PolicyArg::parse(path) {
            // Always offered.
            PolicyArg::Shipped(shipped) => PolicyChoice::Shipped(shipped),
            PolicyArg::File(path) => {
                // Read now, so a bad file is an error before anything starts.
                Policy::load(super::existing_policy(path)?)?;
                runtime.dispatch(Msg::AddPolicyFile(path.to_path_buf()));
                PolicyChoice::File(path.to_path_buf())
            }
        };
        if i == 0 {
            runtime.dispatch(Msg::Probe(ProbeMsg::Policy(choice)));
        }
    }
    if !args.run_dirs.is_empty() {
        runtime.dispatch(Msg::Follow(args.run_dirs.clone()));
    }
    if let Some(dir) = &args.resume {
        // Said before the console opens, not as a run failed on a lock file.
        if !dir.join("checkpoint.bin").is_file() {
            bail!(
                "--resume {}: no run there (expected a run directory with checkpoint.bin, as `train` and the console write)",
                dir.display()
            );
        }
        runtime.dispatch(Msg::StartRuns(vec![RunSpec::Resume {
            dir: dir.clone(),
            episodes: args.episodes,
        }]));
    } else if train && args.run_dirs.is_empty() {
        runtime.dispatch(Msg::StartRuns(vec![RunSpec::New {
            episodes: args.episodes.unwrap_or(preset.train.episodes),
            preset: Box::new(preset.clone()),
            agent: args.agent,
            seed: args.seed,
            out: args.out.clone(),
        }]));
    }
    if let Some(path) = &args.detect {
        watch_frames(path, args.camera.setup(runtime.tool_poses())?, &runtime)?;
    }
    // The first rollout of the probe, so no view starts empty.
    runtime.dispatch(Msg::Probe(ProbeMsg::Set {
        goal: runtime.app().probe.goal,
        obstacle: runtime.app().probe.obstacle,
    }));
    Ok((runtime, preset))
}

pub fn run(args: TuiArgs) -> Result<()> {
    if !std::io::stdout().is_terminal() {
        // No terminal to draw on (a pipe, CI): the summary instead.
        return crate::overview();
    }
    let (mut runtime, preset) = runtime(&args.session, !args.no_train)?;
    let mut ui = Ui::new(args.session.preset.display().to_string());
    ui.watching = args.session.detect.clone().filter(|d| d.is_dir());
    // The console works without the browser view: a port in use is a notice.
    let mut views: Vec<Box<dyn View>> = Vec::new();
    if !args.web.no_web {
        match WebServer::start(args.web.web, &runtime, web::publisher(&preset)) {
            Ok(server) => {
                ui.web_url = Some(server.url());
                views.push(Box::new(server));
            }
            Err(e) => {
                runtime.dispatch(Msg::Notice(Said::error(format!("browser view: {e}"))));
            }
        }
    }
    if let Some(url) = &ui.web_url {
        // Whole, before the console takes the screen (it stays there after).
        println!("browser view: {url}");
    }
    let feed = tui::Feed::new(runtime.app());
    views.push(Box::new(feed.clone()));
    let app = tui::run(Host::start(runtime, views), feed, &mut ui)?;
    report(&app);
    Ok(())
}

pub fn serve(args: ServeArgs) -> Result<()> {
    let (runtime, preset) = runtime(&args.session, args.train)?;
    let server = WebServer::start(args.web, &runtime, web::publisher(&preset))?;
    if !web::assets::has_three() {
        eprintln!("warning: {}", web::assets::THREE_MISSING);
    }
    // Not `emit`: a closed stdout must not end training without its checkpoint.
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "browser view: {}", server.url());
        let _ = writeln!(out, "Ctrl-C stops (every run is checkpointed first)");
        let _ = out.flush();
    }
    let host = Host::start(runtime, vec![Box::new(server)]);
    super::on_interrupt(host.stopper(), super::arm_stopped(host.requests()))?;
    report(&host.join());
    Ok(())
}

/// How often a watched folder is looked at.
const FRAME_POLL: Duration = Duration::from_millis(250);

/// Detects one frame now, or watches a folder on a thread of its own: each
/// new frame's detection goes to the core as `StackMsg::Detected`.
fn watch_frames(path: &std::path::Path, setup: Setup, runtime: &Runtime) -> Result<()> {
    let requests = runtime.requests();
    let send = move |frame: Frame| {
        requests.send(Msg::Stack(StackMsg::Detected {
            frame: Box::new(frame),
        }))
    };
    if !path.is_dir() {
        let ToolPose::Fixed(pose) = setup.pose else {
            bail!(
                "--detect {}: a file taken before the arm's link was up has no measured pose: give --pose, or a folder the camera writes its frames into",
                path.display()
            );
        };
        // Read now, so a bad file is an error before anything starts.
        setup.detect_file(path, &pose)?;
        if let Some(frame) = setup.frame(path) {
            send(frame);
        }
        return Ok(());
    }
    let mut watcher = Watcher::new(path).map_err(anyhow::Error::msg)?;
    std::thread::spawn(move || {
        // A frame whose tool pose is not measured yet waits for it.
        let mut waiting = None;
        loop {
            if let Some(frame) = waiting.take().or_else(|| watcher.poll()) {
                let what = format!("detecting {}", frame.display());
                let detected = match guarded(&what, || setup.frame(&frame)) {
                    Ok(detected) => detected,
                    Err(e) => Some(Frame::failed(&frame, e)),
                };
                match detected {
                    None => waiting = Some(frame),
                    Some(detected) => {
                        if !send(detected) {
                            return; // the runtime is gone
                        }
                    }
                }
            }
            std::thread::sleep(FRAME_POLL);
        }
    });
    Ok(())
}

/// What was left where, once the terminal is back.
fn report(app: &App) {
    for r in &app.runs {
        if let Some(dir) = &r.dir {
            let resume = match r.status {
                RunStatus::Stopped | RunStatus::Failed(_) => {
                    format!(" (continue: ibcdmp tui --resume {})", dir.display())
                }
                _ => String::new(),
            };
            eprintln!(
                "{}: {} at episode {}/{}{resume}",
                dir.display(),
                r.status.label(),
                r.episode(),
                r.target
            );
        }
    }
}

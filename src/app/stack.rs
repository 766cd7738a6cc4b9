//! The stacking task in the core: the scene's proposals, the plan as checked,
//! the operator's confirmation and the run on the arm. Views send `StackMsg`s;
//! nothing reaches the arm but through `confirm` then `dispatch` of the plan
//! drawn at the revision the operator saw.

use super::refusal::{Refusal, Task};
use super::{PolicyChoice, Said};
use crate::arm::{Link, Pose};
use crate::detect::watch::Frame;
use crate::geom::scene::StackScene;
use crate::stack::proposal::{Board, ConfirmError, Object, Status};
use crate::stack::{Checked, PlanStatus, Planner, Report};

/// Who plans the stacking task: its own choice, apart from the probe's policy.
#[derive(Debug, Clone, PartialEq)]
pub struct Planning {
    pub policy: PolicyChoice,
    pub planner: Planner,
}

/// What the operator and the runtime say about the stacking task.
#[derive(Debug, Clone, PartialEq)]
pub enum StackMsg {
    /// A new scene (a file, the generator, a detection): all its objects pending.
    Load {
        scene: Box<StackScene>,
        source: String,
    },
    /// A camera frame detected: when it makes a scene that differs from the
    /// board's (GOAL kept), a new scene of pending proposals; the views show
    /// the frame either way (`App::camera`).
    Detected {
        frame: Box<Frame>,
    },
    /// An object moved (typed, dragged, detected again): a new revision.
    Edit {
        object: Object,
        position: [f64; 3],
        source: String,
    },
    /// The operator confirms the plan as drawn at `revision`.
    Confirm {
        revision: u64,
    },
    /// Run the confirmed plan.
    Dispatch {
        revision: u64,
    },
    /// The operator's emergency stop.
    Estop,
    /// A new plan for the board's revision.
    Replan,
    Planned {
        revision: u64,
        result: Result<Box<Checked>, String>,
    },
    Pose {
        trajectory: usize,
        pose: Pose,
    },
    Done {
        report: Box<Report>,
    },
}

/// Work the stacking task asks of the runtime.
#[derive(Debug, Clone, PartialEq)]
pub enum StackEffect {
    Plan {
        revision: u64,
        scene: Box<StackScene>,
        planning: Planning,
    },
    Run {
        revision: u64,
        scene: Box<StackScene>,
        checked: Box<Checked>,
    },
    Stop,
}

/// The stacking task's state, as the views show it.
#[derive(Debug, Clone, PartialEq)]
pub struct Stack {
    pub board: Board,
    /// The plan of `plan_revision` (the board's, once it arrived).
    pub checked: Option<Checked>,
    pub plan_revision: u64,
    /// Who made (and makes) the plan.
    pub planning: Planning,
    /// A plan is running on the arm.
    pub running: bool,
    /// The operator's e-stop was sent while it ran (its end is then no fault).
    pub stopped: bool,
    /// Measured poses of the running (or last) dispatch of the plan shown,
    /// per trajectory: a new plan starts a fresh sheet.
    pub measured: Vec<Vec<Pose>>,
    /// How the last dispatch of the plan shown ended.
    pub report: Option<Report>,
    /// The plan's state in words, with the next step.
    pub message: Said,
}

impl Stack {
    pub fn new(board: Board, planning: Planning) -> Stack {
        Stack {
            board,
            checked: None,
            plan_revision: 0,
            planning,
            running: false,
            stopped: false,
            measured: Vec::new(),
            report: None,
            message: Said::note("planning..."),
        }
    }

    /// The trajectory the arm is on (0-based), while a plan runs and once its
    /// first pose came.
    pub fn running_trajectory(&self) -> Option<usize> {
        self.measured
            .iter()
            .rposition(|m| !m.is_empty())
            .filter(|_| self.running)
    }

    /// The plan shown is the board's current one.
    pub fn plan_is_current(&self) -> bool {
        self.checked.is_some() && self.plan_revision == self.board.revision()
    }

    fn plan(&self) -> StackEffect {
        StackEffect::Plan {
            revision: self.board.revision(),
            scene: Box::new(self.board.scene().clone()),
            planning: self.planning.clone(),
        }
    }
}

/// What the e-stop says when no plan ran.
pub const NO_PLAN_RUNNING: &str = "e-stop: no plan was running";

/// What the stacking task asks of the runtime for one message, and why it
/// refused it, if it did.
type Reply = (Vec<StackEffect>, Option<Refusal>);

fn refuse(refusal: Refusal) -> Reply {
    (Vec::new(), Some(refusal))
}

fn why(text: String) -> Refusal {
    Refusal::new(Task::Stack, text)
}

/// Applies one message to the (optional) stacking state; returns the work to do
/// and, for a refused request, why. (The e-stop is never refused: what it did
/// is the stack's message.)
pub fn update(
    stack: &mut Option<Stack>,
    planning: &Planning,
    link: &Link,
    msg: StackMsg,
) -> (Vec<StackEffect>, Option<Refusal>) {
    match msg {
        StackMsg::Load { scene, source } => load(stack, planning, *scene, &source),
        StackMsg::Detected { frame } => detected(stack, planning, link, &frame),
        StackMsg::Edit {
            object,
            position,
            source,
        } => edit(stack, object, position, &source),
        StackMsg::Replan => replan(stack, planning),
        StackMsg::Planned { revision, result } => planned(stack, revision, result),
        StackMsg::Confirm { revision } => confirm(stack, revision),
        StackMsg::Dispatch { revision } => dispatch(stack, link, revision),
        StackMsg::Estop => estop(stack),
        StackMsg::Pose { trajectory, pose } => {
            if let Some(m) = stack.as_mut().and_then(|s| s.measured.get_mut(trajectory)) {
                m.push(pose);
            }
            (vec![], None)
        }
        StackMsg::Done { report } => done(stack, *report),
    }
}

fn load(stack: &mut Option<Stack>, planning: &Planning, scene: StackScene, source: &str) -> Reply {
    if stack.as_ref().is_some_and(|s| s.running) {
        return refuse(
            why("a plan is running".into()).todo("stop it (e-stop) before loading a scene"),
        );
    }
    let previous = stack.as_ref().map_or(0, |s| s.board.revision());
    let s = Stack::new(Board::after(previous, scene, source), planning.clone());
    let effect = s.plan();
    *stack = Some(s);
    (vec![effect], None)
}

fn detected(stack: &mut Option<Stack>, planning: &Planning, link: &Link, frame: &Frame) -> Reply {
    let Ok(mut scene) = frame.scene.clone() else {
        return (vec![], None); // shown with the frame: what is missing or ambiguous
    };
    if let Some(s) = stack.as_mut() {
        scene.goal = s.board.scene().goal;
        // While a plan runs the arm moves the cubes: frames are shown, not taken.
        if s.running || same_places(&scene, s.board.scene()) {
            return (vec![], None);
        }
    }
    let scene = match scene.validated(&frame.source) {
        Ok(scene) => scene,
        Err(e) => {
            let text = format!("detection not taken: {e}");
            return match stack.as_mut() {
                // Said once in the status, not as a notice per frame.
                Some(s) => {
                    s.message = Said::warning(text);
                    (vec![], None)
                }
                None => refuse(why(text)),
            };
        }
    };
    let doubtful = frame.doubtful();
    let source = if doubtful.is_empty() {
        format!("detector {}", frame.source)
    } else {
        format!(
            "detector {} (doubtful: {})",
            frame.source,
            doubtful.join(", ")
        )
    };
    update(
        stack,
        planning,
        link,
        StackMsg::Load {
            scene: Box::new(scene),
            source,
        },
    )
}

fn edit(stack: &mut Option<Stack>, object: Object, position: [f64; 3], source: &str) -> Reply {
    let Some(s) = stack.as_mut() else {
        return refuse(why("no scene yet".into()));
    };
    if s.running {
        return refuse(why("a plan is running".into()).todo("nothing can move until it ends"));
    }
    match s.board.edit(object, position, source) {
        Ok(_) => {
            s.message = Said::note("moved: planning again...");
            (vec![s.plan()], None)
        }
        Err(e) => refuse(why(e.to_string())),
    }
}

fn replan(stack: &mut Option<Stack>, planning: &Planning) -> Reply {
    match stack.as_mut() {
        Some(s) if !s.running => {
            s.board.replan();
            s.planning = planning.clone();
            (vec![s.plan()], None)
        }
        Some(_) => refuse(why("a plan is running".into()).todo("replan once it has ended")),
        None => refuse(why("no scene yet".into())),
    }
}

fn planned(
    stack: &mut Option<Stack>,
    revision: u64,
    result: Result<Box<Checked>, String>,
) -> Reply {
    let Some(s) = stack.as_mut() else {
        return (vec![], None);
    };
    if revision != s.board.revision() {
        return (vec![], None); // a plan of a scene that has changed since
    }
    match result {
        Ok(checked) => {
            s.message = match checked.refused().next() {
                Some((t, why)) => Said::refusal(format!(
                    "refused: {}: {why}; next: move an object, pick another policy or replan",
                    t.label
                )),
                None => Said::success(format!(
                    "planned and checked (revision {revision}): confirm to run it"
                )),
            };
            // A fresh sheet: what the last plan's run measured is not this plan's.
            s.measured.clear();
            s.report = None;
            s.checked = Some(*checked);
            s.plan_revision = revision;
        }
        Err(e) => {
            s.message = Said::error(format!("cannot plan: {e}; next: move an object or replan"))
        }
    }
    (vec![], None)
}

fn confirm(stack: &mut Option<Stack>, revision: u64) -> Reply {
    let Some(s) = stack.as_mut() else {
        return refuse(why("no scene to confirm".into()));
    };
    if revision == s.board.revision() && !s.plan_is_current() {
        return refuse(why(ConfirmError::NotPlanned(revision).to_string()));
    }
    if !s.plan_is_current() || revision != s.plan_revision {
        return refuse(why(ConfirmError::Stale {
            quoted: revision,
            current: s.board.revision(),
        }
        .to_string()));
    }
    if let Some((t, why)) = s.checked.as_ref().and_then(|c| c.refused().next()) {
        return refuse(
            Refusal::new(
                Task::Stack,
                format!("a refused plan cannot be confirmed ({}: {why})", t.label),
            )
            .todo("move an object, pick another policy or replan"),
        );
    }
    match s.board.confirm(revision) {
        Ok(()) => {
            s.message = Said::success(format!("confirmed revision {revision}: dispatch to run it"));
            (vec![], None)
        }
        Err(e) => refuse(why(e.to_string())),
    }
}

fn dispatch(stack: &mut Option<Stack>, link: &Link, revision: u64) -> Reply {
    let Some(s) = stack.as_mut() else {
        return refuse(why("nothing to dispatch".into()));
    };
    if s.running {
        return refuse(why("already running".into()));
    }
    if !link.ready() {
        return refuse(
            why(format!("the arm's link is {link}: nothing sent"))
                .todo("dispatch again once it is up"),
        );
    }
    if revision != s.board.revision() {
        return refuse(why(ConfirmError::Stale {
            quoted: revision,
            current: s.board.revision(),
        }
        .to_string()));
    }
    let scene = match s.board.dispatch() {
        Ok(scene) => scene,
        Err(e) => return refuse(why(e.to_string())),
    };
    let checked = s.checked.clone().expect("a confirmed plan was checked");
    s.running = true;
    s.stopped = false;
    s.measured = vec![Vec::new(); checked.plan.trajectories.len()];
    s.report = None;
    s.message = Said::note("running on the arm (e-stop: X)");
    (
        vec![StackEffect::Run {
            revision,
            scene: Box::new(scene),
            checked: Box::new(checked),
        }],
        None,
    )
}

fn estop(stack: &mut Option<Stack>) -> Reply {
    match stack.as_mut() {
        Some(s) if s.running => {
            s.stopped = true;
            s.message = Said::warning("E-STOP sent: waiting for the arm to stop");
            (vec![StackEffect::Stop], None)
        }
        // A confirmation not yet dispatched is withdrawn: a dispatch sent
        // before the e-stop, still queued, must not start the arm after it.
        Some(s) if s.board.plan_status() == Status::Confirmed => {
            s.board.withdraw();
            s.message = Said::success(format!(
                "e-stop: the confirmation of revision {} is withdrawn; confirm again to run it",
                s.board.revision()
            ));
            (vec![StackEffect::Stop], None)
        }
        // Always honoured: nothing is running, nothing is stopped, and it says so.
        other => {
            if let Some(s) = other {
                s.message = Said::success(NO_PLAN_RUNNING);
            }
            (vec![StackEffect::Stop], None)
        }
    }
}

fn done(stack: &mut Option<Stack>, report: Report) -> Reply {
    if let Some(s) = stack.as_mut() {
        s.running = false;
        s.message = ended(&report, s.stopped);
        if report.status == PlanStatus::Done {
            s.board.finish();
        } else {
            // Nothing further goes out: a fresh plan (r) and confirmation are needed;
            // the old one stays on screen, out of date, with what happened.
            s.board.replan();
        }
        s.report = Some(report);
    }
    (vec![], None)
}

/// What a run's end says, with the next step: the operator's own e-stop is
/// a warning, a fault an error.
fn ended(report: &Report, stopped: bool) -> Said {
    let again = format!("{}; next: replan, then confirm and dispatch", report.summary);
    match report.status {
        PlanStatus::Done => Said::success(format!(
            "{}; next: the cubes have moved, so detect or load the scene again before another plan",
            report.summary
        )),
        _ if stopped => Said::warning(again),
        _ => Said::error(again),
    }
}

/// A new frame whose objects lie within this of the board's moves nothing (m, rad).
const SAME_PLACE: f64 = 0.002;
const SAME_YAW: f64 = 0.02;

fn same_places(a: &StackScene, b: &StackScene) -> bool {
    let near = |p: [f64; 3], q: [f64; 3]| (0..3).all(|k| (p[k] - q[k]).abs() <= SAME_PLACE);
    a.cubes.iter().zip(&b.cubes).all(|(c, d)| {
        c.colour == d.colour
            && near(c.top, d.top)
            && crate::detect::quarter_turn(c.yaw - d.yaw).abs() <= SAME_YAW
    }) && near(a.cup.base, b.cup.base)
        && a.goal == b.goal
}

/// The objects of a scene as the views list them: object, position, yaw, status.
pub fn objects(board: &Board) -> Vec<(Object, [f64; 3], Status)> {
    use crate::geom::scene::Colour;
    let order = [
        Object::Cube(Colour::Red),
        Object::Cube(Colour::Orange),
        Object::Cube(Colour::Blue),
        Object::Cup,
        Object::Goal,
    ];
    order
        .iter()
        .filter_map(|o| {
            board
                .proposals()
                .iter()
                .rev()
                .find(|p| p.object == *o && p.status != Status::Superseded)
                .map(|p| (p.object, p.position, p.status))
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use crate::app::stack::{StackEffect, StackMsg};
    use crate::app::{App, Effect, Msg, DEFAULT_PARALLEL};
    use crate::detect::preset::DetectPreset;
    use crate::detect::render::{self, Objects};
    use crate::detect::watch::{Frame, Setup, ToolPose};
    use crate::geom::scene::Colour;
    use crate::stack::proposal::{Object, Status};

    /// A rendered frame of `objects` detected as the console would (`seed`'s pose and light).
    fn frame(seed: u64, objects: Option<Objects>, dir: &std::path::Path) -> Box<Frame> {
        let r = render::random(seed);
        let image = match objects {
            Some(o) => render::render(&o, &render::gen3().camera(&r.pose), &r.look),
            None => r.image,
        };
        // A file of its own per frame, as a camera writes them.
        let path = dir.join(format!("{seed}-{}.png", dir.read_dir().unwrap().count()));
        image.save(&path).unwrap();
        let setup = Setup {
            calibration: None,
            pose: ToolPose::Fixed(r.pose),
            detector: crate::detect::Detector::new(DetectPreset::default()),
            goal: [0.3, 0.35, 0.0],
        };
        Box::new(setup.frame(&path).expect("a fixed pose is known"))
    }

    /// Answers the one plan `effects` ask for with the shipped policy's; its revision.
    pub(crate) fn plan(app: &mut App, effects: Vec<Effect>) -> u64 {
        let [Effect::Stack(StackEffect::Plan {
            revision, scene, ..
        })] = &effects[..]
        else {
            panic!("a plan is asked for: {effects:?}")
        };
        let checked = crate::stack::prepare(
            scene,
            &crate::rl::policy::Policy::shipped(),
            &Default::default(),
        );
        let revision = *revision;
        app.update(Msg::Stack(StackMsg::Planned {
            revision,
            result: Ok(Box::new(checked)),
        }));
        revision
    }

    #[test]
    fn a_detection_is_a_pending_proposal_that_runs_after_confirmation() {
        let dir = tempfile::tempdir().unwrap();
        let mut app = App::new(
            crate::rl::task::fixed_scene(
                &crate::rl::config::Preset::shipped("quick").unwrap().task,
            ),
            DEFAULT_PARALLEL,
        );
        let f = frame(6, None, dir.path());
        let effects = app.update(Msg::Stack(StackMsg::Detected { frame: f.clone() }));
        assert_eq!(app.camera.as_deref(), Some(&*f));
        let r = plan(&mut app, effects);
        let s = app.stack.as_ref().unwrap();
        assert!(s
            .board
            .proposals()
            .iter()
            .all(|p| p.status == Status::Pending && p.source.starts_with("detector ")));
        let truth = render::random(6).scene;
        let red = s.board.scene().cube(Colour::Red).top;
        assert!((red[0] - truth.cube(Colour::Red).top[0]).abs() < 0.005);
        // The same objects in the next frame: nothing changes.
        assert!(app
            .update(Msg::Stack(StackMsg::Detected {
                frame: frame(6, None, dir.path())
            }))
            .is_empty());
        assert_eq!(app.stack.as_ref().unwrap().board.revision(), r);
        // Confirmed and dispatched: the arm gets the detected scene.
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        assert_eq!(
            app.stack.as_ref().unwrap().board.plan_status(),
            Status::Confirmed,
            "{:?}",
            app.notices
        );
        let effects = app.update(Msg::Stack(StackMsg::Dispatch { revision: r }));
        let [Effect::Stack(StackEffect::Run { scene, .. })] = &effects[..] else {
            panic!("the plan runs: {effects:?}")
        };
        assert_eq!(scene.cube(Colour::Red).top, red);
    }

    #[test]
    fn a_moved_cube_makes_a_new_revision_and_a_missing_one_changes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let mut app = App::new(
            crate::rl::task::fixed_scene(
                &crate::rl::config::Preset::shipped("quick").unwrap().task,
            ),
            DEFAULT_PARALLEL,
        );
        let effects = app.update(Msg::Stack(StackMsg::Detected {
            frame: frame(6, None, dir.path()),
        }));
        let r = plan(&mut app, effects);
        app.update(Msg::Stack(StackMsg::Confirm { revision: r }));
        let scene = render::random(6).scene;
        // The blue cube moved by 1 cm: a new revision, the old confirmation stale.
        let mut moved = Objects::from(&scene);
        moved.cubes[2].top[0] += 0.01;
        let effects = app.update(Msg::Stack(StackMsg::Detected {
            frame: frame(6, Some(moved), dir.path()),
        }));
        let r2 = plan(&mut app, effects);
        assert!(r2 > r);
        let s = app.stack.as_ref().unwrap();
        assert_eq!(s.board.plan_status(), Status::Pending);
        assert!(
            (s.board.scene().cube(Colour::Blue).top[0] - scene.cube(Colour::Blue).top[0] - 0.01)
                .abs()
                < 0.003
        );
        // The orange cube gone: shown with the frame, the board kept.
        let mut missing = Objects::from(&scene);
        missing.cubes.retain(|c| c.colour != Colour::Orange);
        let f = frame(6, Some(missing), dir.path());
        assert!(app
            .update(Msg::Stack(StackMsg::Detected { frame: f }))
            .is_empty());
        assert_eq!(app.stack.as_ref().unwrap().board.revision(), r2);
        let camera = app.camera.as_ref().unwrap();
        assert!(camera
            .scene
            .as_ref()
            .unwrap_err()
            .contains("orange cube: MISSING"));
        let orange = camera
            .findings
            .iter()
            .find(|f| f.object == Object::Cube(Colour::Orange))
            .unwrap();
        assert_eq!(orange.status, crate::detect::Status::Missing);
    }
}

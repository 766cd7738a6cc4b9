//! The camera's scan in the core: the operator asks for a scan pose, sees the
//! move checked from where the tool is, and confirms it; only then does it go
//! out, on the held link. The tool's pose saved with a key is a scan pose too.

use super::refusal::{Refusal, Task};
use super::Said;
use crate::arm::scan::{NamedPose, ScanMove, ScanPreset};
use crate::arm::Link;
use crate::geom::scene::StackScene;
use crate::geom::Pose;

/// The name the tool's saved pose goes by.
pub const SAVED: &str = "saved";

#[derive(Debug, Clone, PartialEq)]
pub enum ScanMsg {
    /// Check the move to the scan pose named, from where the tool is, and
    /// show it for confirmation.
    Check { pose: String },
    /// Save the tool's pose now as the scan pose `saved`.
    Save,
    /// Run the move shown as `id`.
    Confirm { id: u64 },
    /// The move ended: the pose the tool came to rest at, or why not.
    Done { result: Result<Pose, String> },
}

#[derive(Debug, Clone, PartialEq)]
pub enum ScanEffect {
    Run { id: u64, scan: Box<ScanMove> },
}

/// The scan as the views show it.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    pub preset: ScanPreset,
    pub saved: Option<NamedPose>,
    /// The pose the next check is for.
    pub selected: String,
    /// The move checked and shown, waiting for its confirmation (or running).
    pub checked: Option<(u64, ScanMove)>,
    pub running: bool,
    /// What happened last, in words (empty text: nothing yet).
    pub message: Said,
    next_id: u64,
}

impl Scan {
    pub fn new(preset: ScanPreset) -> Scan {
        Scan {
            selected: preset.poses[0].name.clone(),
            preset,
            saved: None,
            checked: None,
            running: false,
            message: Said::note(""),
            next_id: 1,
        }
    }

    /// The preset's poses, then the saved one.
    pub fn poses(&self) -> impl Iterator<Item = &NamedPose> {
        self.preset.poses.iter().chain(&self.saved)
    }

    /// The pose after `selected`, round to the first.
    pub fn next_pose(&self) -> String {
        let names: Vec<&str> = self.poses().map(|p| p.name.as_str()).collect();
        let i = names
            .iter()
            .position(|n| *n == self.selected)
            .map_or(0, |i| i + 1);
        names[i % names.len()].to_string()
    }

    /// The e-stop withdraws a move not yet confirmed (a running one is
    /// stopped by the arm's flag).
    pub fn estop(&mut self) {
        if !self.running && self.checked.take().is_some() {
            self.message =
                Said::success("e-stop: the scan shown is withdrawn; check it again to run it");
        }
    }
}

/// The tool's pose as the link last measured it, or why there is none.
fn tool_pose(link: &Link) -> Result<Pose, String> {
    match link {
        Link::Up(check) => Ok(check.pose()),
        Link::Sim => Err(
            "the simulated arm carries no camera: a scan needs the Gen3 (--arm kortex://HOST)"
                .into(),
        ),
        other => Err(format!("the arm's link is {other}: nothing sent")),
    }
}

/// The work a scan message asks of the runtime, and why it refused it, if it did.
type Reply = (Vec<ScanEffect>, Option<Refusal>);

fn refuse(refusal: Refusal) -> Reply {
    (Vec::new(), Some(refusal))
}

fn why(text: String) -> Refusal {
    Refusal::new(Task::Scan, text)
}

/// Applies one message; returns the work to do and, for a refused request, why.
pub fn update(
    scan: &mut Scan,
    link: &Link,
    scene: Option<&StackScene>,
    plan_running: bool,
    msg: ScanMsg,
) -> (Vec<ScanEffect>, Option<Refusal>) {
    let busy = if scan.running {
        Some("a scan is running")
    } else if plan_running {
        Some("a stacking plan is running")
    } else {
        None
    };
    match msg {
        ScanMsg::Check { pose } => check(scan, link, scene, busy, pose),
        ScanMsg::Save => save(scan, link, busy),
        ScanMsg::Confirm { id } => confirm(scan, link, busy, id),
        ScanMsg::Done { result } => {
            scan.running = false;
            let Some((_, m)) = scan.checked.take() else {
                return (vec![], None);
            };
            scan.message = match result {
                Ok(pose) => {
                    let (off, _) = crate::arm::poses::apart(&pose, &m.to.pose());
                    Said::success(format!(
                        "at scan pose {} and still ({pose}, {:.1} mm from it): the next frame is detected here",
                        m.to.name,
                        off * 1e3
                    ))
                }
                Err(why) => Said::error(format!(
                    "the scan to {} stopped: {why}; next: check the scan again, then confirm",
                    m.to.name
                )),
            };
            (vec![], None)
        }
    }
}

/// Checks the move to scan pose `pose` from where the tool is; shown for
/// confirmation when it passes.
fn check(
    scan: &mut Scan,
    link: &Link,
    scene: Option<&StackScene>,
    busy: Option<&str>,
    pose: String,
) -> Reply {
    if let Some(busy) = busy {
        return refuse(why(busy.into()).todo("wait for it to end"));
    }
    let Some(to) = scan.poses().find(|p| p.name == pose).cloned() else {
        let names: Vec<&str> = scan.poses().map(|p| p.name.as_str()).collect();
        return refuse(why(format!(
            "scan pose {}: {}",
            crate::util::excerpt::quoted(&pose),
            crate::util::names::expected_one_of(&pose, &names)
        )));
    };
    scan.selected = pose;
    scan.checked = None;
    let from = match tool_pose(link) {
        Ok(from) => from,
        Err(e) => return refuse(why(e)),
    };
    match ScanMove::plan(&from, &to, scene, &scan.preset) {
        Ok(m) => {
            let id = scan.next_id;
            scan.next_id += 1;
            scan.message = Said::success(format!("{m}: confirm to move the arm"));
            scan.checked = Some((id, m));
            (vec![], None)
        }
        Err(e) => {
            scan.message = Said::refusal(format!("refused: {e}"));
            refuse(why(e))
        }
    }
}

/// Saves the tool's pose as scan pose `saved`, when it fits the preset.
fn save(scan: &mut Scan, link: &Link, busy: Option<&str>) -> Reply {
    if let Some(busy) = busy {
        return refuse(why(format!("{busy}: the tool is moving")));
    }
    let pose = match tool_pose(link) {
        Ok(pose) => pose,
        Err(e) => return refuse(why(e)),
    };
    if let Err(e) = scan.preset.fits(&pose) {
        return refuse(why(format!(
            "the tool ({pose}) is not at a scan pose: expected {e}"
        )));
    }
    scan.saved = Some(NamedPose::new(SAVED, pose));
    scan.selected = SAVED.into();
    scan.message = Said::success(format!(
        "saved the tool's pose as scan pose `{SAVED}` ({pose}); add it to a scan preset to keep it"
    ));
    (vec![], None)
}

/// Runs the move shown as `id`, if the tool is still where it was checked from.
fn confirm(scan: &mut Scan, link: &Link, busy: Option<&str>, id: u64) -> Reply {
    if let Some(busy) = busy {
        return refuse(why(busy.into()));
    }
    let Some((shown, m)) = &scan.checked else {
        return refuse(why("no scan checked to confirm".into()).todo("check one first"));
    };
    if *shown != id {
        return refuse(why(format!(
            "scan {id} is not the one shown (scan {shown}): nothing sent"
        )));
    }
    let now = match tool_pose(link) {
        Ok(now) => now,
        Err(e) => return refuse(why(e)),
    };
    if let Err(e) = m.starts_at(&now) {
        scan.checked = None;
        return refuse(why(e));
    }
    let scan_move = Box::new(m.clone());
    scan.running = true;
    scan.message = Said::note(format!("moving to scan pose {} (e-stop: X)", m.to.name));
    (
        vec![ScanEffect::Run {
            id,
            scan: scan_move,
        }],
        None,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::kortex::LinkCheck;

    fn up(position: [f64; 3], rz: f64) -> Link {
        Link::Up(LinkCheck {
            session: 1,
            state: "SERVOING_READY [7]".into(),
            firmware: "firmware 2.6.0".into(),
            refusal: None,
            position,
            rotation: [180.0, 0.0, rz],
        })
    }

    #[test]
    fn a_scan_goes_out_only_once_checked_and_confirmed_from_where_the_tool_is() {
        let mut scan = Scan::new(ScanPreset::default());
        let link = up([0.356, 0.106, 0.277], 0.0);
        let step = |scan: &mut Scan, link: &Link, msg| update(scan, link, None, false, msg);
        // Nothing to confirm yet.
        let (effects, why) = step(&mut scan, &link, ScanMsg::Confirm { id: 1 });
        assert!(effects.is_empty() && why.unwrap().to_string().contains("check one first"));
        let (effects, why) = step(
            &mut scan,
            &link,
            ScanMsg::Check {
                pose: "nosuch".into(),
            },
        );
        assert!(effects.is_empty());
        let why = why.unwrap().to_string();
        assert!(why.contains("nosuch") && why.contains("table"), "{why}");
        // Checked: shown, nothing sent.
        let (effects, why) = step(
            &mut scan,
            &link,
            ScanMsg::Check {
                pose: "table".into(),
            },
        );
        assert!(effects.is_empty() && why.is_none(), "{why:?}");
        assert!(
            scan.message.text.starts_with("scan to table") && scan.message.text.contains("confirm")
        );
        let id = scan.checked.as_ref().unwrap().0;
        // A stale id, then the tool moved: refused, nothing sent.
        assert!(step(&mut scan, &link, ScanMsg::Confirm { id: id + 1 })
            .1
            .is_some());
        let moved = up([0.36, 0.106, 0.277], 0.0);
        let (effects, why) = step(&mut scan, &moved, ScanMsg::Confirm { id });
        assert!(effects.is_empty() && why.unwrap().to_string().contains("moved 4.0 mm"));
        assert!(scan.checked.is_none());
        // Checked again and confirmed: the move goes out.
        step(
            &mut scan,
            &link,
            ScanMsg::Check {
                pose: "table".into(),
            },
        );
        let id = scan.checked.as_ref().unwrap().0;
        let (effects, _) = step(&mut scan, &link, ScanMsg::Confirm { id });
        let [ScanEffect::Run { scan: m, .. }] = &effects[..] else {
            panic!("{effects:?}")
        };
        assert_eq!(m.dispatch.positions[0], [0.356, 0.106, 0.277]);
        assert!(scan.running);
        // While it runs nothing else starts.
        assert!(step(
            &mut scan,
            &link,
            ScanMsg::Check {
                pose: "table".into()
            }
        )
        .1
        .unwrap()
        .to_string()
        .contains("a scan is running"));
        let table = scan.preset.find("table").unwrap().pose();
        step(&mut scan, &link, ScanMsg::Done { result: Ok(table) });
        assert!(!scan.running);
        assert!(
            scan.message
                .text
                .contains("the next frame is detected here"),
            "{}",
            scan.message.text
        );
    }

    #[test]
    fn the_tools_pose_is_saved_as_a_scan_pose_and_a_scan_needs_the_gen3() {
        let mut scan = Scan::new(ScanPreset::default());
        let (_, why) = update(
            &mut scan,
            &Link::Sim,
            None,
            false,
            ScanMsg::Check {
                pose: "table".into(),
            },
        );
        assert!(why
            .unwrap()
            .to_string()
            .contains("simulated arm carries no camera"));
        let down = Link::Down {
            why: "x".into(),
            retry_in: Some(1.0),
        };
        let (_, why) = update(&mut scan, &down, None, false, ScanMsg::Save);
        assert!(why.unwrap().to_string().contains("link is down"));
        // Too low for a scan pose, then at one.
        let (_, why) = update(
            &mut scan,
            &up([0.4, 0.1, 0.1], 45.0),
            None,
            false,
            ScanMsg::Save,
        );
        assert!(why.unwrap().to_string().contains("height of 0.25"));
        let (_, why) = update(
            &mut scan,
            &up([0.4, 0.1, 0.5], 45.0),
            None,
            false,
            ScanMsg::Save,
        );
        assert!(why.is_none());
        assert_eq!(scan.selected, SAVED);
        assert_eq!(scan.next_pose(), "table");
        assert_eq!(scan.saved.as_ref().unwrap().translation, [0.4, 0.1, 0.5]);
        // A plan running: no scan.
        let (_, why) = update(
            &mut scan,
            &up([0.4, 0.1, 0.5], 45.0),
            None,
            true,
            ScanMsg::Check { pose: SAVED.into() },
        );
        assert!(why
            .unwrap()
            .to_string()
            .contains("stacking plan is running"));
        // The e-stop withdraws a checked scan.
        update(
            &mut scan,
            &up([0.356, 0.106, 0.277], 0.0),
            None,
            false,
            ScanMsg::Check { pose: SAVED.into() },
        );
        assert!(scan.checked.is_some());
        scan.estop();
        assert!(scan.checked.is_none() && scan.message.text.contains("withdrawn"));
    }
}

//! The session as a scene tree: turns the core's state (`App`) and the recent
//! training paths into nodes, re-encoding a path only when what it shows changed.

use super::protocol::{
    ArmProps, BoxProps, CameraProps, CheckedScan, CylinderProps, Finding, LineOf, LineProps,
    NodeProps, NoticeRow, PointProps, RegionProps, RunReport, RunRow, ScanPose, ScanProps,
    SegmentsProps, StackProps, StatusProps, TilesProps,
};
use super::scene::{Node, Store};
use crate::app::{App, OutcomeMap, RunId, RunStatus};
use crate::rl::config::Preset;
use crate::rl::demo::TrialPaths;
use crate::rl::paths::REGION;
use crate::rl::train::TrainingPath;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;

/// Training paths drawn per run: the latest and this many before it.
pub const HISTORY: usize = 30;
/// Hand paths are drawn with every this many samples.
const DEMO_STRIDE: usize = 2;

// The colour scheme, in one place: every node's colour comes from here (the
// page's fallbacks, web/constants.js, are the same). A probe's path and the
// arm's measured path, a collision and a refused plan differ at a glance on
// the page's dark background.
const GOAL: &str = "#e040fb";
const OBSTACLE: &str = "#9e9e9e";
const START: &str = "#ffffff";
const PATH_OK: &str = "#00e676";
const PATH_COLLIDED: &str = "#ff1744";
const PLAN: &str = "#b0bec5";
const PLAN_REFUSED: &str = "#ff9100";
/// The policy's own path that the refinement replaced.
const POLICY_PATH: &str = "#ffab91";
const MEASURED: &str = "#40c4ff";
const SCAN_PATH: &str = "#ea80fc";
const HOME: &str = "#ffd600";
const STACK_GOAL: &str = "#00e676";
const CUP: &str = "#eeeeee";
const TRAIN_LATEST: [f32; 3] = [1.0, 0.65, 0.0];
const TEST_OK: [f32; 3] = [0.25, 0.55, 1.0];
const TEST_COLLIDED: [f32; 3] = [1.0, 0.1, 0.25];
const DEMO_HAND: [f32; 3] = [0.55, 0.75, 0.6];
const PICKED_HAND: &str = "#ff77c8";
const PICKED_DMP: &str = "#4fe0ff";
/// The background the history fades into (the page's).
const BACKGROUND: [f32; 3] = [0.07, 0.08, 0.1];

/// What the scene was built from, and what was last published at each path.
pub struct Publisher {
    /// The session's preset: its name and its sampling domains (a probe's warning).
    preset: String,
    task: crate::rl::config::TaskConfig,
    start: [f64; 3],
    radius: f64,
    band: f64,
    demos: Vec<TrialPaths>,
    picked: Option<usize>,
    /// Per path, the key of what it shows now (a node is re-encoded when its key changes).
    keys: HashMap<String, String>,
}

impl Publisher {
    /// `preset`: where the start is and how large the obstacle and its penalty band are.
    pub fn new(preset: &Preset, demos: Vec<TrialPaths>) -> Publisher {
        Publisher {
            preset: preset.name.clone(),
            task: preset.task.clone(),
            start: preset.task.start,
            radius: preset.task.obstacle_radius,
            band: preset.task.obstacle_radius + preset.reward.obstacle_eps0.max(0.0),
            demos,
            picked: None,
            keys: HashMap::new(),
        }
    }

    /// The sampling domains of the session's preset that `scene` lies outside of, in words.
    pub fn outside_domains(&self, scene: &crate::rl::task::Scene) -> Vec<String> {
        super::domains::outside(&self.preset, &self.task, scene)
    }

    pub fn demo_count(&self) -> usize {
        self.demos.len()
    }

    /// Shows one demonstration's hand and DMP paths (`None`: none).
    pub fn pick_demo(&mut self, index: Option<usize>, store: &mut Store) -> Result<(), String> {
        if let Some(i) = index {
            if i >= self.demos.len() {
                return Err(format!(
                    "demonstration {i}: expected 0 to {}",
                    self.demos.len().saturating_sub(1)
                ));
            }
        }
        self.picked = index;
        self.demos(store);
        Ok(())
    }

    /// Brings the store up to date with the state; true if anything changed.
    pub fn publish(
        &mut self,
        app: &App,
        training: &dyn Fn(RunId) -> Vec<Arc<TrainingPath>>,
        store: &mut Store,
    ) -> bool {
        let before = store.version();
        self.world(store);
        self.probe(app, store);
        self.training(app, training, store);
        self.demos(store);
        self.stack(app, store);
        self.arm(app, store);
        self.scan(app, store);
        self.camera(app, store);
        self.status(app, store);
        store.version() != before
    }

    fn world(&mut self, store: &mut Store) {
        put(
            &mut self.keys,
            store,
            "/world/region",
            String::new(),
            || {
                Node::new(
                    "/world/region",
                    NodeProps::Region(RegionProps {
                        min: [REGION[0][0], REGION[1][0]],
                        max: [REGION[0][1], REGION[1][1]],
                        label: "region 0.6 m x 0.5 m".into(),
                        margin: None,
                    }),
                )
            },
        );
        let start = self.start;
        put(
            &mut self.keys,
            store,
            "/world/start",
            format!("{start:?}"),
            || Node::new("/world/start", marker(start, START, "start", "start")),
        );
    }

    fn probe(&mut self, app: &App, store: &mut Store) {
        let p = &app.probe;
        let goal = p.goal;
        put(
            &mut self.keys,
            store,
            "/probe/goal",
            format!("{goal:?}"),
            || Node::new("/probe/goal", marker(goal, GOAL, "goal", "goal")),
        );
        let (obstacle, radius, band) = (p.obstacle, self.radius, self.band);
        put(
            &mut self.keys,
            store,
            "/probe/obstacle",
            format!("{obstacle:?}"),
            || {
                Node::new(
                    "/probe/obstacle",
                    NodeProps::Cylinder(CylinderProps {
                        position: obstacle,
                        radius,
                        band,
                        color: OBSTACLE.into(),
                        label: "obstacle".into(),
                        role: "obstacle".into(),
                        object: None,
                        status: None,
                        doubtful: None,
                    }),
                )
            },
        );
        match &p.result {
            Some(r) => put(
                &mut self.keys,
                store,
                "/probe/path",
                r.revision.to_string(),
                || {
                    let e = &r.episode;
                    let color = if e.collided { PATH_COLLIDED } else { PATH_OK };
                    let of = LineOf::Probe {
                        revision: r.revision,
                        l_ar: e.l_ar,
                        collided: e.collided,
                        final_error: e.final_error,
                        length_ratio: r.metrics.length_ratio,
                        highest_point: r.metrics.highest_point,
                        outside: super::domains::outside(&self.preset, &self.task, &e.scene),
                    };
                    Node::new("/probe/path", line(color, 1.0, r.label.clone(), of))
                        .with_array("positions", flat(&e.positions))
                },
            ),
            None => drop_path(&mut self.keys, store, "/probe/path"),
        }
        if let Some(m) = &p.map {
            let key = format!("{} {:?} {}", m.revision, m.obstacle, m.label);
            put(&mut self.keys, store, "/probe/map", key.clone(), || {
                map_node(m)
            });
            put(&mut self.keys, store, "/tests", key, || tests_node(m));
        }
    }

    fn training(
        &mut self,
        app: &App,
        training: &dyn Fn(RunId) -> Vec<Arc<TrainingPath>>,
        store: &mut Store,
    ) {
        for run in &app.runs {
            let paths = training(run.id);
            let Some(latest) = paths.last() else {
                continue;
            };
            let base = format!("/train/{}", run.name());
            let key = latest.episode.to_string();
            let path = format!("{base}/latest");
            put(&mut self.keys, store, &path, key.clone(), || {
                let of = LineOf::Training {
                    episode: latest.episode,
                    l_ar: latest.l_ar,
                    collided: latest.collided,
                };
                let label = format!("{}: episode {}", run.name(), latest.episode);
                Node::new(path.clone(), line(&hex(TRAIN_LATEST), 1.0, label, of)).with_array(
                    "positions",
                    latest.positions.iter().flatten().copied().collect(),
                )
            });
            let older = &paths[..paths.len() - 1];
            let older = &older[older.len().saturating_sub(HISTORY)..];
            let path = format!("{base}/history");
            put(&mut self.keys, store, &path, key, || {
                let mut positions = Vec::new();
                let mut colors = Vec::new();
                for (age, p) in older.iter().rev().enumerate() {
                    let fade = 0.8 * (1.0 - age as f32 / (HISTORY as f32 + 1.0));
                    let c = mix(BACKGROUND, TRAIN_LATEST, fade);
                    push_polyline(&mut positions, &mut colors, &p.positions, c, 1);
                }
                let label = format!("{}: previous episodes", run.name());
                Node::new(path.clone(), segments(label, older.len(), None))
                    .with_array("positions", positions)
                    .with_array("colors", colors)
            });
        }
    }

    fn demos(&mut self, store: &mut Store) {
        if self.demos.is_empty() {
            return;
        }
        let demos = &self.demos;
        put(&mut self.keys, store, "/demos/hand", String::new(), || {
            let mut positions = Vec::new();
            let mut colors = Vec::new();
            for d in demos {
                let hand: Vec<[f32; 3]> = d.hand.iter().map(|p| p.map(|v| v as f32)).collect();
                push_polyline(&mut positions, &mut colors, &hand, DEMO_HAND, DEMO_STRIDE);
            }
            let label = "demonstrations: hand paths".to_string();
            Node::new("/demos/hand", segments(label, demos.len(), None))
                .with_array("positions", positions)
                .with_array("colors", colors)
        });
        match self.picked {
            Some(i) => {
                let d = &self.demos[i];
                let key = i.to_string();
                for (path, points, color, what) in [
                    ("/demos/picked/hand", &d.hand, PICKED_HAND, "hand path"),
                    (
                        "/demos/picked/dmp",
                        &d.dmp,
                        PICKED_DMP,
                        "PID-regenerated DMP path",
                    ),
                ] {
                    put(&mut self.keys, store, path, key.clone(), || {
                        let of = LineOf::Demo {
                            index: i,
                            goal: d.scene.goal,
                            obstacle: d.scene.obstacle,
                        };
                        let label = format!("demonstration {i} (trial {}): {what}", d.trial);
                        Node::new(path, line(color, 1.0, label, of))
                            .with_array("positions", flat(points))
                    });
                }
            }
            None => {
                drop_path(&mut self.keys, store, "/demos/picked/hand");
                drop_path(&mut self.keys, store, "/demos/picked/dmp");
            }
        }
    }

    /// The arm and its link, from the start, with or without a stacking scene.
    fn arm(&mut self, app: &App, store: &mut Store) {
        let props = ArmProps {
            arm: app.arm.name.clone(),
            link: app.arm.link.clone(),
        };
        let key = format!("{props:?}");
        put(&mut self.keys, store, "/arm", key, || {
            Node::new("/arm", NodeProps::Arm(props))
        });
    }

    /// The camera's scan: its poses, the move checked (drawn as a path) and
    /// what it says.
    fn scan(&mut self, app: &App, store: &mut Store) {
        let scan = &app.scan;
        let checked = scan.checked.as_ref();
        let props = ScanProps {
            poses: scan
                .poses()
                .map(|p| ScanPose {
                    name: p.name.clone(),
                    translation: p.translation,
                    rotation: p.rotation,
                })
                .collect(),
            selected: scan.selected.clone(),
            checked: checked.map(|(id, m)| CheckedScan {
                id: *id,
                pose: m.to.name.clone(),
                text: m.to_string(),
            }),
            running: scan.running,
            message: scan.message.text.clone(),
            message_kind: scan.message.kind.into(),
        };
        let key = format!("{props:?}");
        put(&mut self.keys, store, "/scan", key, || {
            Node::new("/scan", NodeProps::Scan(props))
        });
        match checked {
            Some((id, m)) => put(&mut self.keys, store, "/scan/path", id.to_string(), || {
                let label = m.dispatch.label.clone();
                Node::new("/scan/path", line(SCAN_PATH, 0.9, label, LineOf::Path {}))
                    .with_array("positions", flat(&m.dispatch.positions))
            }),
            None => drop_path(&mut self.keys, store, "/scan/path"),
        }
    }

    /// The last gripper-camera frame: the image with the outlines drawn (a JPEG
    /// data URL) and each object's finding.
    fn camera(&mut self, app: &App, store: &mut Store) {
        use base64::Engine;
        let Some(frame) = &app.camera else {
            return;
        };
        let key = format!("{} {}", frame.source, frame.overlay.len());
        put(&mut self.keys, store, "/stack/camera", key, || {
            let image = (!frame.overlay.is_empty()).then(|| {
                format!(
                    "data:image/jpeg;base64,{}",
                    base64::engine::general_purpose::STANDARD.encode(&frame.overlay)
                )
            });
            let findings = frame
                .findings
                .iter()
                .map(|f| Finding {
                    object: crate::detect::object_name(f.object).to_string(),
                    status: name_of(f.status),
                    confidence: f.candidates.first().map(|d| d.confidence),
                    candidates: f.candidates.len(),
                    text: f.describe(),
                })
                .collect();
            Node::new(
                "/stack/camera",
                NodeProps::Camera(CameraProps {
                    source: frame.source.clone(),
                    width: frame.width,
                    height: frame.height,
                    image,
                    findings,
                    no_scene: frame.scene.as_ref().err().cloned(),
                    pose: frame.pose.map(|p| p.to_string()),
                }),
            )
        });
    }

    /// The stacking task: its objects (with their proposals' status), the six
    /// planned paths (red where refused), the measured ones, and its state.
    fn stack(&mut self, app: &App, store: &mut Store) {
        let Some(s) = &app.stack else {
            return;
        };
        self.stack_objects(app, s, store);
        put(
            &mut self.keys,
            store,
            "/stack/workspace",
            String::new(),
            workspace_node,
        );
        put(&mut self.keys, store, "/stack/home", String::new(), || {
            let home = crate::stack::plan::HOME;
            Node::new("/stack/home", marker(home, HOME, "HOME", "home"))
        });
        self.stack_plan(s, store);
        self.stack_measured(s, store);
        let revision = s.board.revision();
        let props = StackProps {
            revision,
            plan_revision: s.plan_revision,
            plan_current: s.plan_is_current(),
            plan_status: format!("{:?}", s.board.plan_status()).to_lowercase(),
            running: s.running,
            message: s.message.text.clone(),
            message_kind: s.message.kind.into(),
            refused: s.checked.as_ref().map_or(0, |c| c.refused().count()),
            report: s.report.as_ref().map(|r| RunReport {
                status: name_of(r.status),
                summary: r.summary.clone(),
            }),
            trajectory: s.running_trajectory(),
            planning: app.planning_label_of(&s.planning),
            measured_revision: s
                .measured
                .iter()
                .any(|m| !m.is_empty())
                .then_some(s.plan_revision),
        };
        let key = format!("{props:?}");
        put(&mut self.keys, store, "/stack/status", key, || {
            Node::new("/stack/status", NodeProps::Stack(props))
        });
    }

    /// Each object of the scene, with its proposal's status and whether the
    /// detector was unsure of it.
    fn stack_objects(&mut self, app: &App, s: &crate::app::stack::Stack, store: &mut Store) {
        use crate::geom::scene::Colour;
        use crate::stack::proposal::Object;
        let scene = s.board.scene();
        let revision = s.board.revision();
        // Objects the detector was unsure of, while the board is its scene.
        let doubtful = |object: Object| {
            let detected = s
                .board
                .proposals()
                .iter()
                .rev()
                .find(|p| p.object == object)
                .is_some_and(|p| p.source.starts_with("detector "));
            app.camera.as_ref().is_some_and(|frame| {
                detected
                    && frame
                        .findings
                        .iter()
                        .any(|f| f.object == object && f.status == crate::detect::Status::Doubtful)
            })
        };
        for (object, _, status) in crate::app::stack::objects(&s.board) {
            let status = format!("{status:?}").to_lowercase();
            let doubtful = doubtful(object);
            let key = format!("{revision} {status} {doubtful}");
            match object {
                Object::Cube(c) => {
                    let cube = *scene.cube(c);
                    let path = format!("/stack/cube/{}", c.name());
                    let color = match c {
                        Colour::Red => "#e53935",
                        Colour::Orange => "#fb8c00",
                        Colour::Blue => "#1e88e5",
                    };
                    put(&mut self.keys, store, &path, key, || {
                        let label = format!(
                            "{} cube{}",
                            c.name(),
                            if doubtful { " (doubtful)" } else { "" }
                        );
                        Node::new(
                            path.clone(),
                            NodeProps::Box(BoxProps {
                                position: cube.top,
                                edge: cube.edge,
                                yaw: cube.yaw,
                                color: color.into(),
                                object: c.name().into(),
                                status: status.clone(),
                                doubtful,
                                label,
                            }),
                        )
                    });
                }
                Object::Cup => {
                    let cup = scene.cup;
                    put(&mut self.keys, store, "/stack/cup", key, || {
                        let margin = crate::geom::retime::Limits::default().cup_margin;
                        let label = if doubtful { "cup (doubtful)" } else { "cup" };
                        Node::new(
                            "/stack/cup",
                            NodeProps::Cylinder(CylinderProps {
                                position: cup.top(),
                                radius: cup.radius,
                                band: cup.radius + margin,
                                color: CUP.into(),
                                label: label.into(),
                                role: "cup".into(),
                                object: Some("cup".into()),
                                status: Some(status.clone()),
                                doubtful: Some(doubtful),
                            }),
                        )
                    });
                }
                Object::Goal => {
                    let goal = scene.goal;
                    put(&mut self.keys, store, "/stack/goal", key, || {
                        let mut props = marker(goal, STACK_GOAL, "GOAL", "stack_goal");
                        if let NodeProps::Point(p) = &mut props {
                            p.object = Some("goal".into());
                            p.status = Some(status.clone());
                        }
                        Node::new("/stack/goal", props)
                    });
                }
            }
        }
    }

    /// The plan's paths (red where refused, faint when out of date), and the
    /// policy's own path beside each that the refinement replaced.
    fn stack_plan(&mut self, s: &crate::app::stack::Stack, store: &mut Store) {
        if let Some(c) = &s.checked {
            for (i, (t, v)) in c.plan.trajectories.iter().zip(&c.verdicts).enumerate() {
                let path = format!("/stack/plan/{i}");
                let key = format!("{} {}", s.plan_revision, s.plan_is_current());
                put(&mut self.keys, store, &path, key.clone(), || {
                    let color = if v.refused.is_some() {
                        PLAN_REFUSED
                    } else {
                        PLAN
                    };
                    let opacity = if s.plan_is_current() { 1.0 } else { 0.35 };
                    let of = LineOf::Plan {
                        refused: v.refused.clone(),
                        revision: s.plan_revision,
                        duration: v.duration,
                        outside_training: t.outside_training.clone(),
                        view: t.view.clone(),
                        refined: t.refined.as_ref().map(|r| r.change),
                    };
                    Node::new(path.clone(), line(color, opacity, t.label.clone(), of))
                        .with_array("positions", flat(&t.positions))
                });
                // The policy's own path, which the refinement replaced: faint beside it.
                let path = format!("/stack/policy_path/{i}");
                match &t.refined {
                    Some(r) => put(&mut self.keys, store, &path, key.clone(), || {
                        let label = format!(
                            "{}: the policy's path (refused: {})",
                            t.label, r.policy_refusal
                        );
                        Node::new(path.clone(), line(POLICY_PATH, 0.3, label, LineOf::Path {}))
                            .with_array("positions", flat(&r.policy_positions))
                    }),
                    None => drop_path(&mut self.keys, store, &path),
                }
            }
        }
    }

    /// The paths measured on the arm, per trajectory, of the plan shown (the
    /// core starts a fresh sheet with each plan: a stopped run's paths go once
    /// another plan is drawn).
    fn stack_measured(&mut self, s: &crate::app::stack::Stack, store: &mut Store) {
        let revision = s.plan_revision;
        // Every trajectory's slot: a new plan or scene has none measured, and the
        // last one's paths go.
        for i in 0..6 {
            let path = format!("/stack/measured/{i}");
            let Some(m) = s.measured.get(i).filter(|m| !m.is_empty()) else {
                drop_path(&mut self.keys, store, &path);
                continue;
            };
            put(
                &mut self.keys,
                store,
                &path,
                format!("{revision} {}", m.len()),
                || {
                    let points: Vec<[f64; 3]> = m.iter().map(|(_, p)| *p).collect();
                    let label = "measured path".to_string();
                    Node::new(path.clone(), line(MEASURED, 1.0, label, LineOf::Path {}))
                        .with_array("positions", flat(&points))
                },
            );
        }
    }

    fn status(&mut self, app: &App, store: &mut Store) {
        let runs = app
            .runs
            .iter()
            .map(|r| RunRow {
                name: app.run_name(r.id),
                agent: r.agent.label().to_string(),
                status: match &r.status {
                    RunStatus::Failed(m) => format!("failed: {m}"),
                    s => s.label().to_string(),
                },
                episode: r.episode(),
                target: r.target,
                l_ar: r.events.last().map(|e| e.l_ar),
                l_ar_avg10: r.moving_average(10).last().map(|&(_, v)| v),
            })
            .collect();
        let notices = app
            .notices
            .iter()
            .map(|n| NoticeRow {
                text: n.text.clone(),
                kind: n.kind.into(),
                error: n.kind.is_bad(),
                at: n.at,
            })
            .collect();
        let props = StatusProps {
            runs,
            policies: app.policies().into_iter().map(|(n, _)| n).collect(),
            probe_policy: app.policy_name(&app.probe.policy),
            probe_error: app.probe.error.clone(),
            notices,
            demos: self.demos.len(),
        };
        let key = format!("{props:?}");
        put(&mut self.keys, store, "/status", key, || {
            Node::new("/status", NodeProps::Status(props))
        });
    }
}

/// Sets `path` to `build()` unless it already shows `key` (`keys`: what each path shows).
fn put(
    keys: &mut HashMap<String, String>,
    store: &mut Store,
    path: &str,
    key: String,
    build: impl FnOnce() -> Node,
) {
    if keys.get(path) == Some(&key) {
        return;
    }
    store.set(&build());
    keys.insert(path.to_string(), key);
}

fn drop_path(keys: &mut HashMap<String, String>, store: &mut Store, path: &str) {
    if keys.remove(path).is_some() {
        store.remove(path);
    }
}

fn flat(points: &[[f64; 3]]) -> Vec<f32> {
    points.iter().flatten().map(|&v| v as f32).collect()
}

/// Appends a polyline as segments (two points each), every `stride`-th point,
/// skipping segments of zero length (a path held at its end).
fn push_polyline(
    positions: &mut Vec<f32>,
    colors: &mut Vec<f32>,
    points: &[[f32; 3]],
    color: [f32; 3],
    stride: usize,
) {
    let mut kept: Vec<[f32; 3]> = points.iter().step_by(stride.max(1)).copied().collect();
    if let Some(last) = points.last() {
        if kept.last() != Some(last) {
            kept.push(*last);
        }
    }
    for w in kept.windows(2) {
        if w[0] == w[1] {
            continue;
        }
        positions.extend_from_slice(&w[0]);
        positions.extend_from_slice(&w[1]);
        colors.extend_from_slice(&color);
        colors.extend_from_slice(&color);
    }
}

/// The stacking workspace: where the scenes' objects lie (`geom::scene`), and
/// the margin the safety checks let the gripper pass beyond it.
fn workspace_node() -> Node {
    use crate::geom::scene::{WORKSPACE_X, WORKSPACE_Y};
    let margin = crate::geom::retime::Limits::default().workspace_margin;
    let (w, h) = (
        WORKSPACE_X[1] - WORKSPACE_X[0],
        WORKSPACE_Y[1] - WORKSPACE_Y[0],
    );
    Node::new(
        "/stack/workspace",
        NodeProps::Region(RegionProps {
            min: [WORKSPACE_X[0], WORKSPACE_Y[0]],
            max: [WORKSPACE_X[1], WORKSPACE_Y[1]],
            label: format!("stacking workspace {w:.2} m x {h:.2} m"),
            margin: Some(margin),
        }),
    )
}

fn map_node(m: &OutcomeMap) -> Node {
    Node::new(
        "/probe/map",
        NodeProps::Tiles(TilesProps {
            nx: m.nx,
            ny: m.ny,
            min: m.min,
            max: m.max,
            z: m.z,
            obstacle: m.obstacle,
            policy: m.label.clone(),
            revision: m.revision,
            label: "outcome map: L-AR per goal, collisions marked".into(),
        }),
    )
    .with_array("l_ar", m.l_ar.iter().map(|&v| v as f32).collect())
    .with_array(
        "collided",
        m.collided
            .iter()
            .map(|&c| if c { 1.0 } else { 0.0 })
            .collect(),
    )
}

fn tests_node(m: &OutcomeMap) -> Node {
    let mut positions = Vec::new();
    let mut colors = Vec::new();
    for e in &m.tests {
        let points: Vec<[f32; 3]> = e.positions.iter().map(|p| p.map(|v| v as f32)).collect();
        let color = if e.collided { TEST_COLLIDED } else { TEST_OK };
        push_polyline(&mut positions, &mut colors, &points, color, 1);
    }
    let collided = m.tests.iter().filter(|e| e.collided).count();
    let label = format!("test scenes: {} paths, {collided} collide", m.tests.len());
    Node::new(
        "/tests",
        segments(label, m.tests.len(), Some(m.label.clone())),
    )
    .with_array("positions", positions)
    .with_array("colors", colors)
}

fn marker(position: [f64; 3], color: &str, label: &str, role: &str) -> NodeProps {
    NodeProps::Point(PointProps {
        position,
        color: color.into(),
        label: label.into(),
        role: role.into(),
        object: None,
        status: None,
    })
}

fn line(color: &str, opacity: f64, label: String, of: LineOf) -> NodeProps {
    NodeProps::Line(LineProps {
        color: color.into(),
        opacity,
        label,
        of,
    })
}

fn segments(label: String, count: usize, policy: Option<String>) -> NodeProps {
    NodeProps::Segments(SegmentsProps {
        label,
        count,
        policy,
    })
}

/// A unit enum's wire name (its serde name).
fn name_of(value: impl Serialize) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(name)) => name,
        other => format!("{other:?}"),
    }
}

fn mix(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    std::array::from_fn(|k| a[k] + (b[k] - a[k]) * t)
}

fn hex(c: [f32; 3]) -> String {
    let b = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    format!("#{:02x}{:02x}{:02x}", b(c[0]), b(c[1]), b(c[2]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::Msg;
    use crate::rl::task;
    use crate::web::scene::{decode, Changes};
    use serde_json::json;

    fn app() -> (App, Preset) {
        let preset = Preset::shipped("paper").unwrap();
        (App::new(task::fixed_scene(&preset.task), 2), preset)
    }

    fn node(store: &Store, path: &str) -> Option<crate::web::scene::Decoded> {
        match store.snapshot() {
            Changes::Snapshot { frames, .. } => frames
                .iter()
                .map(|f| decode(f).unwrap())
                .find(|d| d.header["path"] == path),
            _ => unreachable!(),
        }
    }

    #[test]
    fn the_first_publish_draws_the_world_and_the_probe_then_nothing_changes() {
        let (app, preset) = app();
        let mut p = Publisher::new(&preset, Vec::new());
        let mut store = Store::default();
        assert!(p.publish(&app, &|_| Vec::new(), &mut store));
        for path in [
            "/world/region",
            "/world/start",
            "/probe/goal",
            "/probe/obstacle",
            "/status",
        ] {
            assert!(node(&store, path).is_some(), "{path}");
        }
        let obstacle = node(&store, "/probe/obstacle").unwrap();
        assert_eq!(
            obstacle.header["props"]["position"],
            json!(preset.task.fixed_obstacle)
        );
        assert!((obstacle.header["props"]["band"].as_f64().unwrap() - 0.085).abs() < 1e-12);
        let v = store.version();
        assert!(!p.publish(&app, &|_| Vec::new(), &mut store));
        assert_eq!(store.version(), v, "an unchanged state re-encodes nothing");
    }

    #[test]
    fn a_moved_goal_changes_only_the_goal_node() {
        let (mut app, preset) = app();
        let mut p = Publisher::new(&preset, Vec::new());
        let mut store = Store::default();
        p.publish(&app, &|_| Vec::new(), &mut store);
        let seen = store.version();
        app.update(Msg::Probe(crate::app::ProbeMsg::Set {
            goal: [0.4, 0.2, 0.1],
            obstacle: preset.task.fixed_obstacle,
        }));
        p.publish(&app, &|_| Vec::new(), &mut store);
        match store.changes_since(seen) {
            Changes::Update { frames, .. } => {
                let paths: Vec<String> = frames
                    .iter()
                    .map(|f| {
                        decode(f).unwrap().header["path"]
                            .as_str()
                            .unwrap()
                            .to_string()
                    })
                    .collect();
                assert_eq!(paths, ["/probe/goal"]);
            }
            other => panic!("expected an update, got {other:?}"),
        }
    }

    #[test]
    fn demonstrations_are_one_node_and_a_pick_shows_both_paths() {
        let (app, preset) = app();
        let trials = crate::rl::demo::shipped_trials().unwrap();
        let build = crate::rl::demo::build(&trials, &preset);
        let n = build.paths.len();
        let mut p = Publisher::new(&preset, build.paths);
        let mut store = Store::default();
        p.publish(&app, &|_| Vec::new(), &mut store);
        let hand = node(&store, "/demos/hand").unwrap();
        assert_eq!(hand.header["props"]["count"], n);
        let (positions, colors) = (&hand.arrays[0].1, &hand.arrays[1].1);
        assert_eq!(positions.len(), colors.len());
        assert_eq!(
            positions.len() % 6,
            0,
            "two points of three floats per segment"
        );
        assert!(p.pick_demo(Some(n), &mut store).is_err());
        p.pick_demo(Some(3), &mut store).unwrap();
        let dmp = node(&store, "/demos/picked/dmp").unwrap();
        assert_eq!(dmp.arrays[0].1.len(), 3 * (preset.dmp.steps + 1));
        assert!(node(&store, "/demos/picked/hand").is_some());
        p.pick_demo(None, &mut store).unwrap();
        assert!(node(&store, "/demos/picked/dmp").is_none());
    }

    /// Issue 23: the last scene's measured path goes when a new scene comes.
    #[test]
    fn a_new_scene_takes_the_last_ones_measured_path_away() {
        use crate::app::stack::StackMsg;
        use crate::geom::scene::StackScene;
        let (mut app, preset) = app();
        let load = |seed| {
            Msg::Stack(StackMsg::Load {
                scene: Box::new(StackScene::generate(seed, 0.0)),
                source: "generated".into(),
            })
        };
        app.update(load(1));
        let s = app.stack.as_mut().unwrap();
        s.measured = vec![vec![(0.0, [0.3, 0.1, 0.2]), (0.1, [0.31, 0.1, 0.2])]];
        let mut p = Publisher::new(&preset, Vec::new());
        let mut store = Store::default();
        p.publish(&app, &|_| Vec::new(), &mut store);
        assert!(node(&store, "/stack/measured/0").is_some());
        app.update(load(2));
        p.publish(&app, &|_| Vec::new(), &mut store);
        assert!(node(&store, "/stack/measured/0").is_none());
    }

    /// Answers the plans `effects` ask for with the shipped policy's, as the runtime does.
    /// Issue 32: a stopped run's measured paths are drawn beside the plan
    /// they ran, and go once another plan is drawn; the workspace is the stack's.
    #[test]
    fn measured_paths_go_when_another_plan_is_drawn() {
        use crate::app::stack::StackMsg;
        use crate::geom::scene::StackScene;
        let (mut app, preset) = app();
        let effects = app.update(Msg::Stack(StackMsg::Load {
            scene: Box::new(StackScene::generate(2, 0.0)),
            source: "generated".into(),
        }));
        crate::app::stack::tests::plan(&mut app, effects);
        // A run of it stopped: its measured path, the plan out of date.
        let s = app.stack.as_mut().unwrap();
        let ran = s.plan_revision;
        s.measured = vec![vec![(0.0, [0.3, 0.1, 0.2]), (0.1, [0.31, 0.1, 0.2])]];
        s.board.replan();
        let mut p = Publisher::new(&preset, Vec::new());
        let mut store = Store::default();
        p.publish(&app, &|_| Vec::new(), &mut store);
        let status = |store: &Store| {
            node(store, "/stack/status").unwrap().header["props"]["measured_revision"].clone()
        };
        assert!(node(&store, "/stack/measured/0").is_some());
        assert_eq!(status(&store), json!(ran));
        // Replanned: the new plan is drawn without the old run's paths.
        let effects = app.update(Msg::Stack(StackMsg::Replan));
        crate::app::stack::tests::plan(&mut app, effects);
        p.publish(&app, &|_| Vec::new(), &mut store);
        assert!(app.stack.as_ref().unwrap().plan_revision > ran);
        assert!(node(&store, "/stack/measured/0").is_none());
        assert_eq!(status(&store), json!(null));
        let w = node(&store, "/stack/workspace").unwrap();
        assert_eq!(w.header["props"]["min"], json!([0.25, -0.2]));
        assert_eq!(w.header["props"]["margin"], json!(0.1));
        let props = node(&store, "/stack/status").unwrap().header["props"].clone();
        let clear = props["refused"] == 0;
        let kind = if clear { "success" } else { "refusal" };
        assert_eq!(props["message_kind"], json!(kind), "{}", props["message"]);
    }

    #[test]
    fn segments_skip_a_path_held_at_its_end() {
        let (mut pos, mut col) = (Vec::new(), Vec::new());
        let pts = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        push_polyline(&mut pos, &mut col, &pts, [1.0, 1.0, 1.0], 1);
        assert_eq!(pos, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(hex([1.0, 0.65, 0.0]), "#ffa600");
    }
}

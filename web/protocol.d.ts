// Generated from src/web/protocol.rs by `IBCDMP_WRITE_TYPES=1 cargo test --release --lib web::protocol`: do not edit.

export type ClientRequest = { id?: number | null, } & ({ "type": "probe", goal: [number, number, number], obstacle: [number, number, number], policy?: string | null, } | { "type": "pick_demo", index?: number | null, } | { "type": "stack_generate", seed: number, } | { "type": "stack_move", object: ObjectName, position: [number, number, number], } | { "type": "stack_confirm", revision: number, token: string, } | { "type": "stack_dispatch", revision: number, token: string, } | { "type": "stack_replan", } | { "type": "stack_estop", } | { "type": "scan_check", pose: string, } | { "type": "scan_confirm", scan: number, token: string, } | { "type": "scan_save", });

export type ClientMessage = { "type": "probe", goal: [number, number, number], obstacle: [number, number, number], policy?: string | null, } | { "type": "pick_demo", index?: number | null, } | { "type": "stack_generate", seed: number, } | { "type": "stack_move", object: ObjectName, position: [number, number, number], } | { "type": "stack_confirm", revision: number, token: string, } | { "type": "stack_dispatch", revision: number, token: string, } | { "type": "stack_replan", } | { "type": "stack_estop", } | { "type": "scan_check", pose: string, } | { "type": "scan_confirm", scan: number, token: string, } | { "type": "scan_save", };

export type ObjectName = "red" | "orange" | "blue" | "cup" | "goal";

export type ServerMessage = { "type": "hello", protocol: number, 
/**
 * Random per server process: a client that sees another one clears its scene.
 */
session: string, server: string, frame: string, } | { "type": "snapshot", version: number, } | { "type": "snapshot_end", version: number, } | { "type": "remove", path: string, } | { "type": "stack_ack", id: number | null, revision: number | null, message: string, 
/**
 * What the message is (the page styles it by this).
 */
kind: MessageKind, } | { "type": "error", id: number | null, message: string, } | { "type": "probe_result", id: number | null, revision: number, policy: string, l_ar: number, collided: boolean, final_error: number, length_ratio: number, highest_point: number, positions: Array<[number, number, number]>, 
/**
 * One line per sampling domain of the session's preset the goal and
 * obstacle lie outside of, naming it and what is outside (empty: inside both).
 */
outside: Array<string>, };

export type MessageKind = "success" | "note" | "warning" | "refusal" | "error";

export type NodeHeader = { type: "node", path: string, 
/**
 * Each array's name and its number of float32 values, in frame order.
 */
arrays: Array<[string, number]>, } & ({ "kind": "region", "props": RegionProps } | { "kind": "point", "props": PointProps } | { "kind": "cylinder", "props": CylinderProps } | { "kind": "box", "props": BoxProps } | { "kind": "line", "props": LineProps } | { "kind": "segments", "props": SegmentsProps } | { "kind": "tiles", "props": TilesProps } | { "kind": "arm", "props": ArmProps } | { "kind": "scan", "props": ScanProps } | { "kind": "camera", "props": CameraProps } | { "kind": "stack", "props": StackProps } | { "kind": "status", "props": StatusProps });

export type NodeProps = { "kind": "region", "props": RegionProps } | { "kind": "point", "props": PointProps } | { "kind": "cylinder", "props": CylinderProps } | { "kind": "box", "props": BoxProps } | { "kind": "line", "props": LineProps } | { "kind": "segments", "props": SegmentsProps } | { "kind": "tiles", "props": TilesProps } | { "kind": "arm", "props": ArmProps } | { "kind": "scan", "props": ScanProps } | { "kind": "camera", "props": CameraProps } | { "kind": "stack", "props": StackProps } | { "kind": "status", "props": StatusProps };

export type RegionProps = { min: [number, number], max: [number, number], label: string, 
/**
 * How far beyond it the gripper may pass (m; the stacking workspace's safety check).
 */
margin?: number, };

export type PointProps = { position: [number, number, number], color: string, label: string, 
/**
 * "start", "goal", "stack_goal" or "home".
 */
role: string, object?: string, 
/**
 * Of the object's proposal: pending, confirmed, dispatched, rejected.
 */
status?: string, };

export type CylinderProps = { position: [number, number, number], radius: number, 
/**
 * The radius of the reward's penalty band (the cup's safety margin).
 */
band: number, color: string, label: string, 
/**
 * "obstacle" or "cup".
 */
role: string, object?: string, status?: string, doubtful?: boolean, };

export type BoxProps = { position: [number, number, number], edge: number, yaw: number, color: string, object: string, status: string, 
/**
 * The detector placed it with low confidence.
 */
doubtful: boolean, label: string, };

export type LineProps = { color: string, opacity: number, label: string, } & ({ revision: number, l_ar: number, collided: boolean, final_error: number, length_ratio: number, highest_point: number, 
/**
 * The sampling domains the probe's scene lies outside of, in words.
 */
outside: Array<string>, } | { episode: number, l_ar: number, collided: boolean, } | { index: number, goal: [number, number, number], obstacle: [number, number, number], } | { 
/**
 * Null, or why the checks refused it.
 */
refused: string | null, revision: number, 
/**
 * As executed (s).
 */
duration: number, outside_training: Array<string>, 
/**
 * Null, or which other view of the move the policy planned it in
 * (its own frame's path was refused).
 */
view: string | null, 
/**
 * Null, or the largest distance (m) the refinement moved the policy's path.
 */
refined: number | null, } | Record<symbol, never>);

export type LineOf = { revision: number, l_ar: number, collided: boolean, final_error: number, length_ratio: number, highest_point: number, 
/**
 * The sampling domains the probe's scene lies outside of, in words.
 */
outside: Array<string>, } | { episode: number, l_ar: number, collided: boolean, } | { index: number, goal: [number, number, number], obstacle: [number, number, number], } | { 
/**
 * Null, or why the checks refused it.
 */
refused: string | null, revision: number, 
/**
 * As executed (s).
 */
duration: number, outside_training: Array<string>, 
/**
 * Null, or which other view of the move the policy planned it in
 * (its own frame's path was refused).
 */
view: string | null, 
/**
 * Null, or the largest distance (m) the refinement moved the policy's path.
 */
refined: number | null, } | Record<symbol, never>;

export type SegmentsProps = { label: string, 
/**
 * Polylines in it.
 */
count: number, policy?: string, };

export type TilesProps = { nx: number, ny: number, min: [number, number], max: [number, number], 
/**
 * The goals' height.
 */
z: number, obstacle: [number, number, number], policy: string, revision: number, label: string, };

export type ArmProps = { 
/**
 * "sim" or "kortex://HOST:PORT".
 */
arm: string, 
/**
 * `state` sim, connecting, up, busy or down, and its `detail`.
 */
link: Link, };

export type Link = { "state": "sim" } | { "state": "connecting" } | { "state": "up", "detail": LinkCheck } | { "state": "busy" } | { "state": "down", "detail": { why: string, retry_in: number | null, } };

export type LinkCheck = { session: number, 
/**
 * The arm state by name and number ("SERVOING_READY [7]").
 */
state: string, 
/**
 * "firmware 2.6.0", or "firmware version unknown (why)".
 */
firmware: string, 
/**
 * Why no trajectory is sent to the arm as it is now, and what to do;
 * null when it is ready.
 */
refusal: string | null, 
/**
 * The tool's measured position (m, base frame).
 */
position: [number, number, number], 
/**
 * Its orientation: theta_x, theta_y, theta_z (degrees, Kortex's convention).
 */
rotation: [number, number, number], };

export type ScanProps = { poses: Array<ScanPose>, 
/**
 * The pose the next check is for.
 */
selected: string, 
/**
 * The move checked and waiting for its confirmation, or running.
 */
checked: CheckedScan | null, running: boolean, message: string, message_kind: MessageKind, };

export type ScanPose = { name: string, 
/**
 * m
 */
translation: [number, number, number], 
/**
 * theta_x, theta_y, theta_z (degrees)
 */
rotation: [number, number, number], };

export type CheckedScan = { id: number, pose: string, text: string, };

export type CameraProps = { source: string, width: number, height: number, 
/**
 * A `data:image/jpeg;base64,` URL of the frame with the outlines drawn.
 */
image: string | null, findings: Array<Finding>, 
/**
 * Why the frame made no scene.
 */
no_scene: string | null, 
/**
 * The tool's pose it was detected at.
 */
pose: string | null, };

export type Finding = { object: string, 
/**
 * found, doubtful, ambiguous or missing.
 */
status: string, confidence: number | null, candidates: number, text: string, };

export type StackProps = { 
/**
 * Of the scene.
 */
revision: number, plan_revision: number, plan_current: boolean, plan_status: string, running: boolean, 
/**
 * The plan's state in words, with the next step; and what it is.
 */
message: string, message_kind: MessageKind, 
/**
 * How many trajectories the checks refused.
 */
refused: number, 
/**
 * Of the last run.
 */
report: RunReport | null, 
/**
 * The trajectory the arm is on while running (0-based).
 */
trajectory: number | null, 
/**
 * Who made the plan.
 */
planning: string, 
/**
 * The plan revision whose run the measured paths (`/stack/measured/N`)
 * are; null when none are shown (they go once another plan is drawn).
 */
measured_revision: number | null, };

export type RunReport = { status: string, summary: string, };

export type StatusProps = { runs: Array<RunRow>, 
/**
 * The names a probe may use.
 */
policies: Array<string>, probe_policy: string, 
/**
 * Why the last probe failed.
 */
probe_error: string | null, 
/**
 * Recent messages, newest last.
 */
notices: Array<NoticeRow>, 
/**
 * How many demonstrations `pick_demo` can show.
 */
demos: number, };

export type RunRow = { name: string, agent: string, status: string, episode: number, target: number, l_ar: number | null, l_ar_avg10: number | null, };

export type NoticeRow = { text: string, 
/**
 * What it is: the page styles it by this.
 */
kind: MessageKind, 
/**
 * A refusal or an error (false: what was done, a note, a warning).
 */
error: boolean, 
/**
 * The core's clock (s).
 */
at: number, };
